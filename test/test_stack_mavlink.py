"""The deploy chain through MAVLink: ``stack --actuation mavlink`` (issue 15, items 2, 4 and 6).

Real processes: the node stack, the ``mavlink_bridge`` node and, in the plant process, two
simulated PX4 (``paduav_sim.sitl``) on UDP sockets of 127.0.0.1 (free ports picked by the
runner), in a private ROS domain. Every assertion is on sim-time results and on events of the
run (messages, modes in ``summary.json``), never on wall-clock speed.

The judged commands of issue 15 (``--profile attitude_thrust`` / ``rates_thrust``, no
``--tune``, the shipped configuration) are flown shortened and judged from ``trajectory.csv`` by
``scripts/check_bounds.py``; the comparisons with the in-process chain fly the paper's
controller (``stack_support.FLOWN``) with the default and the stock tune.
"""

import os
import sys

import pytest
from stack_support import CONFIG, max_difference, read_outputs, require_ros, run_stack, WS

sys.path.insert(0, os.path.join(WS, 'scripts'))
import check_bounds  # noqa: E402 - scripts/check_bounds.py, the judge of issue 15

DURATION = 6.0  # s of sim time: level hover and the start of the pitch ramp (2-10 s)
# The bridge sends float32 fields (q, rates, thrust): the MAVLink chain rounds each setpoint at
# 6e-8 relative, which the in-process chain does not. Measured after 1 s of case 1: 5e-9 m in
# position, 1.3e-5 rad in the joint angles, 1.2e-3 N in the rotors' thrust (the stiff motor and
# rate loops amplify the rounding); the tolerances are 30-100 times the 6 s values, a lost or
# held setpoint (one step: 5 ms) is orders of magnitude larger.
POSITION_TOL = 1e-4      # m
ANGLE_TOL = 1e-3         # rad
# With the default tune's rate feedback (rates_thrust) the runs agree as closely (measured
# 1.6e-8 m, 8e-9 rad: the bridge shapes with the measurement of the command's stamp). With its
# heading alignment (attitude_thrust) the one estimator is fed at other instants in the two
# runners (see the test): measured 9.3e-5 m and 3.1e-4 in the quaternion after 6 s; the
# tolerances are 10-15 times that.
HEADING_POSITION_TOL = 1e-3   # m
HEADING_ANGLE_TOL = 5e-3      # rad (quaternion components, joint angles)


# The judged commands (issue 15) shortened to the vertical's hold: the pitch ramp ends at 10 s.
JUDGED_DURATION = 14.0
DEFAULT_TUNE = 'hinged'   # stack --tune's default (nodes/stack.py)


def _chain(scenario, duration, seed, profile, tune):
    from stack_support import FLOWN

    from paduav_control.core.params import load_params
    from paduav_sim import scenario as runner
    return runner.run(runner.load_scenario(scenario), 'singularity_free', load_params(FLOWN),
                      duration=duration, seed=seed, plots=False,
                      actuation={'kind': 'autopilot', 'profile': profile, 'tune': tune})


def _assert_engaged(summary, text):
    """Both autopilots were armed and put in OFFBOARD by the bridge, and flew every step."""
    assert '~/set_offboard: both subplanes in OFFBOARD' in text, text[-4000:]
    assert '~/arm: both subplanes armed' in text, text[-4000:]
    assert summary['actuation'] == 'mavlink'
    for sub in summary['subplanes']:
        assert sub['armed'] and sub['protocol_mode'] == 'OFFBOARD', sub


def _assert_every_step_flown(summary, duration):
    steps = int(round(duration * 200))
    assert summary['control_steps'] == steps
    for sub in summary['subplanes']:
        # every step's setpoint reached the autopilot and was flown at its step
        assert sub['steps_flown'] == steps and sub['setpoints_accepted'] == steps, sub
        assert sub['failsafe_time_s'] == 0.0 and sub['failovers'] == 0, sub
    assert summary['stack_counters']['command_timeouts'] == 0, summary['stack_counters']


