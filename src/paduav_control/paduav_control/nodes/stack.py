"""``stack``: run the whole PADUAV node graph from one configuration and supervise it.

Usage::

    stack --scenario case1 [--controller singularity_free|baseline] [--duration S] [--seed N]
          [--ideal] [--mode lockstep|realtime] [--out DIR]
          [--layout processes|composed|direct] [--composed]
          [--executor single|events] [--record BAG [--bag-storage mcap|sqlite3]]
          [--config PATH] [--domain-id N] [--no-plots] [--command-timeout S]
          [--ros-args -p NAME:=VALUE ... --params-file FILE ... -r FROM:=TO ...]
    stack --from-bag BAG [--out DIR]     # trajectory.csv, summary.json and plots from a bag

Configuration: ``config/paduav.yaml`` with, merged over it in this order and each validated
like the file (``paduav_control.core.schema``), ``--config`` (a partial file), the
``--params-file`` files and the ``-p NAME:=VALUE`` overrides after ``--ros-args``, then the
scenario's own ``params:`` block, then the ``-p`` values again (the command line wins). The
stack checks the scenario and the parameters before it starts anything, writes the effective
parameters to ``DIR/params.yaml`` and gives every node that one file (``--params-file``);
other ROS arguments (``-r`` remaps, ``--log-level``) are passed to every node.

Layouts (``--layout``): ``processes``, each node its own process
(``python -m paduav_control.nodes.<node>`` and ``python -m paduav_sim.plant_node``, with
``--ros-args --params-file config/paduav.yaml``); ``composed`` (= ``--composed``), all of them in
one process and one executor (``python -m paduav_sim.plant_node --composed``); ``direct``, the
composed process with the loop topics delivered in-process
(:mod:`paduav_control.nodes.local_bus`; still published on DDS for other listeners). Defaults:
``stack.layout`` (processes) in lockstep, ``stack.realtime_layout`` (direct) with
``stack.realtime_executor`` (events) in realtime, where the deadline needs the fewest hops.
Their output is forwarded line by
line with a ``[name]`` prefix. The run ends when the plant has simulated the duration (it writes
``DIR/trajectory.csv``, ``summary.json`` and the plots like the headless ``scenario`` runner);
Ctrl-C (SIGINT) or SIGTERM stops every process cleanly (SIGINT, then SIGTERM, then SIGKILL after
grace periods); when a process dies, its exit code is reported and the rest are stopped.

Outputs go to ``DIR`` = ``--out`` or ``out/<scenario>-<controller>``; the previous outputs
there are removed first; at the end the stack says where it wrote and prints the summary
metrics.

Exit code (``paduav_control.cli``): 0 done, 2 a user error (one line, nothing started), 3 the
run diverged, 4 aborted after command timeouts, 5 another process died, 130 on Ctrl-C.
"""

import os
import signal
import subprocess
import sys

from paduav_control import cli
from paduav_control.bridge.transport import free_udp_ports
from paduav_control.core.schema import ConfigError
from paduav_control.nodes.supervisor import RECORDER_DRAIN_WAIT, Supervisor  # noqa: F401

NODE_MODULES = (
    # (process name, module, extra ROS arguments)
    ('plant', 'paduav_sim.plant_node', ()),
    ('reference', 'paduav_control.nodes.reference', ()),
    ('position_controller', 'paduav_control.nodes.position_controller', ()),
    ('flatness_allocation', 'paduav_control.nodes.flatness_allocation', ()),
    ('attitude_controller', 'paduav_control.nodes.attitude_controller', ()),
    ('joint_tracker1', 'paduav_control.nodes.joint_tracker', ('-p', 'subplane:=1')),
    ('joint_tracker2', 'paduav_control.nodes.joint_tracker', ('-p', 'subplane:=2')),
)
DELAY_KEYS = ('position', 'velocity', 'attitude', 'angular_velocity', 'joint_angle',
              'joint_rate')
LAYOUTS = ('processes', 'composed', 'direct')
EXIT_NODE_DIED = cli.EXIT_NODE_DIED
EXIT_INTERRUPTED = cli.EXIT_INTERRUPTED


