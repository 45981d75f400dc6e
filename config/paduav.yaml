# PADUAV stack configuration: one file for every node and for the headless scenario runner.
# Format: a ROS 2 parameter file. "/**" applies the parameters to every node; nested keys become
# dotted parameter names (vehicle.mass_subplane, gains.k_p, ...). The control library loads the
# same file (paduav_control.core.params.load_params).
# Units are SI; keys ending in _deg are degrees and are converted to radians once, on load.
# Strict: every key is checked against paduav_control.core.schema.PARAMS_SCHEMA (unknown,
# missing, type, range). This file is the one set of defaults: a partial --config, a scenario's
# params: block and `stack ... --ros-args -p NAME:=VALUE` are merged over it.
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
      k_p: 1.6                    # 1/s^2, position gain (scaled by m_L, eq. 55). Table 2: 1.2
      k_v: 2.0                    # 1/s, velocity gain. Table 2: 1.2. With integral_gain 0.5:
                                  # poles -0.62 +- 0.52j, -0.76; force-noise error std x 0.62;
                                  # PM 58 deg over the attitude loop, 44 over the joint loop
                                  # (docs/conventions.md, "Position loop gains")
      k_xi: 6.25                  # 1/s^2, attitude gain (scaled by M_res, eq. 55). Table 2: 2.0
                                  # (poles -0.44, -4.56 1/s: a 2.3 s time constant). 6.25 with
                                  # k_omega 5 puts both poles at -2.5 1/s, well below the joint
                                  # loop's 6.25 rad/s (the pitch torque follows the joints; -3
                                  # 1/s already fails stressed runs at 40-50 ms of rotor lag);
                                  # GM 8.8, PM 55 deg over the delay/lag envelope
                                  # (docs/conventions.md "Attitude gains")
      k_omega: 5.0                # 1/s, angular-rate gain (Table 2)
      k_xi_roll: 39.0625          # 1/s^2, body x (roll) axis, M_xx = 0.052 kg m^2 (pitch, yaw
      k_omega_roll: 12.5          # 1/s: 0.42, 0.47): no joint in its loop (the roll torque is
                                  # the subplanes' own), so it is designed like the joint loop
                                  # itself: both poles at -6.25 1/s, worst case over delays
                                  # 0-0.02 s and rotor lag 0-0.05 s GM 3.1, PM 30.5 deg
                                  # (docs/conventions.md "Attitude gains"). Paper: k_xi, k_omega
      k_p_beta: 0.8203125         # N m/rad, joint angle gain (eq. 64). Table 2: 2.0. Designed on
                                  # the sampled joint loop with delay and rotor lag
                                  # (core.joint_design, docs/conventions.md "Joint loop
                                  # design"): J_iyy w_n^2 at w_n = 6.25 rad/s
      k_d_beta: 0.2625            # N m s/rad, joint rate gain: 2 J_iyy w_n (damping 1). Table 2
                                  # gives 5.0 (unstable with the 0.01 s joint delay), this file
                                  # had 2.0 (unstable at 0.02 s or with a 30 ms rotor lag:
                                  # tau_y limit-cycles at +-2 N m). Worst case over joint
                                  # delays 0-0.02 s and rotor lag 0-0.05 s: GM 3.1 (9.8 dB),
                                  # PM 30.5 deg, delay margin 0.047 s; at the paper's 0.01 s
                                  # and no lag GM 9.7, PM 67 deg
      hysteresis_delta: 0.1       # rad, delta of the hybrid jump set (eq. 27-28)
      # control-core additions (not in Table 2; docs/conventions.md, "Control core")
      force_eps: 0.1              # N, allocation: projection / zero-force blend threshold
      omega_filter_tau: 0.05      # s, low-pass of the filtered derivative omega_d of R_0,d
                                  # (paper profile: 0.02)
      omega_dot_filter_tau: 0.1   # s, low-pass of omega_dot_d (0.02): torque noise
                                  # M sigma/(tau1 tau2), 3.2 -> 0.25 N m at the vertical
                                  # (docs/conventions.md, "Feed-forward filtering")
      omega_d_max: 20.0           # rad/s, norm clip of the feed-forward omega_d
      z3_rate_max: 20.0           # rad/s, rate limit of z3 (continuity when f crosses local y)
      omega_dot_d_max: 200.0      # rad/s^2, norm clip of the feed-forward omega_dot_d
      beta_dot_filter_tau: 0.02   # s, low-pass of the filtered beta_dot_d
      thrust_reg_weight: 0.01     # -, Tikhonov weight keeping the min-dbeta split bounded
    hinge:                        # the passive joints (assumed: the paper gives no values)
      range_deg: [-150.0, 150.0]  # deg, [beta_min, beta_max] of each joint (end stops)
      stop_stiffness: 50.0        # N m/rad, penalty spring of the end stop beyond the range
      stop_damping: 1.0           # N m s/rad, end-stop damping while in contact
      friction_viscous: 0.0       # N m s/rad, viscous hinge friction (0: frictionless, paper)
      friction_coulomb: 0.0       # N m, Coulomb hinge friction (0: frictionless, paper)
      friction_smoothing: 0.05    # rad/s, the Coulomb term is tanh(beta_dot / this) smoothed
    control:                      # extensions beyond the paper (core.options; docs/conventions.md
                                  # "Beyond the paper"), on for real hardware in every runner:
                                  # headless (scenario, campaign) and the node stack (integral in
                                  # position_controller, force management in attitude_controller,
                                  # thrust projection in the joint trackers; docs/node_stack.md).
                                  # The paper's controller: config/profiles/paper.yaml
      integral_gain: 0.5          # 1/s^3, k_i of the position integral, 0 .. k_v k_p / 1.3 (Routh
                                  # bound 2.46 with a 30 % heavier plant); 0: eq. 55
      integral_force_max: 15.0    # N, > 0, bound of the integral force per world axis (0.4 m_L g)
      integral_error_clip: 0.5    # m, > 0, clip of the integrated position error per axis
      integral_hold_error_deg: 30.0  # deg, (0, 180]: integration frozen above this attitude error
      force_management: true      # project the force onto the measured body x-z plane, taper it
      force_taper_start_deg: 45.0  # deg, [0, end): full force up to this attitude error
      force_taper_end_deg: 120.0  # deg, (start, 180]: force_taper_min from this error on
      force_taper_min: 0.3        # -, [0, 1], force scale at large attitude errors
      thrust_projection: true     # thrust times max(0, cos(beta - beta_d)) per subplane
      torque_priority: true       # eq. 63 within vehicle.torque_max, roll before yaw (scaled,
                                  # not clipped per axis: no yaw demand turns into roll)
      torque_at_measured_joints: true  # eq. 63 at the measured joint angles (not beta_d)
    sim:                          # plant simulator (paduav_sim), issue 4
      physics_rate_hz: 1000.0     # Hz, fixed-step RKMK4 rate of the multibody dynamics
      control_rate_hz: 200.0      # Hz, controller rate (headless runner and plant node)
      rotor_time_constant: 0.0    # s, first-order lag of thrust and torque; 0 disables (paper)
      clip_torque: true           # clip tau_i to +-vehicle.torque_max at the plant
      divergence_position_error: 5.0  # m, the runner stops when |p - p_d| exceeds this
      physics_backend: auto       # auto | compiled | python: RKMK4 substeps in the C kernel
                                  # (paduav_sim/_physics.c) or the Python reference; same bits
    delays:                       # s, transport delay per feedback stream (paper Section 5)
      position: 0.02              # s, GPS-like localisation
      velocity: 0.02              # s
      attitude: 0.01              # s, IMU and filter latency
      angular_velocity: 0.01      # s
      joint_angle: 0.01           # s, joint encoder link
      joint_rate: 0.01            # s
    noise:                        # white Gaussian measurement noise, standard deviation per axis
      position: 0.005             # m (world)
      velocity: 0.01              # m/s (world)
      attitude_deg: 0.2           # deg, rotation vector about body axes
      angular_velocity: 0.01      # rad/s (body)
      joint_angle_deg: 0.2        # deg
      joint_rate: 0.02            # rad/s
    disturbance:                  # persistent external disturbance (paper Section 5, no values)
      force: [0.2, -0.2, 0.0]     # N, constant world force at the body centre
      torque: [0.0, 0.0, 0.0]     # N m, constant body torque (body FLU)
      force_std: 0.3              # N, Gaussian part per world axis, held resample_period
      torque_std: 0.01            # N m, Gaussian part per body axis
      resample_period: 0.05       # s
    nodes:                        # ROS 2 node stack (paduav_control.nodes, docs/node_stack.md)
      controller: singularity_free  # position-control allocation: singularity_free | baseline
      thrust_method: min_dbeta    # thrust split of Algorithm 1: min_dbeta | equal_split
      diagnostics_period: 1.0     # s (wall clock), period of each node's /diagnostics status
      stale_timeout: 2.0          # s (wall clock), an input silent this long is reported stale
      qos_depth: 10               # history depth of every data topic (RELIABLE, KEEP_LAST)
      plant:                      # plant_simulator node (paduav_sim.plant_node)
        mode: lockstep            # lockstep (deterministic) | realtime (wall-clock pacing)
        command_timeout: 2.0      # s (wall), lockstep: wait for a step's commands, then report
        resend_after: 0.5         # s (wall), lockstep: publish a step once more when its
                                  # commands are late (a lost message); 0 never
        timeout_action: hold_last  # command after a timeout / for a stale command: hold_last | zero
        max_consecutive_timeouts: 5  # abort the run (exit 3) after this many in a row; 0 never
        max_command_age: 0.05     # s (sim), realtime: an older command is stale
        wait_for_graph: true      # lockstep: start when every node of the stack is connected
        startup_timeout: 60.0     # s (wall), then start anyway (reported)
        startup_settle: 0.5       # s (wall), between a complete graph and the first step
        visualization_rate: 20.0  # Hz (sim), markers and /tf while subscribed; 0 off
        tf_joints: true           # /tf also base_link -> subplane1/2 (false: leave them to
                                  # robot_state_publisher)
        heartbeat_period: 0.25    # s (wall), period of /paduav/sim/heartbeat: the nodes tell a
                                  # plant that waits (graph, a command) from a dead one
        realtime_grace_periods: 1  # realtime: ticks a step waits past its due tick for its own
                                  # commands (late), then it holds the newest ones (missed)
        latency_budget: 0.005     # s (wall), realtime: WARN when the end-to-end latency p99
                                  # (odometry published -> both commands back) exceeds it
    stack:                        # the `stack` runner (paduav_control.nodes.stack)
      executor: single            # single (SingleThreadedExecutor) | events (EventsExecutor)
      layout: processes           # lockstep default: processes | composed | direct
      realtime_layout: direct     # --mode realtime default: one process, loop topics in-process
      realtime_executor: events   # --mode realtime default executor
      stop_grace: 8.0             # s, SIGINT -> SIGTERM -> SIGKILL grace when stopping
    recording:                    # `stack --record BAG` (rosbags library, rosbag2 format)
      storage: mcap               # mcap | sqlite3
