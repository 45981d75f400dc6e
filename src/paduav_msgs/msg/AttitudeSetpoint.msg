# Desired body attitude and body force from the flatness-based allocation (paper eqs. 31-35).
# header.frame_id is the world frame; header.stamp is the stamp of the state it was computed from.
std_msgs/Header header

geometry_msgs/Quaternion orientation          # R_0,d, body FLU -> world ENU, (x, y, z, w)
geometry_msgs/Vector3 angular_velocity        # rad/s, desired, desired-body frame (FLU)
geometry_msgs/Vector3 angular_acceleration    # rad/s^2, desired, desired-body frame (FLU)
float64 force_x                               # N, body force F0 along body x (FLU)
float64 force_z                               # N, body force F0 along body z (FLU)
