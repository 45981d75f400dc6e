"""Parameters of the plant node: the simulator sections and ``nodes.plant.*``.

:func:`world_specs` declares the ``sim``, ``hinge``, ``delays``, ``noise`` and ``disturbance``
sections from the schema of ``config/paduav.yaml`` (the keys of the headless runner);
:data:`PLANT_SPECS` are the plant node's lockstep and realtime settings (also from the schema)
and its run settings, which the stack sets.
"""

from paduav_control.nodes.parameters import ParamSpec, schema_specs


def world_specs():
    """Parameters of the ``sim``, ``hinge``, ``delays``, ``noise``, ``disturbance`` sections.

    From the schema, with the defaults of ``config/paduav.yaml``; read-only.
    """
    return schema_specs('sim', 'hinge', 'delays', 'noise', 'disturbance', read_only=True)


PLANT_SPECS = schema_specs('nodes.plant') + schema_specs('nodes.controller',
                                                      read_only=True) + [
    # the run, set by the stack (not in config/paduav.yaml)
    ParamSpec('nodes.plant.scenario', 'case1', 'scenario name or YAML path (initial state, '
              'duration, plant, events, summary)', read_only=True),
    ParamSpec('nodes.plant.seed', 0, 'seed of the noise and disturbance generators', '',
              0, 2 ** 31 - 1, read_only=True),
    ParamSpec('nodes.plant.ideal', False, 'no noise, delays, disturbance or rotor lag',
              read_only=True),
    ParamSpec('nodes.plant.duration', -1.0, "simulated time to run; < 0: the scenario's; "
              '0: until stopped', 's', -1.0, 1e6, read_only=True),
    ParamSpec('nodes.plant.out_dir', '', 'write trajectory.csv, summary.json and plots here '
              'at the end (empty: nothing)', read_only=True),
    ParamSpec('nodes.plant.plots', True, 'also write the plots', read_only=True),
    ParamSpec('nodes.plant.extra_subscribers', 0, "subscribers besides the stack's that every "
              'topic must have before the start (1 with a recorder)', '', 0, 100,
              read_only=True),
    ParamSpec('nodes.plant.stop_on_divergence', True, 'end the run on divergence like the '
              'headless runner', read_only=True),
    # --actuation mavlink (paduav_sim.sitl, plant_sitl): two PX4 SITL instances in the plant
    ParamSpec('nodes.plant.actuation', 'direct', 'direct (the commands act on the plant) or '
              'mavlink (the mavlink_bridge node drives two simulated PX4 over UDP)', '',
              choices=('direct', 'mavlink'), read_only=True),
    ParamSpec('nodes.plant.profile', 'attitude_thrust', 'mavlink: the bridge profile', '',
              choices=('attitude_thrust', 'rates_thrust', 'actuator_controls'),
              read_only=True),
    ParamSpec('nodes.plant.tune', 'hinged', 'mavlink: the tune of config/autopilot.yaml',
              read_only=True),
    ParamSpec('nodes.plant.sitl_port1', 14540, "mavlink: UDP port of the bridge's subplane 1 "
              'link (udpin on 127.0.0.1)', '', 1, 65535, read_only=True),
    ParamSpec('nodes.plant.sitl_port2', 14541, "mavlink: UDP port of the bridge's subplane 2 "
              'link', '', 1, 65535, read_only=True),
    ParamSpec('nodes.plant.sitl_fault', 'none', 'mavlink: fault injected into one autopilot '
              '(tests of the bridge policy)', '',
              choices=('none', 'mode_change', 'reboot', 'silent', 'disarm'), read_only=True),
    ParamSpec('nodes.plant.sitl_fault_subplane', 1, 'mavlink: the subplane of the fault', '',
              1, 2, read_only=True),
    ParamSpec('nodes.plant.sitl_fault_time', 1.0, 'mavlink: sim time of the fault', 's', 0.0,
              1e6, read_only=True),
    ParamSpec('nodes.plant.odom_source', 'plant', 'mavlink: plant (the plant publishes '
              '/paduav/odom) or mavlink (the centre autopilot sends ODOMETRY to the '
              'mavlink_odometry node, which publishes it)', '', choices=('plant', 'mavlink'),
              read_only=True),
    ParamSpec('nodes.plant.odom_port', 14542, "mavlink: UDP port of mavlink_odometry's udpin",
              '', 1, 65535, read_only=True),
    ParamSpec('nodes.plant.bridge_node', '/mavlink_bridge', 'mavlink: the bridge node whose '
              'set_offboard and arm services engage the autopilots', read_only=True),
]
