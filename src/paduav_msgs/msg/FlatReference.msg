# Flat-output reference y_1,d = (p_d, theta_d, psi_d) and its derivatives (paper, Problem 1).
# header.frame_id is the world frame (ENU, REP-103); header.stamp is the sample time.
std_msgs/Header header

geometry_msgs/Point position        # m, body centre, world ENU
geometry_msgs/Vector3 velocity      # m/s, world ENU
geometry_msgs/Vector3 acceleration  # m/s^2, world ENU
geometry_msgs/Vector3 jerk          # m/s^3, world ENU (valid only when has_jerk is true)
bool has_jerk

float64 pitch        # rad, ZYX Euler pitch theta_d
float64 pitch_rate   # rad/s
float64 pitch_accel  # rad/s^2
float64 yaw          # rad, ZYX Euler yaw psi_d
float64 yaw_rate     # rad/s
float64 yaw_accel    # rad/s^2
