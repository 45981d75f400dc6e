"""Helpers of the node-stack integration suites (``test/test_stack_*.py``).

The suites start the real node processes (``python -m ...`` of the installed packages, after
``source install/setup.bash``) in a private ROS domain, and compare with the headless runner.
Every assertion is on sim-time results (trajectory rows, counters), never on wall-clock speed.
"""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(WS, 'config', 'paduav.yaml')
# What every stack run of the suites flies and the headless runner is compared with: the
# paper's controller (config/profiles/paper.yaml over paduav.yaml), the one the comparisons'
# tolerances were set with. Every helper below uses it (stack_command, node_commands, headless).
FLOWN = os.path.join(WS, 'config', 'profiles', 'paper.yaml')
# The controller extensions beyond the paper on (integral, force management, thrust
# projection): the hardware profile, flown by the equality cases of the extensions.
HARDWARE = os.path.join(WS, 'config', 'profiles', 'hardware.yaml')

# Columns compared between the node stack and the headless runner for the same seed.
COMPARED = ('px', 'py', 'pz', 'qx', 'qy', 'qz', 'qw', 'beta1', 'beta2', 'T1', 'T2',
            'tau1_x', 'tau1_y', 'tau1_z', 'tau2_x', 'tau2_y', 'tau2_z', 'qx_d', 'qy_d', 'qz_d',
            'qw_d', 'beta1_d', 'beta2_d')
# Messages carry the quaternion of R_0,d and the body-frame twist, so the stack rounds a few
# values the headless runner keeps as matrices (about 1e-16 relative). The closed loop grows
# that smoothly: after 12 s of case 1 (seed 3) the largest differences measured were 2.4e-7 m
# in position, 5e-8 rad in the joint angles, 8e-7 N in thrust and 3.3e-6 N m in the stiff
# joint torque. The tolerance (SI units of each column) is 30 times that; anything structural
# (a lost or late sample, a wrong delay, another noise draw: 5 mm, 0.2 deg) is orders larger.
AGREEMENT_TOL = 1e-4


def require_ros():
    """Skip unless rclpy and the built paduav_msgs are importable (workspace sourced)."""
    pytest.importorskip('rclpy')
    pytest.importorskip('paduav_msgs.msg')
    pytest.importorskip('paduav_sim.plant_node')


# Domain leases taken by the running test; ``conftest.py`` releases them when it ends.
LEASES = []


