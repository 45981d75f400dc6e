"""Controller extensions beyond the paper in closed loop on the full dynamics (issue 14).

- The ``paper`` profile (config/profiles/paper.yaml merged over config/paduav.yaml) reproduces
  docs/results/case1_singularity_free/summary.json (to rounding): the paper's behaviour is one
  setting away.
- The designed joint gains (core.joint_design) hold the joints at doubled delays with a 50 ms
  rotor lag where the paper's gains limit-cycle at the torque limit.
- The position integral removes a 30 % payload unknown to the controller.
"""

import json
import math
import os

import numpy as np
import pytest

from paduav_control.core.options import ControlOptions, paper
from paduav_control.core.params import load_params
from paduav_sim import scenario

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, '..', '..', '..'))
PAPER_PROFILE = os.path.join(ROOT, 'config', 'profiles', 'paper.yaml')
HARDWARE_PROFILE = os.path.join(ROOT, 'config', 'profiles', 'hardware.yaml')


def _params(profile='hardware', overrides=()):
    """``paper``, ``hardware`` (the extensions on) or ``shipped`` (config/paduav.yaml alone)."""
    path = {'paper': PAPER_PROFILE, 'hardware': HARDWARE_PROFILE, 'shipped': None}[profile]
    return load_params(path, overrides)


def _run(params, name='case1', duration=None, seed=0, controller='singularity_free',
         scenario_params=None, plant=None):
    mapping = scenario.load_scenario(name)
    if scenario_params:
        mapping['params'] = scenario_params
    if plant:
        mapping['plant'] = plant
    return scenario.run(mapping, controller, params, duration=duration, seed=seed)


def _stressed(params, gains=None):
    """Scenario params: every delay doubled, a 50 ms rotor lag, optional joint gains."""
    out = {'delays': {k: 2.0 * v for k, v in params.raw['delays'].items()},
           'sim': {'rotor_time_constant': 0.05}}
    if gains:
        out['gains'] = dict(gains)
    return out


def test_options_follow_the_schema_and_the_paper_profile():
    opts = ControlOptions.from_tree(_params().raw)
    assert opts.integral_gain > 0.0 and opts.force_management and opts.thrust_projection
    assert opts.torque_priority and opts.torque_at_measured_joints
    prof = _params('paper')
    assert ControlOptions.from_tree(prof.raw) == paper(opts)
    # the shipped file is the hardware profile (every runner implements the extensions)
    assert _params('shipped').raw == _params('hardware').raw
    assert (prof.gains.k_xi, prof.gains.k_p_beta, prof.gains.k_d_beta) == (2.0, 2.0, 2.0)
    assert (prof.gains.k_xi_roll, prof.gains.k_omega_roll) == (prof.gains.k_xi,
                                                               prof.gains.k_omega)
    with pytest.raises(ValueError, match='control.integral_gian'):
        _params(overrides=[('control.integral_gian', 0.1)])
    with pytest.raises(ValueError, match='control.force_taper_min'):
        _params(overrides=[('control.force_taper_min', 1.5)])
    with pytest.raises(ValueError, match='control.integral_gain'):
        _params(overrides=[('control.integral_gain', -0.1)])
    with pytest.raises(ValueError, match='force_taper_start_deg'):
        ControlOptions.from_tree(_params(overrides=[('control.force_taper_start_deg', 130.0)]
                                         ).raw)