def build_parser():
    """The command-line parser of ``stack`` (a bad option is one line, exit 2)."""
    ap = cli.Parser(prog='stack', description=__doc__.split('\n\n')[0])
    cli.add_run_arguments(
        ap, scenario_default='case1', actuation='mavlink', actuation_help='direct: the commands '
        'act on the plant; mavlink: through the mavlink_bridge node to two simulated PX4 over '
        'UDP (paduav_sim.sitl)')
    ap.add_argument('--mode', default=None, choices=('lockstep', 'realtime'),
                    help='default: nodes.plant.mode of the configuration')
    ap.add_argument('--layout', default=None, choices=LAYOUTS,
                    help='processes: one per node; composed: one process; direct: one process, '
                         'loop topics in-process (default: stack.layout, or '
                         'stack.realtime_layout with --mode realtime)')
    ap.add_argument('--composed', action='store_true', help='= --layout composed')
    ap.add_argument('--executor', default=None, choices=('single', 'events'),
                    help='default: stack.executor of the configuration, or '
                         'stack.realtime_executor with --mode realtime')
    ap.add_argument('--record', default=None, metavar='BAG', help='record a rosbag2 bag')
    ap.add_argument('--bag-storage', default=None, choices=('mcap', 'sqlite3'),
                    help='default: recording.storage of the configuration')
    ap.add_argument('--from-bag', default=None, metavar='BAG',
                    help='only make trajectory.csv, summary.json and plots from a bag')
    ap.add_argument('--domain-id', type=cli.integer_in(0, 232, 'domain_id'), default=None,
                    help='ROS_DOMAIN_ID for the run')
    ap.add_argument('--command-timeout', type=cli.positive_seconds, default=None,
                    help='lockstep: wall seconds to wait for a command [s] '
                         '(default: nodes.plant.command_timeout)')
    ap.add_argument('--ros-arg', action='append', default=[], metavar='ARG',
                    help='one argument for after --ros-args (repeatable), e.g. '
                         '--ros-arg=-p --ros-arg=gains.k_p:=1.5')
    return ap


def _config_path(path):
    if path:
        return os.path.abspath(path)
    from paduav_control.core.params import default_config_path
    return default_config_path()


def configure(opts, ros_args):
    """Validate everything before a process starts; fill ``opts`` from the configuration.

    ``ros_args``: the arguments after ``--ros-args``. Sets ``opts.tree`` (the effective,
    validated parameter tree), ``scenario_path``, ``scenario_name``, ``controller``, ``mode``,
    ``executor``, ``bag_storage``, ``stop_grace``, ``out`` (prepared: old outputs removed),
    ``params_file`` and ``passthrough`` (ROS arguments for every node). Raises
    :class:`~paduav_control.core.schema.ConfigError` or :class:`cli.UserError`.
    """
    from paduav_control.core.options import ControlOptions
    from paduav_control.core.params import params_from_tree, parse_override, write_parameter_file
    from paduav_control.core.scenarios import build, load_scenario, parameter_layers
    _, overrides, other = cli.split_ros_args(['--ros-args'] + list(ros_args))
    base = parameter_layers(opts.config, [o for o in overrides if o[0] == 'file'])
    values = [parse_override(text, '--ros-args -p') for kind, text in overrides
              if kind == 'param']
    values, opts.plant_run_params = _plant_run_overrides(values)
    mapping = load_scenario(opts.scenario)
    spec, model, _ = build(mapping, params=params_from_tree(base), overrides=values)
    tree = model.raw
    try:   # the one cross-key rule of control: (the nodes check it too, by name)
        ControlOptions.from_tree(tree)
    except ValueError as exc:
        raise ConfigError(f'the configuration of stack --scenario {spec["name"]}: {exc}')
    opts.scenario_name = spec['name']
    opts.controller = opts.controller or tree['nodes']['controller']
    opts.mode = opts.mode or tree['nodes']['plant']['mode']
    realtime = opts.mode == 'realtime'
    if getattr(opts, 'composed', False):
        opts.layout = opts.layout or 'composed'
    if getattr(opts, 'layout', None) is None:
        opts.layout = tree['stack']['realtime_layout' if realtime else 'layout']
    opts.composed = opts.layout in ('composed', 'direct')
    opts.executor = opts.executor or tree['stack']['realtime_executor' if realtime
                                                   else 'executor']
    opts.bag_storage = opts.bag_storage or tree['recording']['storage']
    opts.stop_grace = float(tree['stack']['stop_grace'])
    tree['nodes']['controller'] = opts.controller
    tree['nodes']['plant']['mode'] = opts.mode
    if opts.command_timeout is not None:
        tree['nodes']['plant']['command_timeout'] = float(opts.command_timeout)
    if opts.record and os.path.exists(opts.record):
        raise cli.UserError(f'--record {opts.record}: exists; remove it or choose another path')
    opts.tree = tree
    opts.passthrough = other
    opts.out = cli.prepare_out_dir(opts.out or cli.default_out_dir(opts.scenario_name,
                                                                   opts.controller))
    opts.params_file = os.path.join(opts.out, 'params.yaml')
    write_parameter_file(tree, opts.params_file,
                         f'effective parameters of stack --scenario {opts.scenario_name} '
                         f'--controller {opts.controller}')
    opts.scenario_path = write_run_scenario(mapping, spec['name'], opts.out)
    return opts


