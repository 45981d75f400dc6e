"""Faults in a running node stack are detected and reported, never ignored, never crash a node.

- a controller process killed mid-run: the lockstep plant reports command timeouts (log,
  counters, ``/diagnostics``) and aborts after ``max_consecutive_timeouts``; the controllers then
  report their state input stale;
- the ``stack`` runner notices a dead process, reports its exit code and stops the rest;
- NaN / Inf / wrong-size messages injected on every topic during a lockstep run are rejected
  and counted; the run is unaffected (it still equals the headless run) and no node dies.
"""

import math
import signal
import time

from stack_support import (
    AGREEMENT_TOL,
    drop_output_env,
    headless,
    max_difference,
    node_commands,
    pid_alive,
    private_env,
    Probe,
    Proc,
    read_outputs,
    require_ros,
    run_stack,
    stack_command,
    started_pids,
)


def test_killed_node_is_detected_by_the_plant_and_state_goes_stale(tmp_path):
    require_ros()
    env = private_env()
    out = tmp_path / 'run'
    cmds = node_commands('--scenario', 'case1', '--duration', 60, '--seed', 1, '--out', out,
                         '--no-plots', '--command-timeout', 3.0,
                         '--ros-arg=-p', '--ros-arg=nodes.plant.max_consecutive_timeouts:=3',
                         '--ros-arg=-p', '--ros-arg=nodes.stale_timeout:=1.0')
    procs = {name: Proc(argv, env) for name, argv in cmds}
    probe = Probe(env)
    try:
        assert procs['plant'].wait_for('starting the lockstep run', 120), procs['plant'].text
        assert probe.wait_sim_time(0.2), procs['plant'].text[-3000:]  # the run goes on
        assert procs['plant'].proc.poll() is None
        # WHEN a joint tracker dies without a word
        procs['joint_tracker1'].proc.send_signal(signal.SIGKILL)
        # THEN the plant reports the missing command, counts it and aborts the run
        code = procs['plant'].wait(60)
        plant_log = procs['plant'].text
        assert code == 4, plant_log[-3000:]      # aborted (paduav_control.cli.EXIT_ABORTED)
        assert 'no command from subplane 1' in plant_log
        assert 'run aborted: 3 consecutive command timeouts' in plant_log
        summary, table = read_outputs(out)
        assert summary['aborted'] and summary['stack_counters']['command1.timeouts'] == 3
        assert 'command2.timeouts' not in summary['stack_counters']
        assert table['valid'][-1] == 0.0 and table['valid'][0] == 1.0
        # AND with the plant gone, the controllers report their odometry stale
        def odom_stale():
            level, message = probe.statuses.get('/position_controller', (0, ''))[:2]
            return level == 1 and 'stale input' in message and 'odom' in message

        # (an earlier status may name odom too, e.g. while it waits: wait for the stale one)
        assert probe.spin_until(odom_stale, 60), probe.statuses
        level, message, values = probe.statuses['/position_controller']
        assert int(values['odom.stale_events']) >= 1
        # the surviving nodes are still alive
        for name in ('reference', 'position_controller', 'flatness_allocation',
                     'attitude_controller', 'joint_tracker2'):
            assert procs[name].proc.poll() is None, (name, procs[name].text[-2000:])
    finally:
        probe.close()
        for proc in procs.values():
            proc.kill()


def test_stack_runner_reports_a_dead_process_and_stops_all(tmp_path):
    require_ros()
    env = private_env()
    out = tmp_path / 'run'
    stack = Proc(stack_command('--scenario', 'case1', '--duration', 60, '--out', out,
                               '--no-plots'), env)
    probe = Probe(env)
    try:
        assert stack.wait_for('starting the lockstep run', 120), stack.text
        assert probe.wait_sim_time(0.1), stack.text[-3000:]  # 20 steps have run
        pids = started_pids(stack.text)
        assert len(pids) == 7
        import os
        os.kill(pids['joint_tracker2'], signal.SIGKILL)
        code = stack.wait(60)
        assert code == 5, stack.text[-3000:]     # a node died (cli.EXIT_NODE_DIED)
        assert 'joint_tracker2 died with exit code -9' in stack.text
        for name, pid in pids.items():
            assert not pid_alive(pid), name
        # the plant was stopped cleanly (SIGINT) and wrote what had run
        summary, table = read_outputs(out)
        assert summary['abort_reason'] == 'interrupted' and len(table['t']) > 10
    finally:
        probe.close()
        stack.kill()


