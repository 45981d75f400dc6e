# The controller extensions beyond the paper, for real hardware (docs/conventions.md "Beyond the
# paper"): a partial parameter file merged over config/paduav.yaml
# (`scenario ... --config config/profiles/hardware.yaml`, `campaign ... --config ...`,
# `stack ... --config ...`). config/paduav.yaml ships these values; the profile names them, so
# that a run says it flies them whatever the shipped file holds. Every runner implements them:
# the headless chain and the node stack (docs/node_stack.md, "Extensions beyond the paper").
/**:
  ros__parameters:
    gains:
      k_p: 1.6                    # 1/s^2, position gain (Table 2: 1.2) and
      k_v: 2.0                    # 1/s, velocity gain (1.2), with integral_gain 0.5: poles
                                  # -0.62 +- 0.52j, -0.76; disturbance-force error std x 0.62;
                                  # PM 58 deg (44) over the attitude loop, 44 (38) over the
                                  # joint loop (docs/conventions.md, "Position loop gains")
      omega_filter_tau: 0.05      # s, low pass of omega_d (shipped 0.02): the feed-forward
      omega_dot_filter_tau: 0.1   # s, of omega_dot_d (0.02): torque noise M sigma/(tau1 tau2),
                                  # 3.2 -> 0.25 N m at the vertical (docs/conventions.md,
                                  # "Feed-forward filtering")
      k_xi_roll: 39.0625          # 1/s^2, body x (roll) axis: both poles at -6.25 1/s (pitch and
      k_omega_roll: 12.5          # 1/s  yaw -2.5), designed like the joint loop
                                  # (docs/conventions.md "Attitude gains")
      k_p_beta: 0.8203125         # N m/rad, joint loop at w_n 6.25 rad/s, damping 1: worst case
      k_d_beta: 0.2625            # N m s/rad  GM 3.1, PM 30.5 deg over delays 0-0.02 s and
                                  # rotor lag 0-0.05 s (docs/conventions.md "Joint loop design")
    control:
      integral_gain: 0.5          # 1/s^3, k_i of the position integral (Routh bound
                                  # k_v k_p / 1.3 = 2.46 with a 30 % heavier plant)
      force_management: true      # force projected onto the measured body x-z plane, tapered
      thrust_projection: true     # thrust times max(0, cos(beta - beta_d)) per subplane
      torque_priority: true       # eq. 63 within the torque limits, roll before yaw
      torque_at_measured_joints: true  # eq. 63 at the measured joint angles
