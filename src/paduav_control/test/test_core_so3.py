"""SO(3) toolkit invariants: exp/log round trips, dexp, quaternions, Euler ZYX."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from paduav_control.core import so3

RNG = np.random.default_rng(1234)


def random_rotations(n, rng=RNG):
    return Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()


def test_hat_vee():
    w = np.array([0.3, -1.2, 2.0])
    v = np.array([-0.7, 0.1, 0.5])
    assert np.allclose(so3.hat(w) @ v, np.cross(w, v))
    assert np.allclose(so3.vee(so3.hat(w)), w)


def test_axes_and_pitch_sign():
    assert np.allclose(so3.Ry(math.pi / 2) @ [1, 0, 0], [0, 0, -1])
    assert np.allclose(so3.Rz(math.pi / 2) @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(so3.Rx(math.pi / 2) @ [0, 1, 0], [0, 0, 1])
    for a in (0.3, -2.0):
        assert np.allclose(so3.Ry(a), so3.exp_so3([0, a, 0]))
        assert np.allclose(so3.Rz(a), so3.exp_so3([0, 0, a]))
        assert np.allclose(so3.Rx(a), so3.exp_so3([a, 0, 0]))


def test_exp_matches_scipy_and_is_rotation():
    for xi in RNG.normal(size=(500, 3)) * 2.0:
        R = so3.exp_so3(xi)
        assert np.allclose(R, Rotation.from_rotvec(xi).as_matrix(), atol=1e-12)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize('scale', [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2, 1.0, 3.0])
def test_log_exp_round_trip_small_and_regular(scale):
    for u in RNG.normal(size=(200, 3)):
        u = u / np.linalg.norm(u)
        xi = scale * u
        assert np.allclose(so3.log_so3(so3.exp_so3(xi)), xi, atol=1e-12, rtol=1e-9)


@pytest.mark.parametrize('eps', [0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3, 0.05, 0.2])
def test_log_near_pi(eps):
    for u in RNG.normal(size=(200, 3)):
        u = u / np.linalg.norm(u)
        xi = (math.pi - eps) * u
        R = so3.exp_so3(xi)
        out = so3.log_so3(R)
        assert np.linalg.norm(out) <= math.pi + 1e-12
        assert np.allclose(so3.exp_so3(out), R, atol=1e-12)
        if eps > 1e-7:     # off the antipodal ambiguity the representative is unique
            assert np.allclose(out, xi, atol=1e-9)


def test_log_round_trip_random_rotations():
    for R in random_rotations(2000):
        xi = so3.log_so3(R)
        assert np.linalg.norm(xi) <= math.pi + 1e-12
        assert np.allclose(so3.exp_so3(xi), R, atol=1e-12)
        assert so3.geodesic_error(R, so3.exp_so3(xi)) < 1e-7


def test_dexp_against_finite_differences():
    h = 1e-6
    for xi in np.vstack([RNG.normal(size=(50, 3)), 1e-5 * RNG.normal(size=(5, 3)),
                         (math.pi - 1e-3) * np.eye(3)]):
        J = so3.dexp(xi)
        R = so3.exp_so3(xi)
        for k in range(3):
            d = np.zeros(3)
            d[k] = h
            Rdot = (so3.exp_so3(xi + d) - so3.exp_so3(xi - d)) / (2 * h)
            # right trivialisation: d/dt exp(xi) = exp(xi) hat(dexp(xi) xi_dot)
            assert np.allclose(so3.vee(R.T @ Rdot), J[:, k], atol=1e-7)


def test_dexp_inv_times_dexp_is_identity():
    for xi in np.vstack([RNG.normal(size=(200, 3)) * 1.8, 1e-6 * RNG.normal(size=(5, 3)),
                         [[0, 0, 0]], [[0, 0, math.pi + 0.1]]]):
        assert np.allclose(so3.dexp_inv(xi) @ so3.dexp(xi), np.eye(3), atol=1e-10)
        # J_a(xi) xi = xi and J_a(xi)^T xi = xi (used by the Lyapunov argument)
        assert np.allclose(so3.dexp_inv(xi) @ xi, xi)
        assert np.allclose(so3.dexp_inv(xi).T @ xi, xi)


def test_quaternion_round_trip_sign_and_scipy():
    Rs = random_rotations(2000)
    qs = Rotation.from_matrix(Rs).as_quat()   # scipy order (x, y, z, w)
    for R, q in zip(Rs, qs):
        assert np.allclose(so3.quat_to_matrix(q), R, atol=1e-12)
        assert np.allclose(so3.quat_to_matrix(-q), R, atol=1e-12)
        q2 = so3.matrix_to_quat(R)
        assert q2[3] >= 0.0
        assert np.allclose(q2, q if q[3] >= 0 else -q, atol=1e-12)
        assert np.allclose(so3.quat_to_matrix(q2), R, atol=1e-12)
    assert np.allclose(so3.matrix_to_quat(np.eye(3)), [0, 0, 0, 1])
    # 180 deg rotations (w = 0) keep a unit norm
    for R in (so3.Rx(math.pi), so3.Ry(math.pi), so3.Rz(math.pi)):
        q = so3.matrix_to_quat(R)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert np.allclose(so3.quat_to_matrix(q), R, atol=1e-12)


@settings(max_examples=300, deadline=None, database=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi / 2, math.pi / 2),
       st.floats(-math.pi, math.pi))
def test_euler_zyx_round_trip(phi, theta, psi):
    R = so3.euler_zyx_to_matrix(phi, theta, psi)
    ref = Rotation.from_euler('ZYX', [psi, theta, phi]).as_matrix()
    assert np.allclose(R, ref, atol=1e-12)
    assert np.allclose(so3.euler_zyx_to_matrix(*so3.matrix_to_euler_zyx(R)), R, atol=1e-7)


def test_geodesic_error_and_wrap():
    assert so3.geodesic_error(np.eye(3), so3.Rz(0.7)) == pytest.approx(0.7)
    assert so3.geodesic_error(so3.Rx(0.2), so3.Rx(0.2) @ so3.Ry(math.pi)) == \
        pytest.approx(math.pi)
    for a in np.linspace(-20, 20, 101):
        w = so3.wrap_pi(a)
        assert -math.pi <= w < math.pi
        assert math.cos(w) == pytest.approx(math.cos(a))
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)


def test_euler_gimbal_lock_round_trip():
    for psi in (-2.0, 0.0, 1.0):
        for phi in (-0.5, 0.0, 0.7):
            for theta in (math.pi / 2, -math.pi / 2):
                R = so3.euler_zyx_to_matrix(phi, theta, psi)
                phi2, theta2, psi2 = so3.matrix_to_euler_zyx(R)
                assert theta2 == pytest.approx(theta)
                assert np.allclose(so3.euler_zyx_to_matrix(phi2, theta2, psi2), R, atol=1e-9)
