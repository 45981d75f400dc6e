"""A slow start is not a fault: nothing is reported stale while the lockstep graph waits.

The failure seen in CI on a loaded machine: the plant's view of the graph was complete, but a
joint tracker's command publisher had not yet matched the plant's subscription (DDS discovery is
not symmetric), so its answer to step 0 was lost. The plant waited for ``command_timeout``
before sending step 0 again, and meanwhile every node, silent since step 0, reported its inputs
stale after ``stale_timeout``. Both starts below reproduce that wait; the run must report
nothing stale (the plant's heartbeat says it is alive and waiting on the step the inputs
delivered), re-send step 0 every ``resend_after``, and still be exactly the headless run.
"""

from stack_support import (
    AGREEMENT_TOL,
    drop_output_env,
    headless,
    max_difference,
    node_commands,
    private_env,
    Probe,
    Proc,
    read_outputs,
    require_ros,
    run_stack,
)


def _assert_nothing_stale(text, summary):
    assert 'is stale' not in text, text[-4000:]
    assert 'stale input' not in text, text[-4000:]
    counters = summary['stack_counters']
    assert counters['command_timeouts'] == 0 and counters['commands_late'] == 0


def test_a_lost_first_command_costs_a_resent_step_and_nothing_is_stale(tmp_path):
    """joint_tracker1's answer to step 0 is lost; the graph waits for the re-sent step 0."""
    require_ros()
    env = drop_output_env(tmp_path, 'joint_tracker1')
    out = tmp_path / 'run'
    duration, seed = 1.0, 3
    # the stale timeout below the re-send period: without the heartbeat every node that
    # answered step 0 would report its inputs stale while the plant waits
    code, text = run_stack('--scenario', 'case1', '--duration', duration, '--seed', seed,
                           '--out', out, '--no-plots',
                           '--ros-arg=-p', '--ros-arg=nodes.plant.resend_after:=3.0',
                           '--ros-arg=-p', '--ros-arg=nodes.stale_timeout:=1.0', env=env)
    assert code == 0, text[-4000:]
    assert 'test hook: dropped the output of joint_tracker1 stamped 0' in text, text[-4000:]
    assert 'sending it again' in text, text[-4000:]
    summary, table = read_outputs(out)
    assert summary['stack_counters']['startup_retries'] >= 1
    _assert_nothing_stale(text, summary)
    _, ref_table = headless('case1', duration, seed)
    worst, column = max_difference(table, ref_table)
    assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'


def test_a_node_started_late_is_waited_for_and_nothing_is_stale(tmp_path):
    """A late node: the others answered step 0 and wait for it over five diagnostics periods.

    The plant starts at once (no graph wait); joint_tracker1 is started only then.
    """
    require_ros()
    env = private_env()
    out = tmp_path / 'run'
    duration, seed = 1.0, 4
    cmds = dict(node_commands('--scenario', 'case2', '--duration', duration, '--seed', seed,
                              '--out', out, '--no-plots', '--command-timeout', 30.0,
                              '--ros-arg=-p', '--ros-arg=nodes.plant.wait_for_graph:=false',
                              '--ros-arg=-p', '--ros-arg=nodes.stale_timeout:=1.0'))
    late = cmds.pop('joint_tracker1')
    procs = {name: Proc(argv, env) for name, argv in cmds.items()}
    probe = Probe(env)
    try:
        # step 0 went round the graph up to joint_tracker2 (its command is in) ...
        assert probe.spin_until(
            lambda: probe.counter('/joint_tracker2', 'published') >= 1, 120), \
            procs['plant'].text[-3000:]
        # ... then the others wait, over five diagnostics of the plant (one per second)
        beats = probe.count_statuses('/plant')
        assert probe.spin_until(lambda: probe.count_statuses('/plant') >= beats + 5, 120)
        procs['joint_tracker1'] = Proc(late, env)
        assert procs['plant'].wait(300) == 0, procs['plant'].text[-3000:]
        text = ''.join(p.text for p in procs.values())
        summary, table = read_outputs(out)
        assert summary['stack_counters']['startup_retries'] >= 1
        _assert_nothing_stale(text, summary)
        for name in ('/position_controller', '/attitude_controller', '/joint_tracker2'):
            assert probe.counter(name, 'stale_events') == 0, probe.statuses[name]
        _, ref_table = headless('case2', duration, seed)
        worst, column = max_difference(table, ref_table)
        assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
    finally:
        probe.close()
        for proc in procs.values():
            proc.kill()


def test_realtime_paces_only_once_step_0_is_answered(tmp_path):
    """Realtime: a lost answer to step 0 is sent again before the clock starts, never held.

    The failure seen under load (7 processes, two busy loops beside): the realtime clock started
    with the graph matched, the first commands were lost to discovery, the plant held no
    command at all (``command2 stale (age inf s sim)``) and the hover fell 5 m in 1 s. Now step
    0 goes round like a lockstep step, re-sent until both commands are back, and the pacing
    starts then: step 0 is taken with its own commands whatever the machine's load.
    """
    require_ros()
    env = drop_output_env(tmp_path, 'joint_tracker1')
    out = tmp_path / 'rt'
    code, text = run_stack('--scenario', 'hover', '--duration', 1.0, '--mode', 'realtime',
                           '--out', out, '--no-plots', env=env)
    assert code == 0, text[-4000:]
    assert 'test hook: dropped the output of joint_tracker1 stamped 0' in text, text[-4000:]
    assert 'sending it again' in text and 'realtime pacing at 200 Hz (step 0 answered)' in text
    assert 'age inf' not in text, text[-4000:]
    summary, table = read_outputs(out)
    counters = summary['stack_counters']
    assert counters['startup_retries'] >= 1 and counters.get('startup_incomplete', 0) == 0
    assert table['valid'][0] == 1.0             # step 0 with its own commands
    assert summary['deadline']['steps'] == 200 and summary['max_position_error'] < 1.0
