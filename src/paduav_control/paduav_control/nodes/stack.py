"""``stack``: run the whole PADUAV node graph from one configuration and supervise it.

Usage::

    stack --scenario case1 [--controller singularity_free|baseline] [--duration S] [--seed N]
          [--ideal] [--mode lockstep|realtime] [--out DIR]
          [--layout processes|composed|direct] [--composed]
          [--executor single|events] [--record BAG [--bag-storage mcap|sqlite3]]
          [--config PATH] [--domain-id N] [--no-plots] [--command-timeout S]
    stack --from-bag BAG --out DIR       # trajectory.csv, summary.json and plots from a bag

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

Exit code: the plant's (0 done, 1 diverged, 3 aborted after command timeouts), 2 when another
process died, 130 on Ctrl-C.
"""

import argparse
import os
import signal
import subprocess
import sys
import threading
import time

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
EXIT_NODE_DIED = 2
RECORDER_DRAIN_WAIT = 15.0  # s (wall): the recorder's own drain, at most 10 s, plus margin
EXIT_INTERRUPTED = 130


def build_parser():
    """The command-line parser of ``stack``."""
    ap = argparse.ArgumentParser(prog='stack', description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', default='case1', help='name in config/scenarios or a path')
    ap.add_argument('--controller', default='singularity_free',
                    choices=('singularity_free', 'baseline'))
    ap.add_argument('--duration', type=float, default=None,
                    help="simulated time [s] (default: the scenario's)")
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--ideal', action='store_true',
                    help='no noise, delays, disturbance or rotor lag')
    ap.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    ap.add_argument('--out', default=None, help='output directory (trajectory.csv, ...)')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--layout', default=None, choices=LAYOUTS,
                    help='processes: one per node; composed: one process; direct: one process, '
                         'loop topics in-process (default: stack.layout, or '
                         'stack.realtime_layout with --mode realtime)')
    ap.add_argument('--composed', action='store_true', help='= --layout composed')
    ap.add_argument('--executor', default=None, choices=('single', 'events'),
                    help='default: stack.executor of the configuration (single), or '
                         'stack.realtime_executor (events) with --mode realtime')
    ap.add_argument('--record', default=None, metavar='BAG', help='record a rosbag2 bag')
    ap.add_argument('--bag-storage', default=None, choices=('mcap', 'sqlite3'),
                    help='default: recording.storage of the configuration (mcap)')
    ap.add_argument('--from-bag', default=None, metavar='BAG',
                    help='only make trajectory.csv, summary.json and plots from a bag')
    ap.add_argument('--config', default=None, help='stack YAML (default: config/paduav.yaml)')
    ap.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID for the run')
    ap.add_argument('--command-timeout', type=float, default=None,
                    help='lockstep: wall seconds to wait for a command [s]')
    ap.add_argument('--ros-arg', action='append', default=[], metavar='ARG',
                    help='extra --ros-args argument for every node (repeatable), '
                         'e.g. --ros-arg=-p --ros-arg=gains.k_p:=1.5')
    return ap


def _config_path(path):
    if path:
        return os.path.abspath(path)
    from paduav_control.core.params import default_config_path
    return default_config_path()


def common_ros_args(opts):
    """``--ros-args`` shared by every node (parameter file, mode, controller, delays)."""
    args = ['--params-file', _config_path(opts.config), '-p', 'use_sim_time:=true',
            '-p', f'nodes.controller:={opts.controller}']
    if opts.ideal:
        for key in DELAY_KEYS:
            args += ['-p', f'delays.{key}:=0.0']
    return args + list(opts.ros_arg)


