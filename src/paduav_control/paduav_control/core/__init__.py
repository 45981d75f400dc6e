"""ROS-free control core of the PADUAV stack (numpy/scipy only; no rclpy, no *_msgs).

Conventions: ``docs/conventions.md`` (world ENU, body/subplane FLU, quaternions (x, y, z, w),
subplane 1 at +x, subplane 2 at -x, ``R_body_subplane_i = Ry(beta_i)``).

Public API (other packages code against these names; optional keyword arguments may be added)
----------------------------------------------------------------------------------------------
``so3``
    hat(w)->(3,3); vee(W)->(3,); exp_so3(xi)->(3,3); log_so3(R)->(3,) (|xi| <= pi, robust near
    0 and pi); dexp(xi)->(3,3); dexp_inv(xi)->(3,3); quat_to_matrix(q_xyzw)->(3,3);
    matrix_to_quat(R)->(4,) xyzw with w >= 0; euler_zyx_to_matrix(phi, theta, psi)->(3,3);
    matrix_to_euler_zyx(R)->(phi, theta, psi); geodesic_error(Ra, Rb)->float [rad];
    Rx(a), Ry(a), Rz(a)->(3,3); wrap_pi(a)->float in [-pi, pi).
``position``
    PositionController(mass, k_p, k_v); .set_gains(k_p, k_v) (scalars or (3,) diagonals);
    .update(p, v, ref: FlatReference) -> F_ext_d (3,) [N, world, net force, no gravity];
    .force(p, v, p_d, v_d, a_d) the same on floats (3-tuple).
``allocation``
    FlatnessAllocator(mass, gravity, force_eps=0.1, omega_filter_tau=0.02,
    omega_dot_filter_tau=0.02, omega_d_max=20.0, omega_dot_d_max=200.0, z3_rate_max=20.0) and
    BaselineAllocator (same signature); .set_params(**same names) (validated setter);
    .initial_memory() -> AllocationMemory;
    .update(F_ext_d, ref, memory, dt) -> (AttitudeSetpoint, AllocationMemory);
    .allocate(F_ext_d 3-tuple, theta, psi, memory, dt) -> (R_0d flat 9-tuple, F0 3-tuple,
    AllocationMemory) (the same on floats, no checks; rates in memory.omega_d / omega_dot_d).
    allocate_singularity_free(F_nograv, theta, psi, z3_prev=None, force_eps=0.1, dt=None,
    z3_rate_max=20.0) -> dict(R_0d, R_l, F0, z1, z3, phibar, z3_lag, zero_force).
``attitude``
    HybridAttitudeController(M_res (3,3) or (3,), k_xi, k_omega, delta); .set_gains(k_xi=None,
    k_omega=None, delta=None); .initial_memory() -> AttitudeMemory;
    .update(q, omega, setpoint: AttitudeSetpoint, memory) -> (tau_b (3,) [N m body],
    AttitudeMemory); .torque(R flat 9-tuple, omega, R_d flat 9-tuple, omega_d, omega_dot_d,
    memory) -> (tau_b 3-tuple, AttitudeMemory) (the same on floats, no checks);
    residual_inertia(vehicle: VehicleParams) -> (3,3) M_res.
``thrust_allocation``
    ThrustAllocator(arm_length, thrust_max, method='min_dbeta'|'equal_split',
    beta_dot_filter_tau=0.02, thrust_eps=1e-6, reg_weight=1e-2); .set_limits(thrust_max=None,
    beta_dot_filter_tau=None, thrust_eps=None, reg_weight=None);
    .initial_memory(beta=(0, 0)) -> ThrustMemory;
    .update(force_body (3,), tau_b (3,), memory, dt) -> (ThrustAllocation, ThrustMemory);
    ThrustAllocation fields: thrust, beta_d, beta_dot_d, tau_x, tau_z (2,), saturated,
    saturated_each, thrust_unclipped, T_x, T_z; .allocate(F_b,x, F_b,z, tau_b 3-tuple, memory,
    dt) -> (ThrustSplit of 2-tuples, ThrustMemory) (the same on floats, no checks).
``actuation``
    body_wrench(T (2,), beta (2,), tau_sub (2,3), arm_length, include_joint_torque=False)
    -> (F_b (3,), tau_b (3,)) [eq. 45, body frame].
``joint``
    JointTracker(k_p_beta, k_d_beta); .update(beta, beta_dot, beta_d, beta_dot_d) -> tau_y
    (float for scalars, (2,) for arrays; eq. 64 with the wrapped angle difference);
    .torque(beta, beta_dot, beta_d, beta_dot_d) the same on floats.
``filters``
    lowpass_derivative(y_prev, dx, dt, tau) -> tuple; clip_norm(v, v_max) -> 3-tuple;
    clip_abs(v, v_max) -> (tuple, clipped) (plain floats).
``controller``
    PaduavController(params: PaduavParams, allocation='singularity_free'|'baseline',
    thrust_method='min_dbeta'); .reset(); .update(state: BodyState, ref: FlatReference, dt)
    -> ControlOutput(commands, setpoint, force_world, force_nograv, tau_body, allocation,
    xi_e, attitude_jumps, thrust_saturated, torque_saturated, saturated, valid, t).
    Attributes: .position, .allocator, .attitude, .thrust, .joint, .M_res, .torque_max.
``errors``
    InvalidInput (ValueError): raised by ``PaduavController.update`` and the modules on a
    NaN/Inf input; the memory is left untouched so the caller can skip the sample.
    NumericalError (FloatingPointError): a non-finite internal result (a bug; never expected).
    finite_floats(name, x, n) -> list of n floats, finite_float(name, x) -> float: the one
    input check of every ``update`` (InvalidInput naming the field); check_finite, all_finite.

Each module has ONE implementation of its equations, on plain Python floats (the float forms
above: ``force``, ``allocate``, ``torque``); ``update`` converts and checks its inputs, calls
it and returns numpy arrays / dataclasses (the nodes' API). ``PaduavController.update`` checks
the state and reference once and chains the float forms.
"""
