"""Executor choice: the EventsExecutor (rclpy.experimental) gives the same lockstep run.

The executor changes the scheduling only; in lockstep the results must not depend on it, in
separate processes or with every node composed in one process and one executor.
"""

import pytest
from stack_support import (
    AGREEMENT_TOL,
    headless,
    max_difference,
    read_outputs,
    require_ros,
    run_stack,
)

DURATION, SEED = 4.0, 2


@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_events_executor_lockstep_matches_headless(tmp_path, layout):
    require_ros()
    pytest.importorskip('rclpy.experimental')
    out = tmp_path / 'run'
    extra = ['--composed'] if layout == 'composed' else []
    code, text = run_stack('--scenario', 'case1', '--duration', DURATION, '--seed', SEED,
                           '--executor', 'events', '--out', out, '--no-plots', *extra)
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    _, ref_table = headless('case1', DURATION, SEED)
    worst, column = max_difference(table, ref_table)
    assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
    assert summary['stack_counters']['command_timeouts'] == 0


def test_realtime_mode_runs_paced_by_the_wall_clock(tmp_path):
    """Realtime mode (hardware-in-the-loop pacing) runs and reports stale commands if any.

    Only sim-time outcomes are asserted: the run completes its steps and a hover stays near
    its set point whatever the pacing (stale commands are held, counted, never NaN).
    """
    require_ros()
    out = tmp_path / 'rt'
    code, text = run_stack('--scenario', 'hover', '--duration', 3.0, '--mode', 'realtime',
                           '--composed', '--executor', 'events', '--out', out, '--no-plots')
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    assert summary['mode'] == 'realtime' and summary['control_steps'] == 600
    assert summary['max_position_error'] < 1.0
    counters = summary['stack_counters']
    assert counters['stale_commands'] == counters.get('command1.stale', 0) + \
        counters.get('command2.stale', 0)