def test_paper_profile_reproduces_the_published_case1_summary():
    s, _ = _run(_params('paper'))
    with open(os.path.join(ROOT, 'docs', 'results', 'case1_singularity_free', 'summary.json'),
              encoding='utf-8') as stream:
        ref = json.load(stream)
    for key in ('rms_position_error', 'max_position_error', 'final_position_error',
                'final_x_axis_error_deg', 'max_thrust', 'min_thrust', 'max_joint_error_deg'):
        # to rounding: the control core's rewrite (issue 12) reordered some float sums
        assert s[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key


def _joint_stats(tab):
    sat = np.mean(np.abs(np.concatenate([tab['tau1_y'], tab['tau2_y']])) >= 2.0 - 1e-9)
    last = tab['t'] >= tab['t'][-1] - 2.0
    jerr = np.degrees(np.max(np.abs(np.concatenate([
        (tab['beta1'] - tab['beta1_d'])[last], (tab['beta2'] - tab['beta2_d'])[last]]))))
    return sat, jerr


def test_designed_joint_gains_hold_at_doubled_delay_and_50ms_lag():
    # GIVEN doubled delays and a 50 ms rotor lag (the envelope's edge)
    # WHEN case 1 is flown with the paper's joint gains THEN tau_y limit-cycles at +-2 N m
    prof = _params('paper')
    _, tab = _run(prof, duration=12.0, scenario_params=_stressed(prof))
    sat_paper, _ = _joint_stats(tab)
    assert sat_paper > 0.3
    # WITH the designed gains (shipped) THEN no limit cycle: tau_y never at its limit and the
    # joints track within two degrees at the vertical
    shipped = _params('shipped').gains     # core.joint_design (test_core_joint_design.py)
    designed = {'k_p_beta': shipped.k_p_beta, 'k_d_beta': shipped.k_d_beta}
    s, tab = _run(prof, duration=12.0, scenario_params=_stressed(prof, designed))
    sat, jerr = _joint_stats(tab)
    assert not s['diverged'] and sat < 0.01 and jerr < 2.0


def test_integral_removes_an_unknown_30_percent_payload():
    # the plant is 30 % heavier than the controller's model (scenario plant:)
    params = _params()
    v = params.vehicle
    heavy = {'vehicle': {'mass_body': 1.3 * v.mass_body, 'mass_subplane': 1.3 * v.mass_subplane}}
    s, tab = _run(params, plant=heavy)
    assert not s['diverged']
    last = tab['t'] >= tab['t'][-1] - 2.0
    assert np.max(tab['pos_err'][last]) < 0.1
    # the paper's law sags dm g / (m_L k_p) = 2.45 m
    s_p, tab_p = _run(params, duration=10.0, plant=heavy,
                      scenario_params={'control': {'integral_gain': 0.0}})
    assert s_p['diverged'] or np.max(tab_p['pos_err'][tab_p['t'] > 8.0]) > 1.0
    assert math.isfinite(s['rms_position_error'])


def _tilted_hover(roll_deg, omega, duration):
    return {'name': 'tilted_hover', 'duration': duration,
            'initial': {'p': [0.0, 0.0, 1.0], 'roll_deg': roll_deg, 'omega': list(omega)},
            'reference': {'position': {'type': 'hold', 'p': [0.0, 0.0, 1.0]},
                          'pitch': {'type': 'constant', 'value_deg': 0.0},
                          'yaw': {'type': 'constant', 'value_deg': 0.0}}}


def test_roll_first_torque_split_levels_a_tilted_start_that_spins_in_yaw():
    # GIVEN a hover from a 60 deg roll with 1.7 rad/s of yaw rate: stopping the yaw needs about
    # ten times the 2 x 0.5 N m of yaw torque the level subplanes have
    mapping = _tilted_hover(60.0, (-1.7, 1.7, 1.7), 5.0)
    params = _params()
    # WITH the shipped torque split (roll before yaw) THEN the vehicle levels and stays near
    s, tab = scenario.run(dict(mapping), 'singularity_free', params)
    assert not s['diverged'] and s['max_position_error'] < 3.0      # measured: 2.15 m
    assert np.max(tab['att_err'][tab['t'] >= 3.5]) < 5.0            # deg
    # WITHOUT it (eq. 63 clipped per axis) the yaw demand turns into roll of the wrong sign:
    # measured, it diverges (5 m) at 1.3 s
    clipped = dict(mapping, params={'control': {'torque_priority': False}})
    s_c, _ = scenario.run(clipped, 'singularity_free', params)
    assert s_c['diverged'] or s_c['max_position_error'] > 2.0 * s['max_position_error']