def plant_ros_args(opts):
    """``-p`` arguments of the plant and the reference node (scenario, seed, outputs)."""
    duration = -1.0 if opts.duration is None else float(opts.duration)
    args = ['-p', f'nodes.plant.scenario:={opts.scenario}',
            '-p', f'reference.scenario:={opts.scenario}',
            '-p', f'nodes.plant.seed:={int(opts.seed)}',
            '-p', f'nodes.plant.duration:={duration!r}',
            '-p', f'nodes.plant.mode:={opts.mode}',
            '-p', f'nodes.plant.ideal:={"true" if opts.ideal else "false"}',
            '-p', f'nodes.plant.plots:={"false" if opts.no_plots else "true"}']
    if opts.out:
        args += ['-p', f'nodes.plant.out_dir:={os.path.abspath(opts.out)}']
    if opts.command_timeout is not None:
        args += ['-p', f'nodes.plant.command_timeout:={float(opts.command_timeout)!r}']
    if opts.record:
        args += ['-p', 'nodes.plant.extra_subscribers:=1']  # the recorder misses nothing
    return args


def process_commands(opts, python=None):
    """``[(name, argv)]`` of every process of the run."""
    python = python or sys.executable
    if opts.executor is None or opts.bag_storage is None or not hasattr(opts, 'stop_grace') \
            or getattr(opts, 'layout', None) is None:
        apply_config_defaults(opts)
    common = common_ros_args(opts)
    plant = plant_ros_args(opts)
    if opts.layout in ('composed', 'direct'):
        argv = [python, '-m', 'paduav_sim.plant_node', '--composed', '--executor',
                opts.executor]
        if opts.layout == 'direct':
            argv.append('--direct')
        if opts.record:
            argv += ['--record', os.path.abspath(opts.record), '--bag-storage', opts.bag_storage]
        return [('composed', argv + ['--ros-args'] + common + plant)]
    procs = []
    for name, module, extra in NODE_MODULES:
        argv = [python, '-m', module, '--executor', opts.executor, '--ros-args',
                '-r', f'__node:={name}'] + common + list(extra)
        if name in ('plant', 'reference'):
            argv += plant
        procs.append((name, argv))
    if opts.record:
        procs.append(('recorder', [python, '-m', 'paduav_control.nodes.recording', 'record',
                                   '--bag', os.path.abspath(opts.record),
                                   '--storage', opts.bag_storage, '--executor', opts.executor,
                                   '--ros-args'] + common))
    return procs


class Supervisor:
    """Start processes, forward their output with a prefix, stop them all cleanly."""

    def __init__(self, commands, env=None, out=None, grace=8.0):
        self.commands = commands
        self.grace = float(grace)
        self.env = env
        self.out = out or sys.stdout
        self.procs = {}
        self._threads = []
        self._lock = threading.Lock()
        self.stop_requested = None

    def log(self, text):
        """Print one supervisor line."""
        with self._lock:
            print(f'[stack] {text}', file=self.out, flush=True)

    def _forward(self, name, stream):
        for line in iter(stream.readline, ''):
            with self._lock:
                self.out.write(f'[{name}] {line}' if line.endswith('\n') else
                               f'[{name}] {line}\n')
                self.out.flush()
        stream.close()

    def start(self):
        """Start every process (each in its own session, so only we signal it)."""
        for name, argv in self.commands:
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, text=True, bufsize=1,
                                    env=self.env, start_new_session=True)
            self.procs[name] = proc
            thread = threading.Thread(target=self._forward, args=(name, proc.stdout),
                                      daemon=True)
            thread.start()
            self._threads.append(thread)
            self.log(f'started {name} (pid {proc.pid})')

    def request_stop(self, signum, frame=None):
        """Signal handler: remember the request; the supervision loop stops everything."""
        self.stop_requested = signum

    def wait(self, main='plant', poll=0.1):
        """Supervise until ``main`` exits, another process dies, or a stop is requested.

        Returns
        -------
        int
            The exit code of the run (see the module docstring).
        """
        while True:
            if self.stop_requested is not None:
                self.log(f'signal {self.stop_requested}: stopping every process')
                self.stop_all()
                return EXIT_INTERRUPTED
            for name, proc in self.procs.items():
                code = proc.poll()
                if code is None:
                    continue
                if name == main or len(self.procs) == 1:
                    self.log(f'{name} finished with exit code {code}')
                    rec = self.procs.get('recorder')
                    if rec is not None and name != 'recorder':
                        # it writes what is still queued and closes the bag by itself once
                        # the run's end is announced; a signal only if it does not
                        try:
                            rec.wait(timeout=RECORDER_DRAIN_WAIT)
                        except subprocess.TimeoutExpired:
                            self.log('recorder still running: stopping it')
                    self.stop_all(first=[n for n in self.procs if n == 'recorder'])
                    return code
                self.log(f'ERROR: {name} died with exit code {code}; stopping the run')
                self.stop_all(first=[main] if main in self.procs else [])
                return EXIT_NODE_DIED
            time.sleep(poll)

    def stop_all(self, first=(), grace=None):
        """Stop every live process: SIGINT (``first`` ones first), then SIGTERM, then SIGKILL.

        The ``first`` group (the plant, so that it writes its outputs, or the recorder, so that
        it closes its bag) is signalled and waited for before the others.
        """
        grace = self.grace if grace is None else grace
        groups = [[n for n in first if n in self.procs],
                  [n for n in self.procs if n not in first]]
        for group in groups:
            for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0),
                              (signal.SIGKILL, 3.0)):
                live = [n for n in group if self.procs[n].poll() is None]
                if not live:
                    break
                if sig != signal.SIGINT:
                    self.log(f'sending {signal.Signals(sig).name} to {", ".join(live)}')
                for name in live:
                    try:
                        self.procs[name].send_signal(sig)
                    except ProcessLookupError:
                        pass
                deadline = time.monotonic() + wait
                for name in live:
                    self._wait_one(name, max(0.0, deadline - time.monotonic()))
        for thread in self._threads:
            thread.join(timeout=2.0)

    def _wait_one(self, name, timeout):
        try:
            self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass


