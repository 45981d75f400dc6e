# What the attitude controller's thrust allocation made of one step (extensions beyond the paper,
# docs/conventions.md "Beyond the paper"): the feedback of the position integral's anti-windup,
# which the position controller applies before its next step. header.frame_id is the body frame
# ("base_link"); header.stamp is the stamp of the state it was computed from.
std_msgs/Header header

bool thrust_saturated                # true when a subplane's thrust was clipped at T_max
float64 attitude_error               # rad, in [0, pi]: angle of R^T R_0,d, R the measured
                                     # (delayed) attitude, R_0,d the setpoint of the step
float64 force_scale                  # -, in [0, 1]: the force management's taper (1 when off)