def test_ctrl_c_stops_every_process_cleanly(tmp_path):
    require_ros()
    env = private_env()
    stack = Proc(stack_command('--scenario', 'case2', '--duration', 60, '--out',
                               tmp_path / 'run', '--no-plots'), env)
    probe = Probe(env)
    try:
        assert stack.wait_for('starting the lockstep run', 120), stack.text
        assert probe.wait_sim_time(0.05), stack.text[-3000:]
        pids = started_pids(stack.text)
        stack.signal(signal.SIGINT)
        code = stack.wait(60)
        assert code == 130, stack.text[-3000:]
        assert 'stopping every process' in stack.text
        assert 'SIGKILL' not in stack.text and 'Traceback' not in stack.text
        for name, pid in pids.items():
            assert not pid_alive(pid), name
        summary, _ = read_outputs(tmp_path / 'run')
        assert summary['abort_reason'] == 'interrupted'
    finally:
        probe.close()
        stack.kill()


def _garbage(now_ns):
    """One malformed message per input topic (NaN, Inf, wrong sizes, negative thrust)."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from paduav_control.nodes.timing import ns_to_stamp
    from paduav_msgs.msg import AllocationStatus, AttitudeSetpoint, FlatReference, SubplaneCommand
    stamp = ns_to_stamp(now_ns)
    odom = Odometry()
    odom.header.stamp = stamp
    odom.pose.pose.orientation.w = 1.0
    odom.pose.pose.position.x = math.nan
    joints_short = JointState(name=[], position=[0.1], velocity=[0.0])
    joints_short.header.stamp = stamp
    joints_nan = JointState(name=['beta1', 'beta2'], position=[0.0, math.inf],
                            velocity=[0.0, 0.0])
    joints_nan.header.stamp = stamp
    ref = FlatReference()
    ref.header.stamp = stamp
    ref.pitch = math.nan
    force = WrenchStamped()
    force.header.stamp = stamp
    force.wrench.force.z = math.inf
    sp = AttitudeSetpoint()
    sp.header.stamp = stamp
    sp.orientation.w = math.nan
    alloc = SubplaneCommand(subplane=1, thrust=math.nan)
    alloc.header.stamp = stamp
    cmd_neg = SubplaneCommand(subplane=1, thrust=-5.0)
    cmd_neg.header.stamp = stamp
    cmd_nan = SubplaneCommand(subplane=2, thrust=10.0)
    cmd_nan.header.stamp = stamp
    cmd_nan.torque.y = math.nan
    status = AllocationStatus(attitude_error=math.nan)
    status.header.stamp = stamp
    return [('/paduav/allocation_status', status), ('/paduav/odom', odom),
            ('/paduav/joint_states', joints_short), ('/paduav/joint_states', joints_nan),
            ('/paduav/reference', ref), ('/paduav/force_command', force),
            ('/paduav/attitude_setpoint', sp), ('/paduav/subplane1/allocation', alloc),
            ('/paduav/subplane1/command', cmd_neg), ('/paduav/subplane2/command', cmd_nan)]


def test_malformed_messages_are_rejected_counted_and_harmless(tmp_path):
    require_ros()
    from paduav_control.nodes.topics import data_qos
    env = private_env()
    out = tmp_path / 'run'
    duration, seed = 4.0, 1
    # the command timeout raised as run_stack does: on a loaded machine a slow step must not
    # become a held command (the run would no longer be the clean one)
    stack = Proc(stack_command('--scenario', 'case1', '--duration', duration, '--seed', seed,
                               '--out', out, '--no-plots', '--command-timeout', 10.0), env)
    probe = Probe(env)
    pubs = {}
    try:
        assert stack.wait_for('starting the lockstep run', 120), stack.text
        sent = 0
        while stack.proc.poll() is None:
            for topic, msg in _garbage(int(time.time() * 1e9) % 10**9 + 10**9):
                if topic not in pubs:
                    pubs[topic] = probe.node.create_publisher(type(msg), topic, data_qos())
                pubs[topic].publish(msg)
                sent += 1
            probe.spin(0.05)
        probe.spin(1.5)  # the last diagnostics
        code = stack.wait(30)
        assert code == 0, stack.text[-3000:]
        assert sent > 100
        assert 'died' not in stack.text and 'Traceback' not in stack.text
        # the run is exactly the clean one: nothing malformed got through
        summary, table = read_outputs(out)
        _, ref_table = headless('case1', duration, seed)
        worst, column = max_difference(table, ref_table)
        assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
        # and every node counted what it rejected
        assert summary['stack_counters']['command1.rejected'] > 0
        assert summary['stack_counters']['command2.rejected'] > 0
        checks = {
            '/position_controller': ('odom.rejected', 'reference.rejected',
                                     'allocation_status.rejected', 'rejected.nonfinite'),
            '/flatness_allocation': ('force_command.rejected', 'reference.rejected'),
            '/attitude_controller': ('attitude_setpoint.rejected', 'odom.rejected',
                                     'joint_states.rejected', 'rejected.size'),
            '/joint_tracker1': ('allocation.rejected', 'joint_states.rejected',
                                'rejected.size', 'rejected.nonfinite'),
            '/joint_tracker2': ('joint_states.rejected',),
        }
        for node, keys in checks.items():
            assert node in probe.statuses, (node, sorted(probe.statuses))
            for key in keys:
                assert probe.counter(node, key) > 0, (node, key, probe.statuses[node])
    finally:
        probe.close()
        stack.kill()


def test_late_joining_nodes_get_the_first_step_again_and_the_run_stays_exact(tmp_path):
    """The plant starts alone (no graph wait); the controllers join seconds later.

    Until a first command arrives the plant re-sends step 0 (priming sample included) instead
    of advancing, so the run is still the headless one for the same seed.
    """
    require_ros()
    env = private_env()
    out = tmp_path / 'run'
    duration, seed = 2.0, 6
    cmds = dict(node_commands('--scenario', 'case2', '--duration', duration, '--seed', seed,
                              '--out', out, '--no-plots', '--command-timeout', 0.5,
                              '--ros-arg=-p', '--ros-arg=nodes.plant.wait_for_graph:=false'))
    plant = Proc(cmds.pop('plant'), env)
    others = []
    try:
        assert plant.wait_for('sending it again', 120), plant.text
        others = [Proc(argv, env) for argv in cmds.values()]
        assert plant.wait(120) == 0, plant.text[-3000:]
        summary, table = read_outputs(out)
        assert summary['stack_counters']['startup_retries'] >= 1
        assert summary['stack_counters']['command_timeouts'] == 0
        _, ref_table = headless('case2', duration, seed)
        worst, column = max_difference(table, ref_table)
        assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
    finally:
        plant.kill()
        for proc in others:
            proc.kill()


def test_a_lost_command_is_recovered_by_resending_the_step(tmp_path):
    """A command lost in transit costs a re-sent step, not a timeout: the run is the clean one.

    A start-up hook in joint_tracker2's process (sitecustomize on PYTHONPATH) computes its
    command for step 40 (t = 0.2 s) but never publishes it, as a queue overflow would lose it.
    After ``resend_after`` the plant publishes step 40 again; the tracker repeats its cached
    answer; the run must equal the headless one with no timeout.
    """
    require_ros()
    env = drop_output_env(tmp_path, 'joint_tracker2', 200_000_000)
    out = tmp_path / 'run'
    duration, seed = 1.0, 2
    code, text = run_stack('--scenario', 'case1', '--duration', duration, '--seed', seed,
                           '--out', out, '--no-plots', env=env)
    assert code == 0, text[-3000:]
    assert 'test hook: dropped the output of joint_tracker2 stamped 200000000' in text, \
        text[-3000:]
    assert 'sending the step again' in text, text[-3000:]
    summary, table = read_outputs(out)
    counters = summary['stack_counters']
    assert counters.get('step_resends', 0) >= 1
    assert counters['command_timeouts'] == 0
    _, ref_table = headless('case1', duration, seed)
    worst, column = max_difference(table, ref_table)
    assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
