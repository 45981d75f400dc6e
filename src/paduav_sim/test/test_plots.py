"""Figures and the numbers behind them: hinge angles, saturation counts, actual wrench, files."""

import json
import math
import os

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core import so3
from paduav_control.core.params import load_params
from paduav_sim import plots, scenario

angle = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(theta=angle, phi=st.floats(-1.4, 1.4), psi=angle)
def test_hinge_angles_round_trip(theta, phi, psi):
    """R = Rz(psi) Rx(phi) Ry(theta) is rebuilt exactly from hinge_angles(R)."""
    R = so3.Rz(psi) @ so3.Rx(phi) @ so3.Ry(theta)
    th, ph, ps = plots.hinge_angles(R)[0]
    np.testing.assert_allclose(so3.Rz(ps) @ so3.Rx(ph) @ so3.Ry(th), R, atol=1e-12)
    assert abs(ph - phi) < 1e-9
    assert abs(so3.wrap_pi(th - theta)) < 1e-9 and abs(so3.wrap_pi(ps - psi)) < 1e-9


def test_hinge_angles_regular_through_the_vertical():
    """Pitching through 90 deg at yaw 0.3 and a small bank: every angle moves smoothly.

    ZYX Euler angles of the same motion swing by about 180 deg in roll and yaw (through pitch
    90 deg they flip, and ZYX pitch folds back below 90 deg): the reason for the hinge-angle
    figure.
    """
    thetas = np.linspace(1.3, 1.85, 2001)            # through pi/2
    Rs = np.array([so3.Rz(0.3) @ so3.Rx(0.02) @ so3.Ry(t) for t in thetas])
    ang = plots.hinge_angles(Rs)
    np.testing.assert_allclose(ang[:, 0], thetas, atol=1e-12)
    np.testing.assert_allclose(ang[:, 1], 0.02, atol=1e-12)
    np.testing.assert_allclose(ang[:, 2], 0.3, atol=1e-12)
    eul = np.array([so3.matrix_to_euler_zyx(R) for R in Rs])
    assert np.ptp(eul[:, 0]) > 2.5 and np.ptp(eul[:, 2]) > 2.5
    assert np.max(eul[:, 1]) <= math.pi / 2


def test_hinge_angles_equal_zyx_without_bank():
    """For phi = 0 (no roll) hinge pitch and heading are ZYX pitch and yaw."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        th, ps = rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1)
        R = so3.euler_zyx_to_matrix(0.0, th, ps)
        np.testing.assert_allclose(plots.hinge_angles(R)[0], [th, 0.0, ps], atol=1e-12)


def _table(n=40):
    t = np.arange(n) * 0.005
    tab = {c: np.zeros(n) for c in scenario.COLUMNS}
    tab['t'] = t
    tab['qw'][:] = 1.0
    tab['qw_d'][:] = 1.0
    return tab


def test_saturation_masks_per_axis():
    tab = _table()
    tab['T1'][:] = 18.0
    tab['T1'][3:7] = 40.0           # at T_max: 4 steps
    tab['T2'][:] = 18.0
    tab['T2'][10] = 0.0             # at zero: 1 step
    tab['tau1_y'][5:8] = -2.0       # 3 steps at -limit
    tab['tau2_z'][0:2] = 0.5        # 2 steps at the 0.5 N m z limit
    tab['tau2_x'][20] = 1.999       # below its limit
    tab['tau1_x'][21] = np.nan      # unknown: not counted
    masks = scenario.saturation_masks(tab, 40.0, [2.0, 2.0, 0.5])
    counts = {k: int(np.count_nonzero(m)) for k, m in masks.items()}
    assert counts == {'T1': 4, 'T2': 1, 'tau1_x': 0, 'tau1_y': 3, 'tau1_z': 0, 'tau2_x': 0,
                      'tau2_y': 0, 'tau2_z': 2}


def test_actual_wrench_at_hover_balances_gravity():
    """Level hover thrust m_L g / 2 each, beta = 0: zero net force and zero torque."""
    v = load_params().vehicle
    tab = _table()
    tab['T1'][:] = tab['T2'][:] = 0.5 * v.mass_total * v.gravity
    F, tau = plots.actual_wrench(tab, v.arm_length, v.mass_total, v.gravity)
    np.testing.assert_allclose(F, 0.0, atol=1e-12)
    np.testing.assert_allclose(tau, 0.0, atol=1e-12)
    # vertical configuration: body pitched 90 deg, both joints -90 deg, same thrusts
    q = so3.matrix_to_quat(so3.Ry(math.pi / 2))
    for c, x in zip('xyzw', q):
        tab['q' + c][:] = x
    tab['beta1'][:] = tab['beta2'][:] = -math.pi / 2
    F, tau = plots.actual_wrench(tab, v.arm_length, v.mass_total, v.gravity)
    np.testing.assert_allclose(F, 0.0, atol=1e-9)


@pytest.fixture(scope='module')
def baseline_run(tmp_path_factory):
    """A short diverging run: the baseline at the vertical from the start, 3 s."""
    out = tmp_path_factory.mktemp('baseline')
    scn = scenario.load_scenario('case1')
    scn['reference']['pitch'] = {'type': 'constant', 'value_deg': 90.0}
    scn['initial']['pitch_deg'] = 90.0 - math.degrees(0.05)
    summary, table = scenario.run(scn, 'baseline', duration=3.0, out_dir=out)
    return out, summary, table


def test_summary_counts_saturation_and_names_the_limits(baseline_run):
    out, summary, table = baseline_run
    saved = json.loads((out / 'summary.json').read_text())
    assert set(saved['saturated_steps']) == {'T1', 'T2', 'tau1_x', 'tau1_y', 'tau1_z',
                                             'tau2_x', 'tau2_y', 'tau2_z'}
    plant = saved['plant']
    masks = scenario.saturation_masks(table, plant['thrust_max'], plant['torque_max'])
    assert saved['saturated_steps'] == {k: int(np.count_nonzero(m)) for k, m in masks.items()}
    assert sum(saved['saturated_steps'].values()) > 0   # the baseline saturates here


def test_every_figure_is_written(baseline_run):
    out, summary, _ = baseline_run
    names = ('overview.png', 'position.png', 'attitude.png', 'attitude_euler.png',
             'attitude_error.png', 'attitude_quaternion.png', 'inputs.png',
             'equivalent_force.png', 'equivalent_torque.png', 'joints.png', 'path_3d.png')
    assert sorted(summary['plots']) == sorted(names)
    for name in names:
        assert os.path.getsize(out / name) > 5000, name
    table = plots.read_table(out / 'trajectory.csv')
    again = plots.plot_all(table, str(out / 'again'), 'again', summary)
    assert sorted(os.path.basename(p) for p in again) == sorted(names)
