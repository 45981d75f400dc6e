# Simulated subplane flight controllers (paduav_sim.autopilot): one PX4-like multicopter stack
# per subplane, flown by `scenario --actuation autopilot --profile ...` (docs/deploy_path.md).
# Format: a ROS 2 parameter file, read with paduav_control.core.params.read_parameter_tree.
# SI units; keys ending in _deg are degrees (converted once, on load). Unknown keys are errors.
# Sources: PX4 v1.14 parameter defaults (mc_att_control_params.c, mc_rate_control_params.c,
# sensors/vehicle_angular_velocity/imu_gyro_parameters.c, control_allocator module.yaml).
/**:
  ros__parameters:
    airframe:                     # the subplane quadrotor itself (one per subplane, same frame)
      arm_length: 0.225           # m, rotor centre to frame centre (450 mm motor-to-motor frame)
      rotor_thrust_max: 10.0      # N, per rotor at full command (4 x 10 N = vehicle.thrust_max)
      rotor_moment_ratio: 0.025   # m, k_m: rotor yaw moment / rotor thrust (PX4 CA_ROTORn_KM);
                                  # 4 x 10 N x 0.025 m = 1.0 N m full-scale yaw authority
      motor_time_constant: 0.03   # s, first-order rotor thrust lag (ESC + rotor inertia)
    rates:
      attitude_rate_hz: 250.0     # Hz, mc_att_control loop (runs on each attitude estimate)
      rate_rate_hz: 1000.0        # Hz, mc_rate_control + control_allocator (on each gyro sample)
    sensors:                      # the autopilot's own IMU and estimator (not the body odometry)
      gyro_noise: 0.005           # rad/s, white noise std per gyro sample (per axis)
      gyro_bias: [0.002, -0.001, 0.003, -0.002, 0.002, -0.003]  # rad/s, residual gyro bias
                                  # left by the estimator (about 0.1-0.2 deg/s), FRD:
                                  # subplane 1 (x, y, z), subplane 2 (x, y, z); assumed
      attitude_noise_deg: 0.1     # deg, white noise std of the attitude estimate (per axis)
      heading_offset_deg: [2.0, -1.5]  # deg, each estimator's heading minus the true (ROS
                                  # world) heading, subplane 1 and 2 (magnetometer / EKF yaw
                                  # against the motion-capture frame); assumed
      gyro_cutoff_hz: 40.0        # Hz, IMU_GYRO_CUTOFF (2-pole Butterworth)
      dgyro_cutoff_hz: 30.0       # Hz, IMU_DGYRO_CUTOFF, filter of the D-term's derivative
    offboard:
      com_of_loss_t: 1.0          # s, COM_OF_LOSS_T: setpoint gap before the offboard failsafe
    tunes:                        # gains per tune; `--tune NAME` selects one
      stock:                      # PX4 v1.14 defaults: a single ~1 kg quadrotor
        mc_roll_p: 6.5            # 1/s, MC_ROLL_P
        mc_pitch_p: 6.5           # 1/s, MC_PITCH_P
        mc_yaw_p: 2.8             # 1/s, MC_YAW_P
        mc_yaw_weight: 0.4        # -, MC_YAW_WEIGHT
        mc_rollrate_max_deg: 220.0   # deg/s, MC_ROLLRATE_MAX
        mc_pitchrate_max_deg: 220.0  # deg/s, MC_PITCHRATE_MAX
        mc_yawrate_max_deg: 200.0    # deg/s, MC_YAWRATE_MAX
        rate_p: [0.15, 0.15, 0.2]    # 1/(rad/s), MC_{ROLL,PITCH,YAW}RATE_P (normalised torque)
        rate_i: [0.2, 0.2, 0.1]      # 1/rad, MC_*RATE_I
        rate_d: [0.003, 0.003, 0.0]  # s/rad, MC_*RATE_D
        rate_ff: [0.0, 0.0, 0.0]     # 1/(rad/s), MC_*RATE_FF
        rate_k: [1.0, 1.0, 1.0]      # -, MC_*RATE_K
        rate_int_lim: [0.3, 0.3, 0.3]  # -, MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
        yaw_torque_cutoff_hz: 2.0    # Hz, MC_YAW_TQ_CUTOFF (0 disables)
        airmode: 0                   # MC_AIRMODE: 0 disabled, 1 roll/pitch, 2 roll/pitch/yaw
      hinged:                     # the hinged PADUAV (docs/deploy_path.md): through the hinges a
                                  # subplane's roll and yaw axes see 0.026 or 0.235 kg m^2
                                  # (level / vertical, swapped), 1.6x to 14x a lone subplane
        mc_roll_p: 3.0            # 1/s, below the slow (vertical) roll rate loop
        mc_pitch_p: 6.5           # 1/s, pitch = the hinge axis: the subplane alone, stock
        mc_yaw_p: 2.0             # 1/s
        mc_yaw_weight: 0.4
        mc_rollrate_max_deg: 220.0
        mc_pitchrate_max_deg: 220.0
        mc_yawrate_max_deg: 200.0
        rate_p: [0.4, 0.15, 0.6]     # roll and yaw rate P raised for the 0.235 kg m^2 case
        rate_i: [0.2, 0.2, 0.1]
        rate_d: [0.006, 0.003, 0.01]  # D keeps the 0.026 kg m^2 case damped (zeta >= 0.5)
        rate_ff: [0.0, 0.0, 0.0]
        rate_k: [1.0, 1.0, 1.0]
        rate_int_lim: [0.3, 0.3, 0.3]
        yaw_torque_cutoff_hz: 0.0    # no 2 Hz yaw torque filter: it leaves the level yaw
                                     # loop (0.235 kg m^2) with zeta 0.04
        airmode: 0
        companion_rate_feedback: true       # rates_thrust: the companion closes the attitude
        companion_k_attitude: [3.0, 6.5, 2.0]  # loop (1/s, as MC_ROLL_P, MC_PITCH_P, MC_YAW_P)
        companion_heading_alignment: true   # attitude_thrust: q_d in each autopilot's heading
                                            # (the bridge's heading_alignment: rotate)
