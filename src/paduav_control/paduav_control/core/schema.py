"""Strict configuration schemas: the key table of the parameter file, one section per table.

ROS-free. Every key of ``config/paduav.yaml`` is one :class:`Key` here, in its section (type,
unit, range, description, all in one place); :data:`PARAMS_SCHEMA` gathers the sections and
:data:`PLANT_SCHEMA` the plant's truth in a scenario. The validator that checks a YAML tree
against a schema (unknown keys with the nearest valid one, missing keys, ``_deg`` angles
converted once, ranges and choices) is :mod:`paduav_control.core.validation`; its names are
re-exported here (``schema.validate``, ``schema.ConfigError``, ``schema.Key``, ...; the
polymorphic entries ``Variant``, ``ListOf``, ``Section`` only from there). The
scenario files' schema is :mod:`paduav_control.core.scenario_schema` (``SCENARIO_SCHEMA``,
``INITIAL``, ...; also reachable as ``schema.SCENARIO_SCHEMA``).

Adding a key: add one :class:`Key` to its section here, its value (with unit and source) to
``config/paduav.yaml``; the nodes declare it from the same descriptor (``docs/configuration``
section of ``docs/scenarios.md``).
"""

import math

from .validation import (  # noqa: F401 - re-exported: the schema API
    _nonneg,
    _pos,
    BOOL,
    ConfigError,
    flatten,
    FLOAT,
    INT,
    Key,
    lookup,
    merge,
    nearest,
    set_dotted,
    STR,
    validate,
    VEC,
    where,
)

# --------------------------------------------------------------------------------------------
# The parameter file: config/paduav.yaml (one section per table; values and sources there)
# --------------------------------------------------------------------------------------------


VEHICLE = {
    'mass_subplane': _pos('kg', 'mass m_i of each sub-quadrotor (Table 1)', 100.0),
    'mass_body': _pos('kg', 'mass m_b of the central body (Table 1)', 100.0),
    'inertia_subplane': Key(VEC, 'kg m^2', 'diagonal inertia J_i of each sub-quadrotor',
                            0.0, 10.0, low_open=True, length=3),
    'inertia_body': Key(VEC, 'kg m^2', 'diagonal inertia J_b of the central body', 0.0, 10.0,
                        low_open=True, length=3),
    'arm_length': _pos('m', 'distance p_ix of each quadrotor centre to the body centre', 10.0),
    'thrust_max': _pos('N', 'maximum thrust T_max per quadrotor', 1000.0),
    'torque_max': Key(VEC, 'N m', 'torque limit per subplane axis', 0.0, 100.0, low_open=True,
                      length=3),
    'gravity': _pos('m/s^2', 'gravitational acceleration', 100.0),
}

GAINS = {
    'k_p': _pos('1/s^2', 'position gain (scaled by m_L, eq. 55)'),
    'k_v': _pos('1/s', 'velocity gain (eq. 55)'),
    'k_xi': _pos('1/s^2', 'attitude gain (scaled by M_res, eq. 55)'),
    'k_omega': _pos('1/s', 'angular-rate gain (eq. 55)'),
    'k_xi_roll': _pos('1/s^2', 'attitude gain of the body x (roll) axis (scaled by M_res)'),
    'k_omega_roll': _pos('1/s', 'angular-rate gain of the body x (roll) axis'),
    'k_p_beta': _pos('N m/rad', 'joint angle gain (eq. 64)'),
    'k_d_beta': _pos('N m s/rad', 'joint rate gain (eq. 64)'),
    'hysteresis_delta': _pos('rad', 'hysteresis width delta of the hybrid jump set '
                             '(eqs. 27-28)', math.pi),
    'force_eps': _pos('N', 'allocation projection / zero-force threshold'),
    'omega_filter_tau': _pos('s', 'low-pass time constant of the filtered omega_d'),
    'omega_dot_filter_tau': _pos('s', 'low-pass time constant of the filtered omega_dot_d'),
    'omega_d_max': _pos('rad/s', 'norm clip of the feed-forward omega_d'),
    'z3_rate_max': _pos('rad/s', 'rate limit of z3 (degenerate-force continuity)'),
    'omega_dot_d_max': _pos('rad/s^2', 'norm clip of the feed-forward omega_dot_d'),
    'beta_dot_filter_tau': _pos('s', 'low-pass time constant of the filtered beta_dot_d'),
    'thrust_reg_weight': _pos('', 'Tikhonov weight of the min-dbeta thrust split'),
}

