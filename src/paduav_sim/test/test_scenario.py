"""Headless scenario runner: output contract and the paper's Section 5 results.

Bounds. Ideal runs (no noise, delay, disturbance) are excited by the reference only, so errors
are small: a few mm of position error, a fraction of a degree of attitude error, thrusts near the
hover value m_L g / 2 = 18.4 N. In case 2 the centripetal force m_L r w^2 is made by tilting the
thrust of both subplanes, so the joints oscillate at the circle's frequency with amplitude
r w^2 / g (0.010 rad for r = 1 m, period 20 s).

With the paper's delays and the configured noise and disturbance, the position error has a
static part, the constant disturbance force over the position stiffness,
|F_dist| / (m_L k_p) = 0.28 N / (3.753 kg * 1.2 s^-2) = 0.06 m, plus a noise-driven part that is
dominated by joint-angle noise propagating into the pitch torque tau_b,y = d (T_2z - T_1z).
Measured over seeds 0-5 (k_d_beta = 2.0, see config/paduav.yaml): max position error
0.13-0.29 m, final x-axis error 0.3-1.1 deg in case 1; 0.13-0.29 m and 0.1-1.1 deg in case 2.
The noisy bounds below are about twice the worst measured value; they are not a
noise-propagation bound. With Table 2's k_d_beta = 5.0 the joint loop is unstable under the
0.01 s delay (test_core_joint_gains.py) and these bounds fail (1.3 m, 7.4 deg for seed 0).
"""

import csv
import json
import math
import os

import numpy as np
import pytest

from paduav_control.core.params import load_params
from paduav_sim import scenario

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
REQUIRED = ('t, px, py, pz, px_d, py_d, pz_d, qx, qy, qz, qw, qx_d, qy_d, qz_d, qw_d, beta1, '
            'beta2, beta1_d, beta2_d, T1, T2, tau1_x, tau1_y, tau1_z, tau2_x, tau2_y, '
            'tau2_z').split(', ')


@pytest.fixture(scope='module')
def params():
    return load_params()


def _run(params, name, controller='singularity_free', ideal=False, seed=0, duration=None):
    return scenario.run(scenario.load_scenario(name), controller, params, duration=duration,
                        seed=seed, ideal=ideal)


def test_output_contract(tmp_path):
    out = tmp_path / 'run'
    code = scenario.main(['--scenario', 'case2', '--controller', 'singularity_free',
                          '--duration', '1.0', '--seed', '3', '--out', str(out)])
    assert code == 0
    with open(out / 'trajectory.csv', newline='') as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    assert all(c in header for c in REQUIRED)
    assert len(rows) - 1 == 200
    t = np.array([float(r[header.index('t')]) for r in rows[1:]])
    np.testing.assert_allclose(np.diff(t), 0.005, atol=1e-12)
    summary = json.loads((out / 'summary.json').read_text())
    for key in ('rms_position_error', 'max_position_error', 'final_attitude_error_deg',
                'max_thrust', 'diverged', 'diverged_at', 'wall_time', 'real_time_factor',
                'seed', 'controller', 'scenario'):
        assert key in summary
    assert summary['seed'] == 3 and summary['scenario'] == 'case2'
    for png in ('position.png', 'attitude_euler.png', 'attitude_quaternion.png',
                'attitude_error.png', 'inputs.png', 'joints.png', 'equivalent_force.png',
                'equivalent_torque.png', 'path_3d.png'):
        assert os.path.getsize(out / png) > 1000


def test_same_seed_same_trajectory(params):
    _, a = _run(params, 'case1', duration=1.0, seed=9)
    _, b = _run(params, 'case1', duration=1.0, seed=9)
    for col in a:
        np.testing.assert_array_equal(a[col], b[col])


def test_case1_singularity_free_ideal(params):
    s, tab = _run(params, 'case1', ideal=True)
    assert not s['diverged']
    assert s['max_position_error'] < 0.05
    assert s['final_x_axis_error_deg'] < 0.5
    assert s['final_pitch_deg'] == pytest.approx(90.0, abs=0.5)
    assert 15.0 < s['min_thrust'] and s['max_thrust'] < 22.0


def test_case1_singularity_free_paper_conditions(params):
    s, tab = _run(params, 'case1')
    assert not s['diverged'] and s['duration_simulated'] == pytest.approx(25.0)
    # body x axis points down (vertical) at the end, within the bound explained above
    assert s['final_x_axis_error_deg'] < 3.0
    x_axis = np.array(s['final_body_x_axis_world'])
    assert math.degrees(math.acos(-x_axis[2])) < 3.0
    assert s['max_position_error'] < 0.6
    T = np.concatenate([tab['T1'], tab['T2']])
    assert T.min() >= 0.0 and T.max() <= 40.0


