# MAVLink bridge (paduav_control mavlink_bridge): one autopilot link per subplane.
# Format: a ROS 2 parameter file (pass it with --ros-args --params-file, or set the node's
# config_file parameter to it). Units are SI; *_deg keys are degrees, converted once on load.
# This example: two PX4 SITL / bench autopilots on UDP (PX4's offboard link sends to udpin ports).
# docs/mavlink_bridge.md explains every key; the values below are the defaults unless noted.
/mavlink_bridge:
  ros__parameters:
    stream_rate_hz: 50.0          # Hz, keep-alive setpoint stream per subplane (>= 10; PX4 > 2)
    send_on_arrival: true         # send each command's setpoint when it arrives (else: timer)
    max_send_rate_hz: 500.0       # Hz, cap of the on-arrival sends per subplane
    heartbeat_rate_hz: 1.0        # Hz, our HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER)
    command_timeout_s: 0.2        # s, a command older than this is never sent (safe action)
    heartbeat_timeout_s: 3.0      # s, no autopilot HEARTBEAT for this long: link down
    body_attitude_timeout_s: 0.5  # s, max age of /paduav/odom and ATTITUDE_QUATERNION for beta
    ack_timeout_s: 0.5            # s, wait for COMMAND_ACK before a retry
    command_retries: 3            # retries after the first COMMAND_LONG (confirmation 1, 2, ...)
    mode_confirm_timeout_s: 2.0   # s, wait for HEARTBEAT to show armed / the new mode
    max_off_axis_deg: 15.0        # deg, joint estimate: warn when R_b^T R_s is this far off Ry
    status_rate_hz: 10.0          # Hz, bridge_status, battery and joint_states publishing
    # Supervision (docs/mavlink_bridge.md, "Supervision"): faults reported within 0.5 s.
    silence_timeout_s: 0.3        # s, no frame from an engaged autopilot for this long: ERROR
    attitude_rate_hz: 50.0        # Hz, ATTITUDE_QUATERNION requested (SET_MESSAGE_INTERVAL)
    sys_status_rate_hz: 5.0       # Hz, SYS_STATUS requested
    failsafe_policy: failsafe_mode  # failsafe_mode: a lost subplane sends the other (and both
                                  # on stale commands) to its failsafe_mode | stop_streaming
    offboard_loss_timeout_s: 1.0  # s, COM_OF_LOSS_T / GUID_TIMEOUT every autopilot must have
                                  # (read with PARAM_REQUEST_READ; set_offboard refused if not)
    heading_alignment: rotate     # rotate (q_d into each autopilot's heading) |
                                  # external_heading (body yaw sent as ODOMETRY) | off
    max_heading_offset_deg: 10.0  # deg, set_offboard refused beyond (or while unknown)
    setpoint_time: clock          # time_boot_ms of the setpoints: clock (the bridge's) |
                                  # command_stamp (the command's stamp: lockstep SITL key)
    clock: steady                 # steady (wall) | lockstep (SITL: wall time until /clock
                                  # moves, then sim time; docs/sitl.md)
    vehicle_file: ''              # paduav.yaml for hover_thrust_n (default: next to this file,
                                  # else the installed config/paduav.yaml)
    rate_feedback: false          # rates_thrust subplanes: omega_d + K log(R_s^T R_d), the
                                  # companion's attitude loop on /paduav/odom and
                                  # /paduav/joint_states (docs/deploy_path.md; without it the
                                  # hinged vehicle loses the vertical). Needs both topics.
    rate_feedback_k: [3.0, 6.5, 2.0]  # 1/s, K about subplane FLU x, y, z (the hinged tune's
                                  # MC_ROLL_P, MC_PITCH_P, MC_YAW_P, config/autopilot.yaml)
    rate_feedback_max_deg: [220.0, 220.0, 200.0]  # deg/s, clip (MC_*RATE_MAX)
    subplane1:
      url: udpin:0.0.0.0:14540    # udpin:HOST:PORT | udpout:HOST:PORT | tcp:HOST:PORT |
                                  # serial:/dev/ttyX[:BAUD]
      baud: 921600                # serial only
      target_system: 1            # MAV_SYS_ID of subplane 1's autopilot; others are ignored
      target_component: 1         # autopilot component (MAV_COMP_ID_AUTOPILOT1)
      source_system: 1            # our system id (default: target_system, as a companion)
      source_component: 191       # MAV_COMP_ID_ONBOARD_COMPUTER
      autopilot: px4              # px4 | ardupilot (mode numbers)
      profile: attitude_thrust    # actuator_controls | attitude_thrust | rates_thrust
      offboard_mode: OFFBOARD     # mode of ~/set_offboard (px4 OFFBOARD, ardupilot GUIDED_NOGPS)
      fallback_mode: previous     # mode to go back to when the other subplane refuses offboard
      failsafe_mode: AUTO.LAND    # pair policy target (default AUTO.LAND; ardupilot LAND)
      rate_feedforward: false     # attitude_thrust: type_mask 7 (rates ignored); true: 0
      safe_action: stop_streaming  # stop_streaming (autopilot failsafe after COM_OF_LOSS_T) |
                                   # level_hover (level attitude, hover_thrust_n)
      # hover_thrust_n: N, level_hover thrust; default m_L g / 2 from vehicle_file (18.41 N)
      torque_max_nm: [2.0, 2.0, 0.5]   # N m, actuator_controls normalisation per FLU axis
      thrust_calibration:         # N <-> normalised thrust; from a thrust-stand test
        type: table               # table | quadratic (coefficients: [c0, c1, c2]) |
                                  # linear (thrust_max_n: ...)
        u: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        thrust_n: [0.0, 3.2, 10.4, 20.0, 30.4, 40.0]
      signing_key_file: ''        # MAVLink 2 signing key (64 hex chars or 32 bytes); '' = off
      signing_link_id: 1
      allow_unsigned: false       # with a key: accept unsigned frames too (not recommended)
      limits:                     # plausibility: beyond these a command is rejected, not clipped
        thrust_n: 100.0
        thrust_min_n: -1.0
        torque_nm: 10.0
        rate_deg: 1146.0          # deg/s (20 rad/s); or rate: [rad/s]
        quat_norm_tol: 0.1
    subplane2:
      url: udpin:0.0.0.0:14541
      target_system: 2
      target_component: 1
      source_system: 2
      autopilot: px4
      profile: attitude_thrust
      safe_action: stop_streaming
      thrust_calibration:
        type: table
        u: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        thrust_n: [0.0, 3.2, 10.4, 20.0, 30.4, 40.0]
