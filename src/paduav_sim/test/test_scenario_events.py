"""Scenario events, the plant's true vehicle and the example scenario, headless.

Gusts, a thrust loss and a sensor dropout act in ``SimWorld`` (shared by both runners); the
plant's ``plant:`` block changes the simulated vehicle and not the controller's model; the
hinge stops act in the plant and are reported.
"""

import copy
import math

import numpy as np
import pytest

from paduav_control.core.params import load_params
from paduav_control.core.types import BodyState, SubplaneCommand
from paduav_sim import scenario
from paduav_sim.world import SimWorld


@pytest.fixture(scope='module')
def params():
    return load_params()


def _world(params, events, **kw):
    w = SimWorld(params, seed=2, events=events, **kw)
    w.reset(BodyState(p=np.array([0.0, 0.0, 1.0])))
    return w


def test_gust_shapes(params):
    events = [{'type': 'gust', 'shape': 'one_cosine', 't0': 1.0, 'duration': 2.0,
               'force': [2.0, 0.0, -1.0], 'torque': [0.0, 0.0, 0.0]},
              {'type': 'gust', 'shape': 'step', 't0': 5.0, 'duration': 0.5,
               'force': [0.0, 1.0, 0.0], 'torque': [0.0, 0.2, 0.0]}]
    w = _world(params, events)
    assert w.gust(0.5) == (None, None) and w.gust(3.0) == (None, None)
    f, n = w.gust(2.0)                                  # the 1-cosine peak at mid-gust
    assert f == pytest.approx((2.0, 0.0, -1.0)) and n is None
    assert w.gust(1.5)[0][0] == pytest.approx(2.0 * 0.5 * (1.0 - math.cos(math.pi / 2.0)))
    assert w.gust(5.2) == ((0.0, 1.0, 0.0), (0.0, 0.2, 0.0))
    assert w.gust(5.5) == (None, None)                 # [t0, t0 + duration)


def test_gust_pushes_the_vehicle(params):
    gust = [{'type': 'gust', 'shape': 'step', 't0': 0.0, 'duration': 10.0,
             'force': [3.0, 0.0, 0.0], 'torque': [0.0, 0.0, 0.0]}]
    worlds = [_world(params, ev, ideal=True) for ev in ((), gust)]
    T = worlds[0].dynamics.m_total * params.vehicle.gravity / 2.0
    for w in worlds:
        for _ in range(100):
            w.apply(SubplaneCommand(1, T), SubplaneCommand(2, T))
            w.advance(0.005)
    dx = worlds[1].true_state().p[0] - worlds[0].true_state().p[0]
    m = worlds[0].dynamics.m_total
    assert dx == pytest.approx(0.5 * 3.0 / m * 0.5 ** 2, rel=1e-3)    # x = F t^2 / (2 m)


def test_thrust_loss_scales_one_subplane_from_its_time(params):
    loss = [{'type': 'thrust_loss', 't0': 0.1, 'subplane': 2, 'factor': 0.5,
             'duration': None}]
    w = _world(params, loss)
    c1 = SubplaneCommand(1, 10.0, np.array([0.1, 0.2, 0.0]))
    c2 = SubplaneCommand(2, 12.0, np.array([0.0, 0.4, 0.1]))
    w.apply(c1, c2)
    assert w._eff[1] == 12.0
    w.advance(0.1)
    w.apply(c1, c2)
    assert w._eff[0] == 10.0 and w._eff[1] == 6.0 and w._eff[3] == (0.0, 0.2, 0.05)
    assert w.commanded_lists()[1] == 12.0          # the log keeps the command


def test_sensor_dropout_holds_the_streams(params):
    drop = [{'type': 'sensor_dropout', 't0': 0.05, 'duration': 0.05,
             'streams': ['position', 'joint_angle']}]
    w = _world(params, drop)
    w.reset(BodyState(p=np.array([0.0, 0.0, 1.0]), v=np.array([1.0, 0.0, 0.0])))
    samples = []
    for _ in range(30):
        samples.append(w.sense())
        w.advance(0.005)
    held = samples[9]                                 # t = 0.045, the last before the dropout
    for s in samples[10:20]:                          # t in [0.05, 0.1)
        assert np.array_equal(s.p, held.p) and np.array_equal(s.beta, held.beta)
        assert not np.array_equal(s.v, held.v)       # the other streams go on
    assert samples[20].p[0] > held.p[0] + 0.04        # back at t = 0.1 (v = 1 m/s)


def test_plant_block_changes_the_truth_not_the_model(params):
    doc = scenario.load_scenario('hover')
    doc['plant'] = {'vehicle': {'mass_body': 1.6}, 'rotor_time_constant': 0.03,
                    'hinge': {'friction_viscous': 0.01}}
    doc['params'] = {'gains': {'k_p': 1.5}}
    scn = scenario.resolve(doc)
    assert scn.params.vehicle.mass_body == 1.251 and scn.params.gains.k_p == 1.5
    assert scn.plant.vehicle.mass_body == 1.6 and scn.plant.rotor_time_constant == 0.03
    assert scn.plant.vehicle.arm_length == scn.params.vehicle.arm_length
    assert scn.plant.hinge['friction_viscous'] == 0.01
    w = SimWorld(scn.params, plant=scn.plant)
    assert w.dynamics.m_b == 1.6 and w.sim_cfg['rotor_time_constant'] == 0.03
    summary, _ = scenario.run(scn, duration=1.0)
    assert summary['plant_mass_total'] == pytest.approx(1.6 + 2 * 1.251)
    assert summary['model_mass_total'] == pytest.approx(3.753)


def test_hinge_stop_engages_and_is_reported(params):
    """A plant whose stop is narrower than the pitch manoeuvre: its joints sit on the stop."""
    doc = copy.deepcopy(scenario.load_scenario('case1'))
    doc['plant'] = {'hinge': {'range_deg': [-60.0, 60.0], 'stop_stiffness': 30.0}}
    summary, table = scenario.run(scenario.resolve(doc), duration=12.0, ideal=True)
    assert summary['hinge_stop_time'] > 1.0
    assert np.min(table['beta1']) > math.radians(-60.0) - 0.5
    free, _ = scenario.run(scenario.resolve(scenario.load_scenario('case1')), duration=12.0,
                           ideal=True)
    assert free['hinge_stop_time'] == 0.0


def test_example_scenario_waypoints_gust_heavier_plant():
    scn = scenario.resolve(scenario.load_scenario('waypoints_gust'))
    assert scn.plant.vehicle.mass_total > scn.params.vehicle.mass_total
    assert [e['type'] for e in scn.events] == ['gust']
    summary, table = scenario.run(scn, seed=0)
    assert not summary['diverged']
    assert summary['max_position_error'] < 0.6
    assert abs(summary['final_pitch_deg'] - 90.0) < 3.0
    ref_end = scn.reference.sample(scn.duration)
    assert ref_end.p.tolist() == pytest.approx([0.0, 1.0, 1.0])   # the last waypoint reached