@pytest.mark.parametrize('profile', ['hardware', 'paper'])
def test_case1_baseline_fails_near_vertical(params, profile):
    # the paper's controller diverges or loses the attitude; with the shipped force management
    # (the force projected onto the measured body plane) it no longer diverges but still ends
    # far outside issue 14's 0.1 m target
    params = load_params(os.path.join(ROOT, 'config', 'profiles', f'{profile}.yaml'))
    s, tab = _run(params, 'case1', controller='baseline')
    late = tab['t'] > 9.0
    last = tab['t'] >= tab['t'][-1] - 2.0
    lost = (s['diverged'] or np.max(tab['x_axis_err'][late]) > math.radians(20.0)
            or np.max(tab['pos_err'][last]) > 0.1)
    assert lost
    if s['diverged']:
        # fails near pi/2: the reference pitch passes 80 deg at t = 8 s
        assert s['diverged_at'] > 8.0


def _sinusoid_fit(t, y, period):
    w = 2.0 * math.pi / period
    A = np.stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)], axis=1)
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    r2 = 1.0 - np.var(y - A @ c) / np.var(y)
    return r2, math.hypot(c[1], c[2])


def test_case2_ideal_joints_follow_sinusoids(params):
    scn = scenario.load_scenario('case2')
    pos = scn['reference']['position']
    s, tab = _run(params, 'case2', ideal=True)
    assert not s['diverged'] and s['max_position_error'] < 0.05
    late = tab['t'] >= 12.0     # pitch ramp and spin-up over
    amp_expected = pos['radius'] * (2.0 * math.pi / pos['period']) ** 2 / 9.81
    for k in ('beta1', 'beta2'):
        r2, amp = _sinusoid_fit(tab['t'][late], tab[k][late], pos['period'])
        assert r2 > 0.99
        assert amp == pytest.approx(amp_expected, rel=0.2)


def test_case2_paper_conditions(params):
    s, tab = _run(params, 'case2')
    assert not s['diverged']
    assert s['max_position_error'] < 0.6
    late = tab['t'] >= 12.0
    for k in ('beta1', 'beta2'):
        r2, _ = _sinusoid_fit(tab['t'][late], tab[k][late], 20.0)
        assert r2 > 0.8
    T = np.concatenate([tab['T1'], tab['T2']])
    assert T.min() >= 0.0 and T.max() <= 40.0


def test_hover_at_the_allocation_hover_thrust(params):
    """Level hover, ideal: the controller commands T_i = m_L g / 2 and the plant stays put."""
    s, tab = _run(params, 'hover', ideal=True, duration=5.0)
    v = params.vehicle
    hover = v.mass_total * v.gravity / 2.0
    np.testing.assert_allclose(tab['T1'], hover, rtol=1e-9)
    np.testing.assert_allclose(tab['T2'], hover, rtol=1e-9)
    assert s['max_position_error'] < 1e-9
    np.testing.assert_allclose(tab['beta1'], 0.0, atol=1e-9)


def test_bad_configuration_is_one_clear_error(tmp_path, capsys):
    """A malformed or out-of-range YAML, or an unknown scenario, exits 2 with the reason."""
    bad_value = tmp_path / 'bad_value.yaml'
    bad_value.write_text('/**:\n  ros__parameters:\n    vehicle: {mass_body: -3.0}\n')
    malformed = tmp_path / 'malformed.yaml'
    malformed.write_text('a: [\n')
    bad_scenario = tmp_path / 'bad_scn.yaml'
    bad_scenario.write_text('reference:\n  position: {type: spiral}\n')
    cases = [
        (['--scenario', 'case1', '--config', str(bad_value)], 'vehicle.mass_body'),
        (['--scenario', 'case1', '--config', str(malformed)], 'malformed YAML'),
        (['--scenario', str(malformed)], 'malformed YAML'),
        (['--scenario', str(bad_scenario)], 'position.type'),
        (['--scenario', 'no_such_case'], 'not found'),
    ]
    for argv, reason in cases:
        out = tmp_path / 'out'
        assert scenario.main(argv + ['--out', str(out)]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith('scenario: error:') and reason in err, (argv, err)
        assert not out.exists()


def test_case1_matches_the_reference_run():
    """The first 5.5 s of case 1 (noise, delays, disturbance, seed 0) equal a committed run.

    ``reference_case1.json`` holds every 100th row of ``trajectory.csv`` from the tree before
    the control core was rewritten without its written-out copies (issue 12). Every logged
    value must agree within 1e-9 of its column's largest magnitude in the reference rows (the
    rewrite is bit for bit except one last-bit rounding of Rodrigues' formula in the
    allocation; a libm differing in the last bit stays far inside the tolerance as well).
    """
    params = load_params(os.path.join(ROOT, 'config', 'profiles', 'paper.yaml'))  # paper
    path = os.path.join(os.path.dirname(__file__), 'reference_case1.json')
    with open(path, encoding='utf-8') as stream:
        ref = json.load(stream)
    _, table = _run(params, 'case1', duration=5.505)
    want = np.array(ref['rows'])
    got = np.array([[table[c][int(round(r[0] / 0.005))] for c in ref['columns']]
                    for r in ref['rows']])
    scale = np.maximum(np.max(np.abs(want), axis=0), 1e-300)
    worst = np.max(np.abs(got - want) / scale, axis=0)
    bad = {c: float(w) for c, w in zip(ref['columns'], worst) if not w <= 1e-9}
    assert not bad, bad