HINGE = {
    'range': Key(VEC, 'rad', 'mechanical range [beta_min, beta_max] of each passive joint '
                 '(up to 10 turns each way: a wide range is a continuous joint)',
                 -20.0 * math.pi, 20.0 * math.pi, length=2, deg=True),
    'stop_stiffness': _nonneg('N m/rad', 'stiffness of the end stop (penalty spring beyond '
                              'the range)'),
    'stop_damping': _nonneg('N m s/rad', 'damping of the end stop while in contact'),
    'friction_viscous': _nonneg('N m s/rad', 'viscous friction of each hinge'),
    'friction_coulomb': _nonneg('N m', 'Coulomb friction of each hinge (smoothed)'),
    'friction_smoothing': _pos('rad/s', 'joint rate over which the Coulomb friction '
                               'reaches its value (tanh)'),
}

CONTROL = {   # extensions beyond the paper (core.options, docs/conventions.md "Beyond the paper")
    'integral_gain': _nonneg('1/s^3', 'gain k_i of the position integral (0: the paper, '
                             'eq. 55)', 10.0),
    'integral_force_max': _pos('N', 'bound of the integral force per world axis', 1000.0),
    'integral_error_clip': _pos('m', 'clip of the integrated position error per axis', 100.0),
    'integral_hold_error': Key(FLOAT, 'rad', 'attitude error above which the integral is '
                               'frozen', 0.0, math.pi, low_open=True, deg=True),
    'force_management': Key(BOOL, '', 'project the desired force onto the measured body x-z '
                            'plane and taper it with the attitude error'),
    'force_taper_start': Key(FLOAT, 'rad', 'attitude error up to which the full force is '
                             'commanded', 0.0, math.pi, deg=True),
    'force_taper_end': Key(FLOAT, 'rad', 'attitude error from which force_taper_min applies',
                           0.0, math.pi, low_open=True, deg=True),
    'force_taper_min': Key(FLOAT, '', 'force scale at large attitude errors', 0.0, 1.0),
    'thrust_projection': Key(BOOL, '', 'each thrust times max(0, cos(beta - beta_d))'),
    'torque_priority': Key(BOOL, '', 'eq. 63 within the subplane torque limits, roll before '
                           'yaw (scaled, not clipped per axis)'),
    'torque_at_measured_joints': Key(BOOL, '', 'eq. 63 at the measured joint angles instead '
                                     'of beta_d'),
}

SIM = {
    'physics_rate_hz': _pos('Hz', 'fixed-step RKMK4 rate of the multibody dynamics', 1e6),
    'control_rate_hz': _pos('Hz', 'controller rate (headless runner and plant node)', 1e5),
    'rotor_time_constant': _nonneg('s', 'first-order lag of thrust and torque; 0 disables', 10.0),
    'clip_torque': Key(BOOL, '', 'clip tau_i to +-vehicle.torque_max at the plant'),
    'divergence_position_error': _pos('m', 'the run stops when |p - p_d| exceeds this'),
    'physics_backend': Key(STR, '', 'RKMK4 substeps in the C kernel or the Python reference',
                           choices=('auto', 'compiled', 'python')),
}

STREAMS = ('position', 'velocity', 'attitude', 'angular_velocity', 'joint_angle', 'joint_rate')

DELAYS = {name: _nonneg('s', f'transport delay of the {name} feedback', 10.0)
          for name in STREAMS}

NOISE = {
    'position': _nonneg('m', 'noise std of the position (world)'),
    'velocity': _nonneg('m/s', 'noise std of the velocity (world)'),
    'attitude': _nonneg('rad', 'noise std of the attitude (rotation vector, body)', deg=True),
    'angular_velocity': _nonneg('rad/s', 'noise std of the angular velocity (body)'),
    'joint_angle': _nonneg('rad', 'noise std of the joint angles', deg=True),
    'joint_rate': _nonneg('rad/s', 'noise std of the joint rates'),
}

DISTURBANCE = {
    'force': Key(VEC, 'N', 'constant world force at the body centre', length=3),
    'torque': Key(VEC, 'N m', 'constant body torque (body FLU)', length=3),
    'force_std': _nonneg('N', 'Gaussian part of the force per world axis'),
    'torque_std': _nonneg('N m', 'Gaussian part of the torque per body axis'),
    'resample_period': _pos('s', 'the Gaussian part is held this long'),
}

