"""The deploy chain in-process: controller -> bridge mapping -> simulated autopilots -> plant.

A shortened case 1 (to 14 s: the pitch reaches the vertical at 10 s, then 4 s of hold) through
each profile with the hinged-vehicle design of ``config/autopilot.yaml`` must stay within the
direct path's case 1 bounds of issue 15 (final body-x error <= 5 deg, position error <= 0.5 m
throughout and <= 0.2 m at the end); the CLI writes the same outputs as the direct path and
reports a bad autopilot configuration in one line.
"""

import json
import os

import numpy as np
import pytest

from paduav_control.bridge import frames, setpoint as bridge_setpoint
from paduav_control.core.params import load_params
from paduav_sim import scenario
from paduav_sim.autopilot.chain import AutopilotActuation, bridge_subplanes
from paduav_sim.autopilot.params import load_autopilot_params
from paduav_sim.autopilot.study import BOUNDS, holds
from paduav_sim.world import SimWorld

SHORT_CASE1 = 14.0
# docs/deploy_path.md's results and these checks fly the paper's controller through the chain
PAPER = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..', 'config',
                     'profiles', 'paper.yaml')


def _short_case1(profile, tune):
    scn = scenario.load_scenario('case1')
    summary, table = scenario.run(scn, params=load_params(PAPER), duration=SHORT_CASE1,
                                  plots=False, actuation={
                                      'kind': 'autopilot', 'profile': profile, 'tune': tune})
    assert summary['actuation'] == 'autopilot' and summary['profile'] == profile
    assert table['t'][-1] == pytest.approx(SHORT_CASE1 - 0.005)
    return summary


@pytest.mark.parametrize('profile', ['attitude_thrust', 'rates_thrust', 'actuator_controls'])
def test_short_case1_through_each_profile(profile):
    """The hinged design holds the vertical within the case 1 bounds through each profile.

    ``actuator_controls`` is checked to 14 s too; over the full 25 s its position error grows
    past 0.5 m (the 30 ms motor lag on the paper's joint loop, docs/deploy_path.md), which
    this shortened run does not reach.
    """
    summary = _short_case1(profile, 'hinged')
    assert not summary['diverged']
    assert abs(summary['final_pitch_deg'] - 90.0) < BOUNDS['final_x_axis_error_deg']
    for key, bound in BOUNDS.items():
        assert summary[key] <= bound, (key, summary[key])
    assert holds(summary)
    for sub in summary['subplanes']:
        # every command went through the bridge mapping and was accepted by the firmware
        assert sub['commands_rejected_by_bridge'] == 0
        assert sub['setpoints_accepted'] == summary['control_steps']
        assert sub['failsafe_time_s'] == 0.0


def test_stock_rates_thrust_drifts_off_the_vertical():
    """Stock rates_thrust, no companion feedback: the body-x error grows at the vertical.

    The rates profile integrates its errors (measured 15 deg at 12 s, growing 1.5 deg/s); the
    thrust still holds the position.
    """
    summary = _short_case1('rates_thrust', 'stock')
    assert summary['final_x_axis_error_deg'] > 2.0 * BOUNDS['final_x_axis_error_deg']
    assert summary['max_position_error'] < BOUNDS['max_position_error']  # thrust still acts


def test_chain_uses_the_bridge_mapping_and_the_airframe_calibration():
    """The setpoint the autopilot gets is the bridge's encode() of the (shaped) command."""
    params = load_autopilot_params()
    cfgs = bridge_subplanes(params, 'actuator_controls')
    # actuator_controls normalisation = the allocator's full-scale torque per axis
    assert np.allclose(cfgs[0].torque_max_nm, [4.5, 4.5, 1.0], atol=1e-9)
    assert cfgs[0].thrust_curve.thrust_max == pytest.approx(40.0)
    world = SimWorld(load_params(), seed=0)
    chain = AutopilotActuation(world, 'attitude_thrust', 'stock', params)
    from paduav_control.core.types import SubplaneCommand
    cmd = SubplaneCommand(subplane=1, thrust=20.0, q_d=np.array([0.0, 0.0, 0.0, 1.0]))
    cmd2 = SubplaneCommand(subplane=2, thrust=20.0, q_d=np.array([0.0, 0.0, 0.0, 1.0]))
    chain.command(cmd, cmd2)
    sp = bridge_setpoint.encode(cmd, chain.cfgs[0])
    acc = chain.fcs[0].setpoint
    assert acc.thrust == pytest.approx(sp.thrust) == pytest.approx(0.5)
    # the identity in ENU/FLU (facing east) is a 90 deg NED yaw: Rz(pi/2), as the bridge sends
    assert np.allclose(acc.q_d, frames.wxyz_to_xyzw(sp.q))
    assert np.allclose(acc.q_d, [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)])
    # a command the bridge rejects (wrong subplane) never reaches the autopilot
    chain.command(cmd2, cmd2)
    assert chain.rejected[0] == 1 and chain.fcs[0].stats['setpoints'] == 1
    # the plant's own rotor lag is off: the autopilots model the motors
    assert world.sim_cfg['rotor_time_constant'] == 0.0


def test_world_hook_rejects_non_finite_outputs():
    world = SimWorld(load_params(), seed=0)
    with pytest.raises(ValueError, match='not finite'):
        world.apply_actuator_outputs([1.0, float('nan')], [[0.0] * 3, [0.0] * 3])
    world.apply_actuator_outputs([1.0, 2.0], [[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]])
    T1, T2, tau1, _ = world.commanded
    assert (T1, T2) == (1.0, 2.0) and np.allclose(tau1, [0.1, 0.2, 0.3])


def test_cli_writes_the_same_outputs(tmp_path):
    out = tmp_path / 'ap'
    rc = scenario.main(['--scenario', 'case1', '--duration', '0.5', '--actuation', 'autopilot',
                        '--profile', 'rates_thrust', '--tune', 'hinged', '--out', str(out)])
    assert rc == 0
    assert {'trajectory.csv', 'summary.json', 'position.png'} <= set(os.listdir(out))
    with open(out / 'summary.json', encoding='utf-8') as stream:
        summary = json.load(stream)
    assert summary['actuation'] == 'autopilot' and summary['profile'] == 'rates_thrust'
    with open(out / 'trajectory.csv', encoding='utf-8') as stream:
        assert stream.readline().strip().split(',') == list(scenario.COLUMNS)


def test_cli_bad_tune_is_one_line_error(tmp_path, capsys):
    rc = scenario.main(['--scenario', 'case1', '--actuation', 'autopilot', '--tune', 'nope',
                        '--out', str(tmp_path / 'x')])
    assert rc == 2
    err = capsys.readouterr().err
    assert 'tunes.nope' in err and 'stock' in err and 'Traceback' not in err


def test_same_seed_same_trajectory_through_the_autopilots():
    """The autopilots' sensor noise is seeded from the run's seed: runs repeat bit for bit."""
    scn = scenario.load_scenario('case1')
    act = {'kind': 'autopilot', 'profile': 'attitude_thrust', 'tune': 'hinged'}
    _, a = scenario.run(scn, duration=0.5, seed=4, plots=False, actuation=act)
    _, b = scenario.run(scn, duration=0.5, seed=4, plots=False, actuation=act)
    _, c = scenario.run(scn, duration=0.5, seed=5, plots=False, actuation=act)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in scenario.COLUMNS)
    assert not np.array_equal(a['px'], c['px'])
