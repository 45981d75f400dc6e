"""The compiled physics kernel (``paduav_sim._physics``) against the Python reference.

The kernel is the same arithmetic as :meth:`PaduavDynamics.accel` and :func:`rkmk4_step` in the
same order, built without FMA contraction or fast-math, so every check here is bit for bit
(``==`` on floats), not a tolerance: on random states, with and without disturbance, with the
rotor lag, over a whole closed-loop case, and through :class:`SimWorld` with both backends.
"""

import array
import copy
import math
import random

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core.params import load_params
from paduav_control.core.types import BodyState, SubplaneCommand
from paduav_sim import _physics
from paduav_sim.dynamics import PaduavDynamics
from paduav_sim.integrator import expm_so3, rkmk4_step
from paduav_sim.world import SimWorld

PARAMS = load_params()
DYN = PaduavDynamics.from_vehicle(PARAMS.vehicle)
K = DYN.kernel_constants()
# the hinge model active: a narrow range (the random states are often beyond it), friction
DYN_H = PaduavDynamics.from_vehicle(PARAMS.vehicle, hinge={
    'range': [-0.8, 0.5], 'stop_stiffness': 40.0, 'stop_damping': 1.5,
    'friction_viscous': 0.05, 'friction_coulomb': 0.2, 'friction_smoothing': 0.05})
K_H = DYN_H.kernel_constants()

finite = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)


def _d(values):
    return array.array('d', values)


def _dist(fd, nd):
    flags = (0 if fd is None else 1) | (0 if nd is None else 2)
    return _d(tuple(fd or (0.0, 0.0, 0.0)) + tuple(nd or (0.0, 0.0, 0.0))), flags


def _random_case(rng, with_dist):
    R = expm_so3(*(rng.uniform(-3.2, 3.2) for _ in range(3)))
    beta = [rng.uniform(-3.2, 3.2) for _ in range(2)]
    zeta = [rng.uniform(-6.0, 6.0) for _ in range(8)]
    act = [rng.uniform(0.0, 25.0), rng.uniform(0.0, 25.0)] + \
        [rng.uniform(-1.0, 1.0) for _ in range(6)]
    fd = tuple(rng.uniform(-3.0, 3.0) for _ in range(3)) if with_dist & 1 else None
    nd = tuple(rng.uniform(-1.0, 1.0) for _ in range(3)) if with_dist & 2 else None
    p = [rng.uniform(-5.0, 5.0) for _ in range(3)]
    return p, R, beta, zeta, act, fd, nd


def _u(act, fd, nd):
    return (act[0], act[1], act[2:5], act[5:8], fd, nd)


def test_constants_layout():
    assert len(K) == _physics.N_CONSTANTS == 40
    assert K[0] == DYN.m_total
    assert K[4] == DYN.g


@pytest.mark.parametrize('with_dist', [0, 1, 2, 3])
@pytest.mark.parametrize('dyn, consts', [(DYN, K), (DYN_H, K_H)], ids=['free', 'hinge'])
def test_accel_and_step_bit_identical_on_random_states(with_dist, dyn, consts):
    rng = random.Random(100 + with_dist)
    for _ in range(500):
        p, R, beta, zeta, act, fd, nd = _random_case(rng, with_dist)
        dist, flags = _dist(fd, nd)
        ref = dyn.accel(R, beta, zeta, _u(act, fd, nd))
        got = _physics.accel(consts, _d(R), _d(beta), _d(zeta), _d(act), dist, flags)
        assert got == ref
        x = _d(p + R + beta + zeta)
        a = _d(act)
        _physics.advance(consts, x, a, _d(act), dist, flags, 1.0, 1e-3, 1)
        pr, Rr, br, zr = rkmk4_step(dyn.accel, p, R, beta, zeta, _u(act, fd, nd), 1e-3)
        assert x.tolist() == pr + Rr + br + zr


