# MAVLink bridge on a companion computer (e.g. Raspberry Pi 5 / Jetson, Ubuntu 24.04 aarch64)
# wired to the two subplane flight controllers by UART (TELEM2 on PX4, SERIALn on ArduPilot).
# Udev names (/dev/paduav_fc1, /dev/paduav_fc2) are recommended so the two never swap:
# see docs/mavlink_bridge.md. Only the keys that differ from the defaults are given.
/mavlink_bridge:
  ros__parameters:
    stream_rate_hz: 50.0
    command_timeout_s: 0.2
    heartbeat_timeout_s: 3.0
    failsafe_policy: failsafe_mode   # a lost subplane sends the other to its failsafe_mode
    offboard_loss_timeout_s: 1.0  # s, set COM_OF_LOSS_T (fc1) and GUID_TIMEOUT (fc2) to this
    subplane1:                    # PX4 (<= 1.13 or custom) with the torque/thrust interface
      url: serial:/dev/paduav_fc1:921600   # PX4: MAV_1_CONFIG = TELEM2, SER_TEL2_BAUD = 921600
      target_system: 1
      autopilot: px4
      profile: attitude_thrust
      safe_action: stop_streaming
      thrust_calibration:
        type: quadratic           # T(u) = c0 + c1 u + c2 u^2 [N]
        coefficients: [0.0, 8.0, 32.0]
      signing_key_file: ''        # e.g. /etc/paduav/mavlink_signing_fc1.key (see docs)
    subplane2:                    # ArduCopter in GUIDED_NOGPS, GUID_OPTIONS bit 3 (8) set so that
      url: serial:/dev/paduav_fc2:921600   # "thrust" is thrust, not climb rate; SERIAL2_BAUD 921
      target_system: 2
      autopilot: ardupilot
      profile: attitude_thrust
      offboard_mode: GUIDED_NOGPS
      fallback_mode: ALT_HOLD
      safe_action: stop_streaming  # the same on both subplanes (one policy for the pair)
      failsafe_mode: LAND         # where the pair policy sends it (subplane 1: AUTO.LAND)
      thrust_calibration:
        type: quadratic
        coefficients: [0.0, 8.0, 32.0]
      signing_key_file: ''        # e.g. /etc/paduav/mavlink_signing_fc2.key (see docs)
