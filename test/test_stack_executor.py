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