def _plant_run_overrides(values):
    """Split ``-p`` overrides into parameter-file keys and the plant's own run parameters.

    A ``nodes.plant.*`` name that is not a key of ``config/paduav.yaml`` is a run parameter of
    the plant node (e.g. the SITL fault injection): it is passed to the plant alone, which
    refuses one it does not declare (:func:`paduav_control.nodes.node_config.check_overrides`,
    exit 2). Every other name stays in the validated tree. Returns ``(file overrides,
    [(name, value)] for the plant)``.
    """
    from paduav_control.core.schema import lookup, PARAMS_SCHEMA
    keep, run = [], []
    for name, value in values:
        if name.startswith('nodes.plant.'):
            try:
                lookup(PARAMS_SCHEMA, name)
            except ConfigError:
                run.append((name, value))
                continue
        keep.append((name, value))
    return keep, run


def write_run_scenario(mapping, name, out_dir):
    """Write the scenario the nodes fly to ``out_dir/scenario.yaml``; returns its path.

    It is the file as written without its ``params:`` block, which is merged into
    ``params.yaml`` already (so that a ``-p`` override of the same key stays the one every node
    sees), with its name and a CSV reference's path made absolute.
    """
    import yaml
    doc = {k: v for k, v in mapping.items() if k != 'params'}
    doc['name'] = name
    csv = doc.get('reference', {}).get('csv') if isinstance(doc.get('reference'), dict) \
        else None
    if isinstance(csv, dict) and not os.path.isabs(csv.get('file', '/')):
        doc['reference'] = dict(doc['reference'], csv=dict(csv, file=os.path.join(
            os.path.dirname(os.path.abspath(mapping.path)), csv['file'])))
    path = os.path.join(out_dir, 'scenario.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(f'# the scenario of this run ({mapping.path}); its params: are in '
                     'params.yaml\n')
        yaml.safe_dump(doc, stream, sort_keys=False)
    return path


def common_ros_args(opts):
    """``--ros-args`` shared by every node (the effective parameter file, delays, remaps)."""
    params = getattr(opts, 'params_file', None) or _config_path(opts.config)
    args = ['--params-file', params, '-p', 'use_sim_time:=true']
    if opts.ideal:
        for key in DELAY_KEYS:
            args += ['-p', f'delays.{key}:=0.0']
    return args + list(getattr(opts, 'passthrough', []))


def plant_ros_args(opts):
    """``-p`` arguments of the plant and the reference node (scenario, seed, outputs)."""
    duration = -1.0 if opts.duration is None else float(opts.duration)
    scenario = getattr(opts, 'scenario_path', None) or opts.scenario
    args = ['-p', f'nodes.plant.scenario:={scenario}',
            '-p', f'reference.scenario:={scenario}',
            '-p', f'nodes.plant.seed:={int(opts.seed)}',
            '-p', f'nodes.plant.duration:={duration!r}',
            '-p', f'nodes.plant.ideal:={"true" if opts.ideal else "false"}',
            '-p', f'nodes.plant.plots:={"false" if opts.no_plots else "true"}']
    if opts.out:
        args += ['-p', f'nodes.plant.out_dir:={os.path.abspath(opts.out)}']
    if opts.record:
        args += ['-p', 'nodes.plant.extra_subscribers:=1']  # the recorder misses nothing
    for name, value in getattr(opts, 'plant_run_params', ()):   # -p run parameters
        text = str(value).lower() if isinstance(value, bool) else value
        args += ['-p', f'{name}:={text}']
    return args


def mavlink_processes(opts, python):
    """The extra processes and plant arguments of ``--actuation mavlink``.

    Returns ``([('mavlink_bridge', argv), ('mavlink_odometry', argv)], plant_args)``. The
    bridge is started through ``python -m paduav_sim.sitl bridge``, which sets the bridge's
    airframe calibration from the simulated autopilots' model and then becomes the
    ``mavlink_bridge`` node (the same process); the plant gets the actuation, the profile, the
    tune, odometry from the centre autopilot and the three ports.
    """
    ports = free_udp_ports(3)
    bridge = [python, '-m', 'paduav_sim.sitl', 'bridge', '--profile', opts.profile,
              '--tune', opts.tune, '--ports', f'{ports[0]},{ports[1]}']
    odometry = [python, '-m', 'paduav_control.nodes.mavlink_odometry', '--ros-args',
                '-p', 'use_sim_time:=true', '-p', f'url:=udpin:127.0.0.1:{ports[2]}']
    plant = ['-p', 'nodes.plant.actuation:=mavlink', '-p', f'nodes.plant.profile:={opts.profile}',
             '-p', f'nodes.plant.tune:={opts.tune}', '-p', 'nodes.plant.odom_source:=mavlink',
             '-p', f'nodes.plant.odom_port:={ports[2]}']
    for i, port in zip((1, 2), ports):
        plant += ['-p', f'nodes.plant.sitl_port{i}:={port}']
    return [('mavlink_bridge', bridge), ('mavlink_odometry', odometry)], plant