def apply_config_defaults(opts):
    """Fill options left unset from the ``stack:`` and ``recording:`` sections."""
    try:
        from paduav_control.core.params import read_parameter_tree
        tree = read_parameter_tree(_config_path(opts.config))
    except Exception:  # noqa: BLE001 - the nodes report a broken configuration themselves
        tree = {}
    stack_cfg = tree.get('stack') or {}
    rec_cfg = tree.get('recording') or {}
    realtime = getattr(opts, 'mode', 'lockstep') == 'realtime'
    if getattr(opts, 'composed', False):
        opts.layout = opts.layout or 'composed'
    if getattr(opts, 'layout', None) is None:
        opts.layout = (stack_cfg.get('realtime_layout', 'direct') if realtime
                       else stack_cfg.get('layout', 'processes'))
    if opts.layout not in LAYOUTS:
        raise SystemExit(f'stack: stack.layout / stack.realtime_layout: {opts.layout!r} is not '
                         f'one of {", ".join(LAYOUTS)}')
    opts.composed = opts.layout in ('composed', 'direct')
    if opts.executor is None:
        opts.executor = (stack_cfg.get('realtime_executor', 'events') if realtime
                         else stack_cfg.get('executor', 'single'))
    if opts.bag_storage is None:
        opts.bag_storage = rec_cfg.get('storage', 'mcap')
    opts.stop_grace = float(stack_cfg.get('stop_grace', 8.0))
    return opts


def run(opts, out=None):
    """Run the stack described by parsed options; returns the exit code."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    if opts.domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(opts.domain_id))
    apply_config_defaults(opts)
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
    if opts.out and os.path.isfile(os.path.join(opts.out, 'summary.json')):
        sup.log(f'outputs in {opts.out}')
    if opts.record:
        sup.log(f'bag in {opts.record}')
    return code


def main(args=None):
    """Entry point of ``stack``."""
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if args is None else args)[1:] if args is None \
        else list(args)
    opts = build_parser().parse_args(argv)
    if opts.from_bag:
        if not opts.out:
            print('stack: --from-bag needs --out DIR', file=sys.stderr)
            return 2
        argv = [sys.executable, '-m', 'paduav_sim.plant_node', '--from-bag', opts.from_bag,
                '--out', opts.out, '--scenario', opts.scenario, '--controller',
                opts.controller, '--config', _config_path(opts.config)]
        return subprocess.call(argv + (['--no-plots'] if opts.no_plots else []))
    return run(opts)


if __name__ == '__main__':
    raise SystemExit(main())
