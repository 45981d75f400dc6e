# State of one subplane's autopilot link as seen by the MAVLink bridge. Frames are ROS frames
# (ENU/FLU): the bridge converts from NED/FRD before publishing.
std_msgs/Header header

uint8 subplane                  # 1 or 2
bool link_up                    # heartbeat received within the configured timeout
float64 heartbeat_age           # s since the last HEARTBEAT of the configured system id
bool armed
string mode                     # human-readable flight mode ("OFFBOARD", "GUIDED_NOGPS", ...)
uint32 custom_mode              # raw HEARTBEAT.custom_mode
uint8 system_status             # MAV_STATE
string autopilot                # "px4" or "ardupilot" (from configuration)
string profile                  # "actuator_controls", "attitude_thrust" or "rates_thrust"
geometry_msgs/Quaternion orientation   # ATTITUDE_QUATERNION converted to FLU -> ENU (x, y, z, w)
geometry_msgs/Vector3 angular_velocity # rad/s, subplane FLU
float64 joint_angle_estimate    # rad, beta_i estimated from subplane vs body attitude
bool streaming                  # setpoints are being sent
bool safe_action_active         # the configured safe action is in force
string safe_reason              # why (stale command, NaN, link down, ...)
uint32 commands_received
uint32 commands_rejected        # NaN, Inf, out of range, stale
uint32 setpoints_sent
uint32 saturations              # thrust or torque clipped to the configured maxima
string last_statustext