def test_hinge_model_changes_the_dynamics_only_beyond_the_range_or_with_friction():
    rng = random.Random(5)
    inside = beyond = 0
    dyn = PaduavDynamics.from_vehicle(PARAMS.vehicle, hinge=dict(PARAMS.raw['hinge']))
    for _ in range(300):
        p, R, beta, zeta, act, fd, nd = _random_case(rng, 0)
        a, b = DYN.accel(R, beta, zeta, _u(act, fd, nd)), dyn.accel(R, beta, zeta,
                                                                    _u(act, fd, nd))
        lo, hi = PARAMS.raw['hinge']['range']
        if all(lo <= x <= hi for x in beta):
            inside += 1
            assert a == b      # the default file's hinge (no friction): same bits in range
        else:
            beyond += 1
    assert inside > 100 and beyond > 20


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=2, max_size=2),
       st.lists(finite, min_size=8, max_size=8), st.lists(finite, min_size=8, max_size=8))
def test_accel_bit_identical_hypothesis(theta, beta, zeta, act):
    """Also at edge values hypothesis likes (0, -0.0, near-singular angles)."""
    R = expm_so3(*theta)
    ref = DYN.accel(R, beta, zeta, _u(act, None, None))
    got = _physics.accel(K, _d(R), _d(beta), _d(zeta), _d(act), _d([0.0] * 6), 0)
    got, ref = np.array(got), np.array(ref)
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(ref))   # -0.0 stays -0.0


def test_many_steps_with_rotor_lag_match_the_reference_loop():
    rng = random.Random(7)
    p, R, beta, zeta, act, fd, nd = _random_case(rng, 3)
    cmd = [rng.uniform(5.0, 15.0), rng.uniform(5.0, 15.0)] + \
        [rng.uniform(-0.3, 0.3) for _ in range(6)]
    alpha = 1.0 - math.exp(-1e-3 / 0.02)
    dist, flags = _dist(fd, nd)
    x = _d(p + R + beta + zeta)
    a = _d(act)
    _physics.advance(K, x, a, _d(cmd), dist, flags, alpha, 1e-3, 200)
    for _ in range(200):
        act = [v + alpha * (c - v) for v, c in zip(act, cmd)]
        p, R, beta, zeta = rkmk4_step(DYN.accel, p, R, beta, zeta, _u(act, fd, nd), 1e-3)
    assert x.tolist() == p + R + beta + zeta
    assert a.tolist() == act


def test_bad_buffers_are_clear_errors():
    x = _d([0.0] * 22)
    a = _d([0.0] * 8)
    with pytest.raises(ValueError, match='state'):
        _physics.advance(K, _d([0.0] * 21), a, a, _d([0.0] * 6), 0, 1.0, 1e-3, 1)
    with pytest.raises(ValueError, match='consts'):
        _physics.advance(_d([0.0] * 39), x, a, a, _d([0.0] * 6), 0, 1.0, 1e-3, 1)
    with pytest.raises(BufferError):   # read-only state
        _physics.advance(K, bytes(22 * 8), a, a, _d([0.0] * 6), 0, 1.0, 1e-3, 1)
    with pytest.raises(ValueError):
        _physics.advance(K, array.array('f', [0.0] * 22), a, a, _d([0.0] * 6), 0, 1.0, 1e-3, 1)
    assert x.tolist() == [0.0] * 22  # nothing written on error


def _world(backend, **sections):
    params = load_params()
    raw = params.raw
    raw.setdefault('sim', {})['physics_backend'] = backend
    events = sections.pop('events', ())
    for name, values in sections.items():
        raw.setdefault(name, {}).update(values)
    return SimWorld(params, seed=3, events=events)