def private_env(**extra):
    """Environment with a ROS domain of its own, leased for the running test.

    The id is an exclusive lease (:mod:`paduav_control.domain_lease`, a lock file per id shared
    by every run on the host, ``scripts/test``'s own id included), so suites running at the same
    time never share a domain; the fixture in ``conftest.py`` gives it back after the test,
    once its processes are gone.
    """
    from paduav_control.domain_lease import lease_domain
    lease = lease_domain()
    LEASES.append(lease)
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(lease.domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                   'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    env.update({k: str(v) for k, v in extra.items()})
    return env


def stack_command(*args, config=FLOWN):
    """``python -m paduav_control.nodes.stack --config CONFIG ARGS``."""
    return [sys.executable, '-m', 'paduav_control.nodes.stack', '--config', config,
            *[str(a) for a in args]]


class Proc:
    """A child process whose merged output is collected by a thread (``lines``)."""

    def __init__(self, argv, env):
        self.argv = argv
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, text=True, env=env,
                                     start_new_session=True)
        self.lines = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in iter(self.proc.stdout.readline, ''):
            self.lines.append(line)

    @property
    def text(self):
        """All output so far."""
        return ''.join(self.lines)

    def wait_for(self, needle, timeout):
        """Wait until ``needle`` appears in the output; returns False on timeout or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.text:
                return True
            if self.proc.poll() is not None:
                time.sleep(0.2)
                return needle in self.text
            time.sleep(0.05)
        return False

    def wait(self, timeout):
        """Wait for the exit; kill and fail on timeout. Returns the exit code."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'{self.argv[:4]} did not finish in {timeout} s; output:\n'
                        + self.text[-4000:])
        self._thread.join(timeout=5.0)
        return code

    def signal(self, sig=signal.SIGINT):
        """Send a signal to the process."""
        self.proc.send_signal(sig)

    def kill(self):
        """Kill the process and its session (cleanup)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                self.proc.kill()
            self.proc.wait(timeout=10)


def run_stack(*args, timeout=300.0, env=None, config=FLOWN):
    """Run ``stack --config CONFIG`` to completion; returns (exit code, output).

    The lockstep command timeout is raised to 10 s (wall) unless given, so that a loaded
    machine cannot turn a slow step into a reported timeout (the tests that want timeouts set
    it).
    """
    if '--command-timeout' not in [str(a) for a in args]:
        args = (*args, '--command-timeout', 10.0)
    proc = Proc(stack_command(*args, config=config), env or private_env())
    try:
        code = proc.wait(timeout)
    finally:
        proc.kill()
    return code, proc.text


def headless(scenario, duration, seed, out_dir=None, controller='singularity_free',
             config=FLOWN, overrides=()):
    """The headless runner in-process; returns (summary, table).

    ``config`` over paduav.yaml, then ``overrides`` (``[(name, value)]``, as ``-p``).
    """
    from paduav_control.core.params import load_params
    from paduav_sim import scenario as runner
    return runner.run(runner.load_scenario(scenario), controller, load_params(config, overrides),
                      duration=duration, seed=seed, out_dir=out_dir, plots=False)


def read_outputs(out_dir):
    """(summary dict, table) written by a run."""
    import json

    from paduav_sim.plots import read_table
    with open(os.path.join(out_dir, 'summary.json'), 'r', encoding='utf-8') as stream:
        summary = json.load(stream)
    return summary, read_table(os.path.join(out_dir, 'trajectory.csv'))


def max_difference(table_a, table_b, columns=COMPARED):
    """Largest absolute difference over ``columns`` of two tables with the same rows."""
    import numpy as np
    assert len(table_a['t']) == len(table_b['t']), (len(table_a['t']), len(table_b['t']))
    np.testing.assert_allclose(table_a['t'], table_b['t'], atol=1e-9)
    worst = (0.0, None)
    for col in columns:
        diff = float(np.nanmax(np.abs(np.asarray(table_a[col]) - np.asarray(table_b[col]))))
        if diff > worst[0]:
            worst = (diff, col)
    return worst


def assert_case_bounds(summary, scenario):
    """The bounds the headless runner's results satisfy (issue 4, item 6), for 12 s runs.

    - no divergence, thrust within [0, T_max = 40 N] throughout;
    - position error bounded: below 1.2 m (the divergence threshold is 5 m; the headless
      runner's max for these seeds is 0.6-0.75 m while the pitch ramps to pi/2);
    - case 1: body x axis within 10 deg of the reference (vertical) at the end of the ramp's
      settling (12 s); case 2: within 12 deg while also tracking the circle.
    """
    assert not summary['diverged'], summary.get('divergence_reason')
    assert 0.0 <= summary['min_thrust'] and summary['max_thrust'] <= 40.0
    assert summary['max_position_error'] < 1.2
    limit = 10.0 if scenario == 'case1' else 12.0
    assert summary['final_x_axis_error_deg'] < limit


def node_commands(*stack_args):
    """``[(name, argv)]`` of the separate node processes ``stack`` would start."""
    from paduav_control.nodes import stack
    opts = stack.build_parser().parse_args(['--config', FLOWN, *[str(a) for a in stack_args]])
    return stack.process_commands(opts)


def started_pids(text):
    """``{name: pid}`` from the ``[stack] started NAME (pid N)`` lines of the runner."""
    import re
    return {m.group(1): int(m.group(2))
            for m in re.finditer(r'\[stack\] started (\S+) \(pid (\d+)\)', text)}


def pid_alive(pid):
    """True while a process with ``pid`` exists (and is not a zombie)."""
    try:
        with open(f'/proc/{pid}/stat', 'r', encoding='utf-8') as stream:
            return stream.read().split(')')[-1].split()[0] != 'Z'
    except OSError:
        return False


class Probe:
    """An rclpy node of the test process in the run's ROS domain (own context).

    Collects the newest ``/diagnostics`` status per node name in ``statuses`` and the newest
    sim time of ``/clock`` in ``sim_time`` (None before the first tick), so that a test waits
    for the run to reach a sim time (an event) rather than for some wall-clock seconds.
    """

    def __init__(self, env, name='test_probe'):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from paduav_control.nodes.topics import data_qos
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.statuses = {}
        self._status_counts = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      data_qos())
        self.sim_time = None
        self.node.create_subscription(Clock, '/clock', self._on_clock, data_qos())

    def _on_clock(self, msg):
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9

    def wait_sim_time(self, t, timeout=120.0):
        """Spin until ``/clock`` has reached ``t`` [s]; returns False after ``timeout`` [s]."""
        return self.spin_until(lambda: self.sim_time is not None and self.sim_time >= t,
                               timeout)

    def count_statuses(self, node):
        """How many ``/diagnostics`` statuses of ``node`` have arrived (heartbeats to wait on)."""
        return self._status_counts.get(node, 0)

    def _on_diag(self, msg):
        for status in msg.status:
            self._status_counts[status.name] = self._status_counts.get(status.name, 0) + 1
            values = {kv.key: kv.value for kv in status.values}
            self.statuses[status.name] = (status.level[0] if isinstance(status.level, bytes)
                                          else int(status.level), status.message, values)

    def spin(self, seconds):
        """Process callbacks for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def spin_until(self, predicate, timeout):
        """Spin until ``predicate()`` is true; returns its last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return bool(predicate())

    def counter(self, node, key):
        """Integer counter ``key`` of ``node``'s last status (0 when absent)."""
        status = self.statuses.get(node)
        return int(status[2].get(key, 0)) if status else 0

    def close(self):
        """Destroy the node and shut the context down."""
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


DROP_HOOK = '''
"""Test hook (imported at start-up via PYTHONPATH): one node loses one of its outputs."""
import os
if os.environ.get('PADUAV_TEST_DROP_NODE'):
    from paduav_control.nodes import base_node as _base_node

    _orig = _base_node.PaduavNode.send
    _node = os.environ['PADUAV_TEST_DROP_NODE']
    _stamp = os.environ.get('PADUAV_TEST_DROP_STAMP')
    _done = []

    def _send(self, ns, publisher, msg):
        if not _done and self.get_name() == _node and (_stamp is None or ns == int(_stamp)):
            _done.append(ns)               # kept for a re-send, never published: lost
            if self._sent_ns != ns:
                self._sent_ns, self._sent = ns, []
            self._sent.append((publisher, msg))
            print('test hook: dropped the output of', _node, 'stamped', ns, flush=True)
            return
        return _orig(self, ns, publisher, msg)

    _base_node.PaduavNode.send = _send
'''


def drop_output_env(tmp_path, node, stamp_ns=None, **extra):
    """:func:`private_env` whose processes load a hook: ``node`` loses one output.

    The output stamped ``stamp_ns`` (the first one when None) is computed and kept for a
    re-send but never published, as a full queue or an unmatched publisher would lose it. The
    hook is a ``sitecustomize`` module on ``PYTHONPATH``; it prints ``test hook: dropped the
    output of NODE stamped NS``.
    """
    hook = tmp_path / 'hook'
    hook.mkdir(exist_ok=True)
    (hook / 'sitecustomize.py').write_text(DROP_HOOK, encoding='utf-8')
    if stamp_ns is not None:
        extra['PADUAV_TEST_DROP_STAMP'] = int(stamp_ns)
    env = private_env(PADUAV_TEST_DROP_NODE=node, **extra)
    env['PYTHONPATH'] = f'{hook}{os.pathsep}{env.get("PYTHONPATH", "")}'
    return env
