"""Case 1 and case 2 through the node stack (separate processes, lockstep) vs the headless runner.

Each node runs in its own process (``stack`` runner, SingleThreadedExecutor). For the same seed
the lockstep stack must reproduce the headless ``scenario`` run row by row (same noise draws,
same delays, same control chain), and so satisfy the same bounds: with the paper's controller
(config/profiles/paper.yaml) and with the extensions beyond the paper on
(config/profiles/hardware.yaml: position integral, force management, thrust projection, each in
the node that owns that part of the chain).
"""

import pytest
from stack_support import (
    AGREEMENT_TOL,
    assert_case_bounds,
    FLOWN,
    HARDWARE,
    headless,
    max_difference,
    read_outputs,
    require_ros,
    run_stack,
)

DURATION = 12.0  # s of sim time: the pitch ramp (2-10 s) and 2 s of the vertical hold


@pytest.mark.parametrize('scenario,seed,config', [
    ('case1', 3, FLOWN), ('case2', 5, FLOWN), ('case1', 4, HARDWARE)],
    ids=['case1-paper', 'case2-paper', 'case1-hardware'])
def test_case_lockstep_matches_headless(tmp_path, scenario, seed, config):
    require_ros()
    out = tmp_path / 'stack'
    code, text = run_stack('--scenario', scenario, '--duration', DURATION, '--seed', seed,
                           '--out', out, '--no-plots', config=config)
    assert code == 0, text[-4000:]
    # a normal end is announced: no node reports its inputs stale while the plant writes
    assert text.count('the plant finished its run') >= 6, text[-4000:]
    assert 'is stale' not in text, text[-4000:]
    summary, table = read_outputs(out)
    ref_summary, ref_table = headless(scenario, DURATION, seed, config=config)

    # GIVEN the same seed, WHEN both runners run, THEN every step agrees.
    assert summary['control_steps'] == ref_summary['control_steps'] == int(DURATION * 200)
    worst, column = max_difference(table, ref_table)
    assert worst < AGREEMENT_TOL, f'{column} differs by {worst}'
    worst_p, column = max_difference(table, ref_table, ('px', 'py', 'pz'))
    assert worst_p < 1e-5, f'{column} differs by {worst_p} m'
    # every step used fresh commands: no timeout, no late or rejected message
    counters = summary['stack_counters']
    assert counters['command_timeouts'] == 0 and counters['commands_late'] == 0
    assert summary['controller_invalid_steps'] == 0
    assert_case_bounds(summary, scenario)
    assert_case_bounds(ref_summary, scenario)
    for key in ('max_position_error', 'final_x_axis_error_deg', 'max_thrust'):
        assert summary[key] == pytest.approx(ref_summary[key], abs=1e-3)  # m, deg, N
    if config == HARDWARE:
        # the extensions act: without them the same run is another trajectory (6.9 cm apart
        # within the 12 s of case 1, seed 4)
        _, off_table = headless(scenario, DURATION, seed, config=config, overrides=[
            ('control.integral_gain', 0.0), ('control.force_management', False),
            ('control.thrust_projection', False)])
        worst_off, _ = max_difference(table, off_table, ('px', 'py', 'pz'))
        assert worst_off > 100 * AGREEMENT_TOL, worst_off
