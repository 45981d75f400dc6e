"""SimWorld: inputs, limits, rotor lag, disturbance, sensor noise, delays, reproducibility."""

import copy
import math

import numpy as np
import pytest

from paduav_control.core.delay import DelayLine
from paduav_control.core.params import load_params, params_from_tree
from paduav_control.core.types import BodyState, SubplaneCommand
from paduav_sim.world import FeedbackDelays, SimWorld, STREAMS


@pytest.fixture(scope='module')
def params():
    return load_params()


def with_tree(params, **sections):
    tree = copy.deepcopy(params.raw)
    for name, value in sections.items():
        tree.setdefault(name, {}).update(value)
    return params_from_tree(tree)


def hover_cmds(world):
    T = world.dynamics.m_total * world.vehicle.gravity / 2.0
    return SubplaneCommand(1, T, np.zeros(3)), SubplaneCommand(2, T, np.zeros(3))


def start(world):
    world.reset(BodyState(p=np.array([0.0, 0.0, 1.0])))


def test_defaults_match_section5_delays(params):
    w = SimWorld(params)
    assert w.delays == {'position': 0.02, 'velocity': 0.02, 'attitude': 0.01,
                        'angular_velocity': 0.01, 'joint_angle': 0.01, 'joint_rate': 0.01}
    assert w.h == pytest.approx(1e-3) and w.control_period == pytest.approx(5e-3)
    wi = SimWorld(params, ideal=True)
    assert all(v == 0.0 for v in wi.delays.values())
    assert all(v == 0.0 for v in wi.noise.values())


def test_ideal_hover_holds_and_sense_is_truth(params):
    w = SimWorld(params, ideal=True)
    start(w)
    w.apply(*hover_cmds(w))
    w.advance(2.0)
    s = w.true_state()
    assert w.t == pytest.approx(2.0)
    np.testing.assert_allclose(s.p, [0.0, 0.0, 1.0], atol=1e-10)
    m = w.sense()
    np.testing.assert_array_equal(m.p, s.p)
    np.testing.assert_array_equal(m.q, s.q)


def test_nan_commands_rejected_last_valid_kept(params):
    w = SimWorld(params, ideal=True)
    start(w)
    c1, c2 = hover_cmds(w)
    assert w.apply(c1, c2)
    bad = SubplaneCommand(1, float('nan'), np.zeros(3))
    assert not w.apply(bad, c2)
    assert not w.apply(c1, SubplaneCommand(2, 1.0, np.array([0.0, math.inf, 0.0])))
    assert w.rejected == 2
    w.advance(1.0)
    np.testing.assert_allclose(w.true_state().p, [0.0, 0.0, 1.0], atol=1e-10)
    assert w.is_finite()


def test_thrust_and_torque_limits(params):
    w = SimWorld(params, ideal=True)
    start(w)
    w.apply(SubplaneCommand(1, 100.0, np.array([5.0, -5.0, 5.0])),
            SubplaneCommand(2, -3.0, np.zeros(3)))
    w.advance(0.005)
    T1, T2, tau1, _ = w.applied
    assert T1 == params.vehicle.thrust_max and T2 == 0.0
    np.testing.assert_allclose(tau1, [2.0, -2.0, 0.5])
    assert w.saturated == 2


def test_rotor_lag_first_order(params):
    p = with_tree(params, sim={'rotor_time_constant': 0.05})
    w = SimWorld(p, seed=0)
    w.noise = dict.fromkeys(w.noise, 0.0)
    start(w)
    w.apply(SubplaneCommand(1, 10.0, np.zeros(3)), SubplaneCommand(2, 10.0, np.zeros(3)))
    w.advance(0.05)
    T1 = w.applied[0]
    assert T1 == pytest.approx(10.0 * (1.0 - math.exp(-1.0)), rel=1e-9)
    assert SimWorld(p, ideal=True).sim_cfg['rotor_time_constant'] == 0.0


def test_constant_disturbance_force_accelerates_the_vehicle(params):
    """Hover thrust plus a world force f: p_ddot = f / m_L exactly (identical subplanes)."""
    f = np.array([0.3, -0.6, 0.9])
    p = with_tree(params, disturbance={'force': list(f), 'force_std': 0.0, 'torque_std': 0.0})
    w = SimWorld(p)
    start(w)
    w.apply(*hover_cmds(w))
    w.advance(1.0)
    mL = w.dynamics.m_total
    np.testing.assert_allclose(w.true_state().p, [0.0, 0.0, 1.0] + 0.5 * f / mL, atol=1e-10)