def process_commands(opts, python=None):
    """``[(name, argv)]`` of every process of the run."""
    python = python or sys.executable
    if not hasattr(opts, 'tree'):
        configure(opts, opts.ros_arg)
    common = common_ros_args(opts)
    plant = plant_ros_args(opts)
    sitl_procs = []
    if getattr(opts, 'actuation', 'direct') == 'mavlink':   # the bridge drives the autopilots
        sitl_procs, sitl_args = mavlink_processes(opts, python)
        plant = plant + sitl_args
    if opts.layout in ('composed', 'direct'):
        argv = [python, '-m', 'paduav_sim.plant_node', '--composed', '--executor',
                opts.executor]
        if opts.layout == 'direct':
            argv.append('--direct')
        if opts.record:
            argv += ['--record', os.path.abspath(opts.record), '--bag-storage', opts.bag_storage]
        return [('composed', argv + ['--ros-args'] + common + plant)] + sitl_procs
    procs = []
    for name, module, extra in NODE_MODULES:
        argv = [python, '-m', module, '--executor', opts.executor, '--ros-args',
                '-r', f'__node:={name}'] + common + list(extra)
        if name in ('plant', 'reference'):
            argv += plant
        procs.append((name, argv))
    procs += sitl_procs
    if opts.record:
        procs.append(('recorder', [python, '-m', 'paduav_control.nodes.recording', 'record',
                                   '--bag', os.path.abspath(opts.record),
                                   '--storage', opts.bag_storage, '--executor', opts.executor,
                                   '--ros-args'] + common))
    return procs


def run(opts, out=None):
    """Run the stack described by parsed, configured options; returns the exit code."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    if opts.domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(opts.domain_id))
    if not hasattr(opts, 'tree'):
        configure(opts, opts.ros_arg)
    sup = Supervisor(process_commands(opts), env=env, out=out, grace=opts.stop_grace)
    old = {s: signal.signal(s, sup.request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        sup.start()
        code = sup.wait(main='composed' if opts.composed else 'plant')
    finally:
        if any(p.poll() is None for p in sup.procs.values()):
            sup.stop_all()
        for s, handler in old.items():
            signal.signal(s, handler)
    summary = cli.read_summary(opts.out)
    if summary is not None:
        cli.report(opts.out, summary, stream=out or sys.stdout, prefix='[stack] ')
    else:
        sup.log(f'no summary.json in {opts.out}: the plant wrote no outputs')
    if opts.record:
        sup.log(f'bag in {opts.record}')
    return code


def from_bag(opts):
    """``--from-bag``: the scenario outputs of a recorded bag (checked first)."""
    if not os.path.exists(opts.from_bag):
        raise cli.UserError(f'--from-bag {opts.from_bag}: no such bag')
    from paduav_control.core.scenarios import build, load_scenario
    spec, model, _ = build(load_scenario(opts.scenario), config=opts.config)
    controller = opts.controller or model.raw['nodes']['controller']
    out_dir = cli.prepare_out_dir(opts.out or cli.default_out_dir(spec['name'], controller))
    argv = [sys.executable, '-m', 'paduav_sim.plant_node', '--from-bag', opts.from_bag,
            '--out', out_dir, '--scenario', opts.scenario, '--controller', controller,
            '--config', _config_path(opts.config)]
    return subprocess.call(argv + (['--no-plots'] if opts.no_plots else []))


def main(args=None):
    """Entry point of ``stack``; returns the exit code (see the module docstring)."""
    argv = list(sys.argv[1:] if args is None else args)
    try:
        own, _, _ = cli.split_ros_args(argv)
        ros_args = argv[len(own) + 1:] if len(own) < len(argv) else []
        opts = build_parser().parse_args(own)
        ros_args = list(opts.ros_arg) + ros_args
        if opts.from_bag:
            return from_bag(opts)
        configure(opts, ros_args)
    except (ConfigError, cli.UserError) as exc:
        print(f'stack: error: {exc}', file=sys.stderr)
        return cli.EXIT_USER
    return run(opts)


if __name__ == '__main__':
    raise SystemExit(main())