@pytest.mark.parametrize('profile', ['attitude_thrust', 'rates_thrust'])
@pytest.mark.parametrize('tune', [None, 'stock'])
def test_case1_through_mavlink_matches_the_in_process_chain(tmp_path, profile, tune):
    """The bridge over UDP flies what ``scenario --actuation autopilot`` flies, same tune.

    ``tune`` None: no ``--tune``, the default (``hinged``) with the companion shaping in the
    bridge (``rate_feedback`` for ``rates_thrust``, ``heading_alignment: rotate`` for
    ``attitude_thrust``) and in the chain through the same code; ``stock``: none.
    """
    require_ros()
    out = tmp_path / 'stack'
    code, text = run_stack('--scenario', 'case1', '--duration', DURATION, '--seed', 2,
                           '--actuation', 'mavlink', '--profile', profile, '--out', out,
                           '--no-plots', *(('--tune', tune) if tune else ()), timeout=900.0)
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    _assert_engaged(summary, text)
    _assert_every_step_flown(summary, DURATION)
    tune = tune or DEFAULT_TUNE
    assert summary['tune'] == tune
    shaped = tune == DEFAULT_TUNE
    assert summary['companion_rate_feedback'] is (shaped and profile == 'rates_thrust')
    assert summary['companion_heading_alignment'] is (shaped and profile == 'attitude_thrust')

    # GIVEN the same seed, WHEN the in-process chain flies the same profile and tune, THEN
    # every step agrees up to the float32 rounding of the MAVLink fields.
    ref_summary, ref_table = _chain('case1', DURATION, 2, profile, tune)
    assert ref_summary['companion_rate_feedback'] is summary['companion_rate_feedback']
    position_tol, angle_tol = POSITION_TOL, ANGLE_TOL
    if summary['companion_heading_alignment']:
        # the heading estimate is one estimator fed at different instants: the bridge on each
        # ATTITUDE_QUATERNION (50 Hz, whichever body odometry it holds then), the chain at
        # each command (200 Hz); both converge on the same offsets
        position_tol, angle_tol = HEADING_POSITION_TOL, HEADING_ANGLE_TOL
    worst_p, col_p = max_difference(table, ref_table, ('px', 'py', 'pz'))
    worst_a, col_a = max_difference(table, ref_table, ('qx', 'qy', 'qz', 'qw', 'beta1',
                                                       'beta2'))
    print(f'{profile} {tune}: largest differences {worst_p:.3g} m ({col_p}), {worst_a:.3g} '
          f'({col_a})')
    assert worst_p < position_tol, f'{col_p} differs by {worst_p} m'
    assert worst_a < angle_tol, f'{col_a} differs by {worst_a}'


@pytest.mark.parametrize('profile', ['attitude_thrust', 'rates_thrust'])
def test_judged_case1_commands_hold_the_bounds_through_the_bridge(tmp_path, profile):
    """``stack --scenario case1 --actuation mavlink --profile P`` (no ``--tune``), shortened.

    Flies the shipped ``config/paduav.yaml`` (as the judged command: no ``--config``) to 4 s
    into the vertical hold; judged from ``trajectory.csv`` by ``scripts/check_bounds.py``:
    final body-x error <= 5 deg, position error <= 0.5 m throughout, <= 0.2 m at the end.
    """
    require_ros()
    out = tmp_path / 'stack'
    code, text = run_stack('--config', CONFIG, '--scenario', 'case1', '--duration',
                           JUDGED_DURATION, '--actuation', 'mavlink', '--profile', profile,
                           '--out', out, '--no-plots', timeout=1800.0)
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    _assert_engaged(summary, text)
    _assert_every_step_flown(summary, JUDGED_DURATION)
    assert summary['tune'] == DEFAULT_TUNE
    assert table['t'][-1] == pytest.approx(JUDGED_DURATION - 0.005)
    verdict = check_bounds.judge(os.path.join(out, 'trajectory.csv'))
    assert verdict['pass'], verdict
    assert abs(verdict['final_x_axis_error_deg'] - summary['final_x_axis_error_deg']) < 1e-6


def test_subplane_autopilot_leaving_offboard_mid_flight_is_handled_by_the_pair_policy(
        tmp_path):
    """Subplane 1's pilot switches it to POSCTL at 1 s: the bridge sends subplane 2 to AUTO.LAND.

    ``failsafe_policy: failsafe_mode`` (config/bridge.yaml): a subplane lost from the
    engagement sends the other to its ``failsafe_mode``; the bridge stops streaming to both
    (the fault is latched until a re-engage) and the plant stops waiting for their setpoints.
    """
    require_ros()
    out = tmp_path / 'stack'
    code, text = run_stack('--scenario', 'case1', '--duration', 3.0, '--seed', 1,
                           '--actuation', 'mavlink', '--profile', 'attitude_thrust',
                           '--out', out, '--no-plots',
                           '--ros-arg=-p', '--ros-arg=nodes.plant.sitl_fault:=mode_change',
                           '--ros-arg=-p', '--ros-arg=nodes.plant.sitl_fault_time:=1.0',
                           timeout=900.0)
    # the run ends by itself with its outputs (diverged is allowed: half the vehicle lost its
    # offboard control), never aborted for silent commands
    assert code in (0, 1), text[-4000:]
    summary, _ = read_outputs(out)
    assert not summary['aborted'], summary['abort_reason']
    assert summary['injected_fault']['kind'] == 'mode_change'
    assert summary['injected_fault']['at_s'] == pytest.approx(1.0, abs=0.006)
    sub1, sub2 = summary['subplanes']
    assert sub1['protocol_mode'] == 'POSCTL', sub1
    assert sub2['protocol_mode'] == 'AUTO.LAND', sub2
    assert 'subplane 1: ERROR' in text, text[-4000:]          # the bridge's fault report
    assert 'partner: subplane 1 lost' in text, text[-4000:]   # subplane 2 stops streaming
    # after the fault neither autopilot flew a setpoint any more
    fault_step = int(round(1.0 * 200))
    assert sub1['steps_flown'] <= fault_step + 1 and sub2['steps_flown'] < summary[
        'control_steps'], (sub1, sub2)

