"""What already held keeps holding with the shipped extensions (issue 14, item 4).

The singularity-free controller, with config/paduav.yaml as shipped (designed joint and attitude
gains, position integral, force management), under the paper's delays, noise and disturbance:
pitch to -90 deg, through 120 and 180 deg, a 360 deg pitch loop, a yaw turn at the vertical, a
start at the vertical. Each run: no divergence, no NaN, a few hybrid jumps at most (no
chattering), and the final attitude and position on target.
"""

import math
import os

import numpy as np
import pytest

from paduav_control.core.params import load_params
from paduav_sim import scenario

WIDE = {'hinge': {'range_deg': [-720.0, 720.0]}}     # several turns: a continuous joint

HARDWARE = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..', 'config',
                        'profiles', 'hardware.yaml')


def _pitch(start, *segments):
    return {'type': 'segments', 'start_deg': start, 'segments': [
        {'type': 'hold', 'duration': 1.0}] + [
        {'type': 'step', 'duration': d, 'to_deg': to} for d, to in segments]}


CASES = {
    'pitch_to_minus_90': dict(pitch=_pitch(0.0, (6.0, -90.0)), duration=14.0),
    'through_120': dict(pitch=_pitch(0.0, (8.0, 120.0)), duration=18.0),
    'through_180': dict(pitch=_pitch(0.0, (10.0, 180.0)), duration=20.0, wide=True),
    'loop_360': dict(pitch=_pitch(0.0, (16.0, 360.0)), duration=26.0, wide=True),
    'yaw_turn_at_vertical': dict(pitch=_pitch(0.0, (6.0, 90.0)),
                                 yaw={'type': 'segments', 'start_deg': 0.0, 'segments': [
                                     {'type': 'hold', 'duration': 8.0},
                                     {'type': 'step', 'duration': 6.0, 'to_deg': 90.0}]},
                                 duration=18.0),
    'start_at_vertical': dict(pitch={'type': 'constant', 'value_deg': 90.0}, duration=8.0,
                              initial={'pitch_deg': 90.0, 'beta_deg': [-90.0, -90.0]}),
}


def _mapping(case):
    mapping = scenario.load_scenario('hover')
    ref = mapping['reference']
    ref['pitch'] = case['pitch']
    if 'yaw' in case:
        ref['yaw'] = case['yaw']
    mapping['duration'] = case['duration']
    if case.get('wide'):
        mapping['params'] = WIDE
        mapping['plant'] = WIDE
    if 'initial' in case:
        mapping['initial'].update(case['initial'])
    return mapping


@pytest.mark.parametrize('name', sorted(CASES))
def test_held_capability(name, monkeypatch):
    case = CASES[name]
    made = []
    make = scenario.make_controller

    def keep(params, name, thrust_method=None):
        made.append(make(params, name, thrust_method))
        return made[-1]

    monkeypatch.setattr(scenario, 'make_controller', keep)
    s, tab = scenario.run(_mapping(case), 'singularity_free', load_params(HARDWARE))
    assert not s['diverged'], s['divergence_reason']
    for col in ('px', 'py', 'pz', 'qx', 'qw', 'beta1', 'beta2', 'T1', 'T2', 'tau1_y'):
        assert np.all(np.isfinite(tab[col])), col
    assert s['controller_errors'] == 0
    # no hybrid chattering: the jumps at most a handful over a whole loop
    assert made[0].att_memory.jumps <= 4
    last = tab['t'] >= tab['t'][-1] - 2.0
    assert np.max(tab['x_axis_err'][last]) < math.radians(5.0)
    assert np.max(tab['pos_err'][last]) < 0.1
    assert np.max(tab['pos_err']) < 0.5
