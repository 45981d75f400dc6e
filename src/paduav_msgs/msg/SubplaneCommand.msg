# Command for one quadrotor (subplane). header.frame_id is the subplane frame ("subplane1" or
# "subplane2", FLU); header.stamp is the stamp of the state the command was computed from.
std_msgs/Header header

uint8 subplane                       # 1 or 2
float64 thrust                       # N, collective thrust along subplane +z, in [0, T_max]
geometry_msgs/Vector3 torque         # N m, torque (tau_x, tau_y, tau_z) in the subplane frame
float64 joint_angle_desired          # rad, beta_i,d (rotation of the subplane about body +y)
float64 joint_rate_desired           # rad/s
geometry_msgs/Quaternion orientation_desired   # desired subplane attitude R_0,d Ry(beta_d),
                                               # subplane FLU -> world ENU, (x, y, z, w)
geometry_msgs/Vector3 angular_velocity_desired # rad/s, desired subplane rate, subplane FLU
bool saturated                       # true when thrust or torque was clipped to its limit