def test_same_seed_reproduces_bit_for_bit(params):
    def run(seed):
        w = SimWorld(params, seed=seed)
        start(w)
        out = []
        for k in range(200):
            c1, c2 = hover_cmds(w)
            c1.torque = np.array([0.01 * math.sin(k), 0.0, 0.0])
            w.apply(c1, c2)
            m = w.sense()
            out.append(np.concatenate([m.p, m.v, m.q, m.omega, m.beta, m.beta_dot]))
            w.advance(w.control_period)
        s = w.true_state()
        return np.array(out), np.concatenate([s.p, s.v, s.q, s.omega, s.beta])
    a, sa = run(5)
    b, sb = run(5)
    c, _ = run(6)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sa, sb)
    assert not np.array_equal(a, c)


def test_noise_levels_match_config(params):
    w = SimWorld(params, seed=1)
    start(w)
    truth = w.true_state()
    samples = [w.sense() for _ in range(4000)]
    dp = np.array([s.p - truth.p for s in samples])
    dw = np.array([s.omega - truth.omega for s in samples])
    db = np.array([s.beta_dot - truth.beta_dot for s in samples])
    assert np.std(dp) == pytest.approx(w.noise['position'], rel=0.05)
    assert np.std(dw) == pytest.approx(w.noise['angular_velocity'], rel=0.05)
    assert np.std(db) == pytest.approx(w.noise['joint_rate'], rel=0.05)
    assert abs(np.mean(dp)) < 4.0 * w.noise['position'] / math.sqrt(dp.size)


def test_feedback_delays_per_stream_and_ros_equivalence(params):
    """Helper == one DelayLine per subscription fed the published undelayed samples."""
    w = SimWorld(params, seed=2)
    start(w)
    w.apply(SubplaneCommand(1, 20.0, np.array([0.01, 0.2, 0.0])),
            SubplaneCommand(2, 20.0, np.array([0.0, -0.2, 0.01])))
    helper = w.make_delays()
    subs = {name: DelayLine(w.delays[name]) for name in STREAMS}
    published = {}
    for _ in range(40):
        t = w.t
        s = w.sense()
        published[round(t, 9)] = s
        helper.push(s)
        for line in subs.values():
            line.push(s.t, s)
        m = helper.get(t)
        ros = {name: line.get(t) for name, line in subs.items()}
        if m is None:
            assert t < 0.02 - 1e-9
        else:
            assert ros['position'][1].p is m.p and ros['velocity'][1].v is m.v
            assert ros['attitude'][1].q is m.q and ros['joint_rate'][1].beta_dot is m.beta_dot
            np.testing.assert_array_equal(m.p, published[round(t - 0.02, 9)].p)
            np.testing.assert_array_equal(m.q, published[round(t - 0.01, 9)].q)
            np.testing.assert_array_equal(m.omega, published[round(t - 0.01, 9)].omega)
            np.testing.assert_array_equal(m.beta, published[round(t - 0.01, 9)].beta)
        w.advance(w.control_period)


def test_prime_holds_initial_sample():
    d = FeedbackDelays(dict.fromkeys(STREAMS, 0.02))
    s0 = BodyState(p=np.array([1.0, 2.0, 3.0]))
    d.prime(s0)
    assert d.get(0.0).p is s0.p


def test_quaternion_conversions_against_scipy():
    from scipy.spatial.transform import Rotation

    from paduav_control.core.so3 import matrix_flat_to_quat, quat_to_matrix_flat
    for i in range(100):
        r = Rotation.random(random_state=i)
        q = r.as_quat()
        q = q if q[3] >= 0.0 else -q
        np.testing.assert_allclose(matrix_flat_to_quat(r.as_matrix().reshape(9).tolist()), q,
                                   atol=1e-12)
        np.testing.assert_allclose(np.reshape(quat_to_matrix_flat(tuple(q)), (3, 3)),
                                   r.as_matrix(), atol=1e-12)
