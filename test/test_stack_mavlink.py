"""The deploy chain through MAVLink: ``stack --actuation mavlink`` (issue 15, items 2, 4 and 6).

Real processes: the node stack, the ``mavlink_bridge`` node and, in the plant process, two
simulated PX4 (``paduav_sim.sitl``) on UDP sockets of 127.0.0.1 (free ports picked by the
runner), in a private ROS domain. Every assertion is on sim-time results and on events of the
run (messages, modes in ``summary.json``), never on wall-clock speed.
"""

import pytest
from stack_support import max_difference, read_outputs, require_ros, run_stack

DURATION = 6.0  # s of sim time: level hover and the start of the pitch ramp (2-10 s)
# The bridge sends float32 fields (q, rates, thrust): the MAVLink chain rounds each setpoint at
# 6e-8 relative, which the in-process chain does not. Measured after 1 s of case 1: 5e-9 m in
# position, 1.3e-5 rad in the joint angles, 1.2e-3 N in the rotors' thrust (the stiff motor and
# rate loops amplify the rounding); the tolerances are 30-100 times the 6 s values, a lost or
# held setpoint (one step: 5 ms) is orders of magnitude larger.
POSITION_TOL = 1e-4      # m
ANGLE_TOL = 1e-3         # rad


def _chain(scenario, duration, seed, profile, tune='stock'):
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


@pytest.mark.parametrize('profile', ['attitude_thrust', 'rates_thrust'])
def test_case1_through_mavlink_matches_the_in_process_chain(tmp_path, profile):
    require_ros()
    out = tmp_path / 'stack'
    code, text = run_stack('--scenario', 'case1', '--duration', DURATION, '--seed', 2,
                           '--actuation', 'mavlink', '--profile', profile, '--out', out,
                           '--no-plots', timeout=900.0)
    assert code == 0, text[-4000:]
    summary, table = read_outputs(out)
    _assert_engaged(summary, text)
    steps = int(round(DURATION * 200))
    assert summary['control_steps'] == steps
    for sub in summary['subplanes']:
        # every step's setpoint reached the autopilot and was flown at its step
        assert sub['steps_flown'] == steps and sub['setpoints_accepted'] == steps, sub
        assert sub['failsafe_time_s'] == 0.0 and sub['failovers'] == 0, sub
    assert summary['stack_counters']['command_timeouts'] == 0, summary['stack_counters']

    # GIVEN the same seed, WHEN the in-process chain flies the same profile, THEN every step
    # agrees up to the float32 rounding of the MAVLink fields.
    ref_summary, ref_table = _chain('case1', DURATION, 2, profile)
    worst_p, col = max_difference(table, ref_table, ('px', 'py', 'pz'))
    assert worst_p < POSITION_TOL, f'{col} differs by {worst_p} m'
    worst_a, col = max_difference(table, ref_table, ('qx', 'qy', 'qz', 'qw', 'beta1', 'beta2'))
    assert worst_a < ANGLE_TOL, f'{col} differs by {worst_a}'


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