NODES = {
    'controller': Key(STR, '', 'position-control allocation', choices=('singularity_free',
                                                                        'baseline')),
    'thrust_method': Key(STR, '', 'thrust split of Algorithm 1',
                         choices=('min_dbeta', 'equal_split')),
    'diagnostics_period': _pos('s', 'period of the /diagnostics status (wall clock)', 60.0,
                               read_only=True),
    'stale_timeout': _pos('s', 'an input silent for this long (wall clock) is reported stale',
                          3600.0),
    'qos_depth': Key(INT, '', 'history depth of every data topic', 1, 1000, read_only=True),
    'plant': {
        'mode': Key(STR, '', 'lockstep (deterministic) or realtime (wall-clock pacing)',
                    choices=('lockstep', 'realtime'), read_only=True),
        'command_timeout': _pos('s', 'lockstep: wall time to wait for the commands of a step',
                                3600.0),
        'resend_after': _nonneg('s', 'lockstep: publish a step once more when its commands '
                                'are late; 0 never', 3600.0),
        'timeout_action': Key(STR, '', 'command after a timeout or for a stale command',
                              choices=('hold_last', 'zero')),
        'max_consecutive_timeouts': Key(INT, '', 'abort the run after this many timeouts in '
                                        'a row; 0 never', 0, 1000000),
        'max_command_age': _pos('s', 'realtime: an older command (sim time) is stale', 10.0),
        'wait_for_graph': Key(BOOL, '', 'lockstep: start when every node is connected',
                              read_only=True),
        'startup_timeout': _nonneg('s', 'wall time to wait for the graph', 3600.0,
                                   read_only=True),
        'startup_settle': _nonneg('s', 'wall time between a complete graph and the first step',
                                  60.0, read_only=True),
        'visualization_rate': _nonneg('Hz', 'rate (sim time) of /paduav/visualization and /tf '
                                      'while they have subscribers; 0 disables both', 1000.0,
                                      read_only=True),
        'tf_joints': Key(BOOL, '', 'also publish base_link -> subplane1/2 on /tf (false: '
                         'robot_state_publisher does, from the ground-truth joint states)',
                         read_only=True),
        'heartbeat_period': _pos('s', 'wall-clock period of the heartbeat on '
                                 '/paduav/sim/heartbeat (the nodes tell a waiting plant from '
                                 'a dead one)', 10.0, read_only=True),
        'realtime_grace_periods': Key(INT, '', 'realtime: timer ticks a step waits past its due '
                                      'tick for its own commands before it is taken with the '
                                      'held ones (missed)', 0, 100, read_only=True),
        'latency_budget': _pos('s', 'realtime: WARN when the p99 of the end-to-end latency '
                               '(odometry published -> both commands back) exceeds this', 10.0),
    },
}

STACK = {
    'executor': Key(STR, '', 'executor of every node process', choices=('single', 'events')),
    'layout': Key(STR, '', 'lockstep default layout: processes (one per node), composed (one '
                  'process) or direct (one process, loop topics in-process)',
                  choices=('processes', 'composed', 'direct')),
    'realtime_layout': Key(STR, '', '--mode realtime default layout',
                           choices=('processes', 'composed', 'direct')),
    'realtime_executor': Key(STR, '', '--mode realtime default executor',
                             choices=('single', 'events')),
    'stop_grace': _pos('s', 'SIGINT -> SIGTERM -> SIGKILL grace when stopping', 3600.0),
}

RECORDING = {
    'storage': Key(STR, '', 'rosbag2 storage of stack --record', choices=('mcap', 'sqlite3')),
}

#: The schema of ``config/paduav.yaml`` (the ``ros__parameters`` tree).
PARAMS_SCHEMA = {
    'vehicle': VEHICLE, 'gains': GAINS, 'control': CONTROL, 'hinge': HINGE, 'sim': SIM,
    'delays': DELAYS, 'noise': NOISE, 'disturbance': DISTURBANCE, 'nodes': NODES,
    'stack': STACK, 'recording': RECORDING,
}

#: The plant's true vehicle in a scenario (``plant:``), merged over the controller's model.
PLANT_SCHEMA = {
    'vehicle': VEHICLE,
    'rotor_time_constant': SIM['rotor_time_constant'],
    'clip_torque': SIM['clip_torque'],
    'hinge': HINGE,
}


# The scenario files' schema, by its old path (``schema.SCENARIO_SCHEMA``): loaded on first use,
# since core.scenario_schema builds on the sections above.
_SCENARIO_NAMES = ('EVENT', 'INITIAL', 'POSITION', 'REFERENCE', 'SCENARIO_SCHEMA', 'WAYPOINTS')


def __getattr__(name):
    if name in _SCENARIO_NAMES:
        from . import scenario_schema
        return getattr(scenario_schema, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
