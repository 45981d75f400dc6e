# The paper's controller (Sun et al. 2025, Table 2 and eqs. 31-35, 55, 64 as printed): a partial
# parameter file merged over config/paduav.yaml (`--config config/profiles/paper.yaml`). It sets
# the extensions beyond the paper off and the gains back to those of the paper reproduction
# (k_d_beta 2.0: Table 2's 5.0 is unstable with the paper's own joint delay, see paduav.yaml).
# docs/results/ (case 1 and case 2) are flown with this profile.
/**:
  ros__parameters:
    gains:
      k_p: 1.2                    # 1/s^2, Table 2
      k_v: 1.2                    # 1/s, Table 2
      k_xi: 2.0                   # 1/s^2, Table 2
      k_omega: 5.0                # 1/s, Table 2
      k_xi_roll: 2.0              # 1/s^2, the same gains on every axis (Table 2)
      k_omega_roll: 5.0           # 1/s
      k_p_beta: 2.0               # N m/rad, Table 2
      k_d_beta: 2.0               # N m s/rad
      omega_filter_tau: 0.02      # s, the feed-forward filters of the paper reproduction
      omega_dot_filter_tau: 0.02  # s
    control:
      integral_gain: 0.0          # 1/s^3: no integral (eq. 55)
      force_management: false
      thrust_projection: false
      torque_priority: false      # eq. 63 at beta_d, clipped per axis
      torque_at_measured_joints: false
