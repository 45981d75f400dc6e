# PADUAV stack configuration: one file for every node and for the headless scenario runner.
# Format: a ROS 2 parameter file. "/**" applies the parameters to every node; nested keys become
# dotted parameter names (vehicle.mass_subplane, gains.k_p, ...). The control library loads the
# same file (paduav_control.core.params.load_params).
# Units are SI; keys ending in _deg are degrees and are converted to radians once, on load.
/**:
  ros__parameters:
    vehicle:                      # source: paper Table 1 (estimated parameters of the prototype)
      mass_subplane: 1.251        # kg, m_i, each sub-quadrotor
      mass_body: 1.251            # kg, m_b, the centre stack
      inertia_subplane: [0.0167, 0.021, 0.0167]   # kg m^2, J_i = diag(J_ixx, J_iyy, J_izz)
      inertia_body: [0.019, 0.021, 0.039]         # kg m^2, J_b = diag
      arm_length: 0.4             # m, p_ix: distance from each quadrotor centre to the body
                                  # centre along body x (docs/conventions.md says why)
      thrust_max: 40.0            # N, T_max per quadrotor
      torque_max: [2.0, 2.0, 0.5]  # N m, |tau_i| limit per axis (subplane FLU); not in the paper:
                                  # a typical 1.25 kg quadrotor, enforced and reported
      gravity: 9.81               # m/s^2
    gains:                        # source: paper Table 2
      k_p: 1.2                    # 1/s^2, position gain (scaled by m_L, eq. 55)
      k_v: 1.2                    # 1/s, velocity gain
      k_xi: 2.0                   # 1/s^2, attitude gain (scaled by M_res, eq. 55)
      k_omega: 5.0                # 1/s, angular-rate gain
      k_p_beta: 2.0               # N m/rad, joint angle gain (eq. 64)
      k_d_beta: 5.0               # N m s/rad, joint rate gain
      hysteresis_delta: 0.1       # rad, delta of the hybrid jump set (eq. 27-28)
