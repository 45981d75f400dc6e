"""Parameters of the plant node: the simulator sections and ``nodes.plant.*``.

:func:`world_specs` declares the ``sim``, ``delays``, ``noise`` and ``disturbance`` sections
from the defaults of :mod:`paduav_sim.world` (the keys of the headless runner);
:data:`PLANT_SPECS` are the plant node's own run, lockstep and realtime settings.
"""

import math

from paduav_control.nodes.parameters import ParamSpec

from .world import (
    DELAY_DEFAULTS,
    DISTURBANCE_DEFAULTS,
    NOISE_DEFAULTS,
    PHYSICS_BACKENDS,
    SIM_DEFAULTS,
)

NOISE_DEG = ('attitude', 'joint_angle')  # noise keys written in degrees in config/paduav.yaml


def world_specs():
    """Typed parameters of the ``sim``, ``delays``, ``noise`` and ``disturbance`` sections."""
    specs = []
    for key, value in SIM_DEFAULTS.items():
        if key == 'physics_backend':
            specs.append(ParamSpec('sim.physics_backend', str(value),
                                   'plant simulator: RKMK4 substeps in the compiled kernel or '
                                   'the pure-Python reference (same bits; auto = compiled '
                                   'when built)', '', choices=PHYSICS_BACKENDS, read_only=True))
            continue
        default = bool(value) if isinstance(value, bool) else float(value)
        specs.append(ParamSpec(f'sim.{key}', default, f'plant simulator: {key}', '',
                               None if isinstance(value, bool) else 0.0, read_only=True))
    for key, value in DELAY_DEFAULTS.items():
        specs.append(ParamSpec(f'delays.{key}', float(value), f'feedback delay of {key} '
                               '(recorded in the summary; applied by the subscribers)', 's',
                               0.0, 10.0, read_only=True))
    for key, value in NOISE_DEFAULTS.items():
        if key in NOISE_DEG:
            specs.append(ParamSpec(f'noise.{key}_deg', math.degrees(value),
                                   f'measurement noise std of {key}', 'deg', 0.0,
                                   read_only=True))
        else:
            specs.append(ParamSpec(f'noise.{key}', float(value),
                                   f'measurement noise std of {key}', 'SI', 0.0,
                                   read_only=True))
    for key, value in DISTURBANCE_DEFAULTS.items():
        if isinstance(value, list):
            specs.append(ParamSpec(f'disturbance.{key}', [float(v) for v in value],
                                   f'disturbance {key}', 'N or N m', length=3, read_only=True))
        else:
            specs.append(ParamSpec(f'disturbance.{key}', float(value), f'disturbance {key}',
                                   'SI', 0.0, read_only=True))
    return specs


PLANT_SPECS = [
    ParamSpec('nodes.plant.mode', 'lockstep', 'lockstep (deterministic) or realtime (wall '
              'clock pacing)', '', choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('nodes.plant.scenario', 'case1', 'scenario name or YAML path (initial state, '
              'duration, summary)', read_only=True),
    ParamSpec('nodes.plant.seed', 0, 'seed of the noise and disturbance generators', '',
              0, 2 ** 31 - 1, read_only=True),
    ParamSpec('nodes.plant.ideal', False, 'no noise, delays, disturbance or rotor lag',
              read_only=True),
    ParamSpec('nodes.plant.duration', -1.0, "simulated time to run; < 0: the scenario's; "
              '0: until stopped', 's', -1.0, 1e6, read_only=True),
    ParamSpec('nodes.plant.out_dir', '', 'write trajectory.csv, summary.json and plots here '
              'at the end (empty: nothing)', read_only=True),
    ParamSpec('nodes.plant.plots', True, 'also write the plots', read_only=True),
    ParamSpec('nodes.controller', 'singularity_free', 'controller name, for the summary', '',
              choices=('singularity_free', 'baseline'), read_only=True),
    ParamSpec('nodes.plant.command_timeout', 2.0, 'lockstep: wall time to wait for the '
              'commands of a step before reporting a timeout', 's', 0.0, 3600.0,
              low_open=True),
    ParamSpec('nodes.plant.resend_after', 0.5, 'lockstep: wall time after which a step whose '
              'commands have not all arrived is published once more (a message lost from a '
              'full queue; nodes that already answered repeat their answer); 0 disables',
              's', 0.0, 3600.0),
    ParamSpec('nodes.plant.timeout_action', 'hold_last', 'command used after a timeout or '
              'for a stale command', '', choices=('hold_last', 'zero')),
    ParamSpec('nodes.plant.max_consecutive_timeouts', 5, 'abort the run after this many '
              'timeouts in a row (0: never)', '', 0, 1000000),
    ParamSpec('nodes.plant.max_command_age', 0.05, 'realtime: a command older than this (sim '
              'time) is stale', 's', 0.0, 10.0, low_open=True),
    ParamSpec('nodes.plant.wait_for_graph', True, 'start only when every node of the stack '
              'is connected', read_only=True),
    ParamSpec('nodes.plant.extra_subscribers', 0, "subscribers besides the stack's that every "
              'topic must have before the start (1 with a recorder)', '', 0, 100,
              read_only=True),
    ParamSpec('nodes.plant.startup_timeout', 60.0, 'wall time to wait for the graph before '
              'starting anyway (reported)', 's', 0.0, 3600.0, read_only=True),
    ParamSpec('nodes.plant.startup_settle', 0.5, 'wall time between the graph being complete '
              'and the first step (endpoint matching)', 's', 0.0, 60.0, read_only=True),
    ParamSpec('nodes.plant.stop_on_divergence', True, 'end the run on divergence like the '
              'headless runner', read_only=True),
    ParamSpec('nodes.plant.heartbeat_period', 0.25, 'wall-clock period of the heartbeat on '
              '/paduav/sim/heartbeat (the nodes tell a waiting plant from a dead one)', 's',
              0.0, 10.0, low_open=True, read_only=True),
    ParamSpec('nodes.plant.realtime_grace_periods', 1, 'realtime: timer ticks a step waits '
              'past its due tick for its own commands before it is taken with the held ones '
              '(missed)', '', 0, 100, read_only=True),
    ParamSpec('nodes.plant.latency_budget', 0.005, 'realtime: WARN when the p99 of the '
              'end-to-end latency (odometry published -> both commands back) exceeds this',
              's', 0.0, 10.0, low_open=True),
]
