"""Flat-output reference generators: analytic derivatives against finite differences."""

import math

import numpy as np
import pytest

from paduav_control.core import reference as rg


def fd(f, t, h=1e-5):
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2.0 * h)


@pytest.mark.parametrize('t', [0.3, 1.0, 2.5, 3.9, 4.0 + 1e-3, 7.7, 12.0])
def test_circle_derivatives(t):
    c = rg.Circle([0.5, -1.0, 2.0], 1.5, 10.0, t0=0.2, spinup=4.0)
    p, v, a, j = c(t)
    np.testing.assert_allclose(fd(lambda s: c(s)[0], t), v, atol=1e-6)
    np.testing.assert_allclose(fd(lambda s: c(s)[1], t), a, atol=1e-6)
    np.testing.assert_allclose(fd(lambda s: c(s)[2], t), j, atol=1e-5)
    assert np.linalg.norm(p[:2] - [0.5, -1.0]) == pytest.approx(1.5)
    assert p[2] == 2.0


def test_circle_starts_at_rest_then_full_speed():
    c = rg.Circle([0.0, 0.0, 1.0], 1.0, 20.0, spinup=4.0)
    p, v, a, j = c(0.0)
    np.testing.assert_allclose(p, [1.0, 0.0, 1.0])
    np.testing.assert_allclose(np.concatenate([v, a, j]), 0.0)
    _, v, a, _ = c(10.0)
    assert np.linalg.norm(v) == pytest.approx(2.0 * math.pi / 20.0)
    assert np.linalg.norm(a) == pytest.approx((2.0 * math.pi / 20.0) ** 2)


@pytest.mark.parametrize('t', [2.5, 5.0, 6.0, 9.9])
def test_pitch_ramp_derivatives_and_ends(t):
    r = rg.AngleRamp(0.0, math.pi / 2.0, 2.0, 8.0)
    th, thd, thdd = r(t)
    assert fd(lambda s: r(s)[0], t) == pytest.approx(thd, abs=1e-7)
    assert fd(lambda s: r(s)[1], t) == pytest.approx(thdd, abs=1e-6)
    assert r(0.0) == (0.0, 0.0, 0.0)
    assert r(10.0) == (math.pi / 2.0, 0.0, 0.0)
    assert r(6.0)[0] == pytest.approx(math.pi / 4.0)


def test_from_config_and_hold():
    traj = rg.from_config({
        'position': {'type': 'circle', 'center': [0, 0, 1], 'radius': 1.0, 'period': 20.0},
        'pitch': {'type': 'ramp', 'start': 0.0, 'end': 1.0, 't0': 0.0, 'duration': 2.0},
        'yaw': {'type': 'constant', 'value': 0.3}})
    ref = traj.sample(1.0)
    assert ref.t == 1.0 and ref.psi == 0.3 and ref.theta == pytest.approx(0.5)
    h = rg.hold([1.0, 2.0, 3.0], theta=0.2).sample(5.0)
    np.testing.assert_array_equal(h.p, [1.0, 2.0, 3.0])
    assert h.theta == 0.2 and not np.any(h.v) and not np.any(h.j)
    with pytest.raises(ValueError):
        rg.from_config({'position': {'type': 'square'}})
