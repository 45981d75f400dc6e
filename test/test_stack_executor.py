"""Executor and layout choice give the same lockstep run; the realtime deadline watch.

The executor and the layout change the scheduling and the transport only; in lockstep the
results must not depend on them: separate processes, every node composed in one process and
one executor, or composed with the loop topics delivered in-process (direct). In realtime the
deadline watch's counts must add up and grade the run.
"""

import pytest
from stack_support import (
    AGREEMENT_TOL,
    drop_output_env,
    headless,
    max_difference,
    private_env,
    Probe,
    Proc,
    read_outputs,
    require_ros,
    run_stack,
    stack_command,
)

DURATION, SEED = 4.0, 2


@pytest.mark.parametrize('layout', ['processes', 'composed', 'direct'])
def test_events_executor_lockstep_matches_headless(tmp_path, layout):
    require_ros()
    pytest.importorskip('rclpy.experimental')
    out = tmp_path / 'run'
    extra = ['--layout', layout]
    code, text = run_stack('--scenario', 'case1', '--duration', DURATION, '--seed', SEED,
                           '--executor', 'events', '--out', out, '--no-plots', *extra)
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    _, ref_table = headless('case1', DURATION, SEED)
    worst, column = max_difference(table, ref_table)
    assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
    assert summary['stack_counters']['command_timeouts'] == 0


def _check_deadline_watch(summary, text, steps):
    """The deadline section adds up and the printed summary says the same."""
    dl = summary['deadline']
    counters = summary['stack_counters']
    assert dl['mode'] == 'realtime' and dl['steps'] == steps
    assert dl['on_time'] + dl['late'] + dl['missed'] == steps
    assert (dl['on_time'], dl['late'], dl['missed']) == (
        counters['deadline.on_time'], counters['deadline.late'], counters['deadline.missed'])
    assert summary['controller_invalid_steps'] == dl['missed']  # a held step is marked
    e2e = dl['end_to_end']
    assert dl['on_time'] + dl['late'] <= e2e['n'] <= steps
    assert 0.0 < e2e['p50_s'] <= e2e['p99_s'] <= e2e['max_s']
    assert set(dl['stages']) == {'reference', 'force_command', 'attitude_setpoint',
                                 'body_wrench', 'command1', 'command2'}
    for name in ('position_controller', 'flatness_allocation', 'attitude_controller',
                 'joint_tracker1', 'joint_tracker2'):
        work = dl['node_work'][name]
        assert 0.0 < work['p50_ms'] <= work['p99_ms'], (name, work)
    assert f'run summary: {steps} steps (realtime)' in text
    assert f'missed {dl["missed"]}; budget' in text and dl['level'].upper() in text


def test_realtime_default_layout_watches_its_deadline(tmp_path):
    """``--mode realtime`` alone: the direct layout; the deadline watch reports and grades.

    Only counts and their consistency are asserted, never a wall-clock figure: the budget is
    set to 1 us, which any real p99 exceeds, so the level is WARN (or ERROR if a step missed
    its commands on this machine), on ``/diagnostics`` and in the summary alike.
    """
    require_ros()
    env = private_env()
    out = tmp_path / 'rt'
    stack = Proc(stack_command('--scenario', 'hover', '--duration', 3.0, '--mode', 'realtime',
                               '--out', out, '--no-plots', '--ros-arg=-p',
                               '--ros-arg=nodes.plant.latency_budget:=1e-06'), env)
    probe = Probe(env)
    try:
        assert probe.spin_until(lambda: stack.proc.poll() is not None, 300), stack.text[-3000:]
        assert stack.wait(30) == 0, stack.text[-4000:]
        assert '[stack] started composed' in stack.text  # one process: the direct layout
        summary, _ = read_outputs(out)
        assert summary['mode'] == 'realtime' and summary['control_steps'] == 600
        assert summary['max_position_error'] < 1.0
        _check_deadline_watch(summary, stack.text, 600)
        dl = summary['deadline']
        assert dl['level'] == ('error' if dl['missed'] else 'warn'), dl
        # the plant's last status heard (1 Hz, so possibly from before a late miss)
        level, message, values = probe.statuses['/plant']
        assert level in (1, 2) and ('missed' if level == 2 else 'budget') in message, message
        assert float(values['latency.e2e.p99_ms']) > 0.0 and values['latency.budget_ms'] == '0.001'
    finally:
        probe.close()
        stack.kill()


def test_a_missing_realtime_command_is_an_error_and_held(tmp_path):
    """joint_tracker2 loses its command of t = 0.5 s: that step is missed, held, and an ERROR."""
    require_ros()
    env = drop_output_env(tmp_path, 'joint_tracker2', 500_000_000)
    out = tmp_path / 'rt'
    code, text = run_stack('--scenario', 'hover', '--duration', 2.0, '--mode', 'realtime',
                           '--out', out, '--no-plots', env=env)
    assert code == 0, text[-4000:]
    assert 'test hook: dropped the output of joint_tracker2 stamped 500000000' in text
    summary, table = read_outputs(out)
    _check_deadline_watch(summary, text, 400)
    dl = summary['deadline']
    assert dl['missed'] >= 1 and dl['missing']['command2'] >= 1 and dl['level'] == 'error'
    assert 'missed their commands' in dl['message'] and 'ERROR' in text
    row = int(round(0.5 * 200))
    assert table['valid'][row] == 0.0  # the held step is marked invalid
    assert summary['max_position_error'] < 1.0


def test_realtime_seven_processes_still_runs(tmp_path):
    """``--layout processes``: the realtime plant with every node its own process completes.

    Only sim-time outcomes are asserted: the run completes its steps and a hover stays near
    its set point whatever the pacing (missed commands are held, counted, never NaN).
    """
    require_ros()
    out = tmp_path / 'rt'
    code, text = run_stack('--scenario', 'hover', '--duration', 2.0, '--mode', 'realtime',
                           '--layout', 'processes', '--executor', 'events', '--out', out,
                           '--no-plots')
    assert code == 0, text[-4000:]
    summary, _ = read_outputs(out)
    assert summary['mode'] == 'realtime' and summary['control_steps'] == 400
    assert summary['max_position_error'] < 1.0
    _check_deadline_watch(summary, text, 400)