def test_world_backends_agree_with_lag_and_resampled_disturbance():
    extra = {'sim': {'rotor_time_constant': 0.015},
             'disturbance': {'force': [0.2, -0.1, 0.0], 'force_std': 0.3, 'torque_std': 0.02,
                             'resample_period': 0.0123}}
    worlds = [_world(b, **extra) for b in ('python', 'compiled')]
    assert [w.physics_backend for w in worlds] == ['python', 'compiled']
    start = BodyState(p=np.array([0.1, 0.2, 1.0]), v=np.array([0.3, 0.0, -0.1]),
                      q=np.array([0.1, 0.2, 0.0, 0.97468]) / np.linalg.norm([0.1, 0.2, 0.0,
                                                                              0.97468]),
                      omega=np.array([0.2, -0.4, 0.1]), beta=np.array([0.3, -0.2]),
                      beta_dot=np.array([0.5, 0.1]), t=0.0)
    for w in worlds:
        w.reset(start)
    for k in range(60):
        c1 = SubplaneCommand(thrust=9.0 + 0.05 * k, torque=np.array([0.01, 0.02, -0.01]))
        c2 = SubplaneCommand(thrust=8.5, torque=np.array([-0.01, 0.0, 0.02]))
        for w in worlds:
            w.apply(c1, c2)
            w.advance(0.005 if k % 3 else 0.007)
    a, b = (w.true_state() for w in worlds)
    for field in ('p', 'v', 'q', 'omega', 'beta', 'beta_dot'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.t == b.t
    for x, y in zip(worlds[0].applied, worlds[1].applied):
        assert np.array_equal(x, y)
    assert worlds[0]._dist_force == worlds[1]._dist_force


def test_world_backends_agree_with_hinge_stops_friction_gusts_and_thrust_loss():
    """The plant's hinge model and the scenario events, through both backends, same bits."""
    extra = {'hinge': {'range': [-0.3, 0.2], 'stop_stiffness': 30.0, 'stop_damping': 1.0,
                       'friction_viscous': 0.03, 'friction_coulomb': 0.1,
                       'friction_smoothing': 0.05},
             'events': [{'type': 'gust', 'shape': 'one_cosine', 't0': 0.05, 'duration': 0.1,
                         'force': [3.0, -2.0, 1.0], 'torque': [0.1, 0.0, -0.1]},
                        {'type': 'gust', 'shape': 'step', 't0': 0.12, 'duration': 0.05,
                         'force': [0.0, 1.0, 0.0], 'torque': [0.0, 0.0, 0.0]},
                        {'type': 'thrust_loss', 't0': 0.1, 'subplane': 2, 'factor': 0.6,
                         'duration': None}]}
    worlds = [_world(b, **copy.deepcopy(extra)) for b in ('python', 'compiled')]
    start = BodyState(p=np.array([0.0, 0.0, 1.0]), omega=np.array([0.0, 0.3, 0.0]),
                      beta=np.array([0.15, -0.25]), beta_dot=np.array([2.0, -2.0]), t=0.0)
    for w in worlds:
        w.reset(start)
    for k in range(40):
        c1 = SubplaneCommand(thrust=9.0, torque=np.array([0.01, 0.2, -0.01]))
        c2 = SubplaneCommand(thrust=9.5, torque=np.array([-0.01, -0.2, 0.02]))
        for w in worlds:
            w.apply(c1, c2)
            w.advance(0.005)
    a, b = (w.true_state() for w in worlds)
    for field in ('p', 'v', 'q', 'omega', 'beta', 'beta_dot'):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.beta[0] < 0.2 + 0.1 and a.beta[1] > -0.3 - 0.1   # the stops held the joints
    assert worlds[0]._eff[1] == pytest.approx(0.6 * 9.5)


def test_backend_choice_is_validated():
    with pytest.raises(ValueError, match='physics_backend'):
        _world('fortran')
    assert _world('auto').physics_backend == 'compiled'   # built in this workspace


def test_without_the_kernel_auto_warns_and_compiled_is_a_clear_error(monkeypatch):
    import paduav_sim.world as world_mod
    monkeypatch.setattr(world_mod, '_physics', None)
    with pytest.warns(RuntimeWarning, match='pure-Python physics'):
        assert _world('auto').physics_backend == 'python'
    with pytest.raises(RuntimeError, match='not built'):
        _world('compiled')
    assert _world('python').physics_backend == 'python'


def test_kernel_is_the_installed_extension():
    """The workspace build compiled it (a missing compiler must fail here, not fall back)."""
    assert _physics.__file__.endswith('.so')


@pytest.mark.parametrize('period', [math.inf, math.nan])
def test_a_never_due_resampling_behaves_as_the_reference(period):
    """A resample period of Inf (or NaN) never resamples, in both backends, and never hangs."""
    extra = {'disturbance': {'force_std': 0.3, 'resample_period': period}}
    worlds = [_world(b, **extra) for b in ('python', 'compiled')]
    for w in worlds:
        w.apply(SubplaneCommand(thrust=9.0), SubplaneCommand(thrust=9.0))
        w.advance(0.05)
    a, b = (w.true_state() for w in worlds)
    assert np.array_equal(a.p, b.p) and np.array_equal(a.q, b.q)
    assert worlds[0]._dist_force == worlds[1]._dist_force
