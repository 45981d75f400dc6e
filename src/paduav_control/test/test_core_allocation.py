"""Position-control allocation: singularity-free (Theorem 1) and the ZYX baseline."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core import so3
from paduav_control.core.allocation import (
    _singularity_free,
    allocate_singularity_free,
    BaselineAllocator,
    FlatnessAllocator,
)
from paduav_control.core.types import FlatReference

M, G = 3.753, 9.81
EPS = 0.1


def check_round_trip(F, theta, psi, z3_prev=(0.0, 1.0), max_step=None):
    R0d, F0, z3, phibar, lag, zero = _singularity_free(tuple(F), theta, psi, z3_prev, EPS,
                                                       max_step)
    R = np.array(R0d).reshape(3, 3)
    F0 = np.array(F0)
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(F0))
    # R_0,d is a rotation
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert F0[1] == 0.0
    # round trip R_0,d F0 = F_nograv (exact except below force_eps, where the error < |f|)
    fn = np.linalg.norm(F)
    tol = 1e-9 * (1.0 + fn) if fn >= EPS else fn + 1e-12
    assert np.linalg.norm(R @ F0 - F) <= tol
    # R_l^T R_0,d is a rotation about an axis in the body x-z plane (the axis z1)
    Rl = so3.Rz(psi) @ so3.Ry(theta)
    xi = so3.log_so3(Rl.T @ R)
    assert abs(xi[1]) <= 1e-9
    z1 = np.array([z3[1], 0.0, -z3[0]])
    assert np.linalg.norm(np.cross(xi, z1)) <= 1e-9
    if max_step is None:       # paper's z3 = p/|p|: f . z3 = |p| >= 0
        assert abs(phibar) <= math.pi / 2 + 1e-12
    return R, F0, z3


def test_round_trip_vectorised_1e4_random_attitudes_and_forces():
    rng = np.random.default_rng(7)
    n = 12000
    theta = rng.uniform(-math.pi, math.pi, n)
    # a quarter of the samples within 1e-6 rad of +-pi/2
    k = n // 4
    theta[:k] = np.sign(rng.uniform(-1, 1, k)) * math.pi / 2 + rng.uniform(-1e-6, 1e-6, k)
    psi = rng.uniform(-math.pi, math.pi, n)
    F = rng.normal(size=(n, 3)) * rng.choice([1e-3, 1.0, 40.0, 200.0], size=(n, 1))
    F[: n // 8] += np.array([0.0, 0.0, M * G])   # hover-like forces
    for i in range(n):
        check_round_trip(F[i], theta[i], psi[i])


@settings(max_examples=10000, deadline=None, database=None)  # >= 1e4 (issue 3)
@given(theta=st.one_of(st.floats(-4.0, 4.0),
                       st.floats(math.pi / 2 - 1e-6, math.pi / 2 + 1e-6),
                       st.floats(-math.pi / 2 - 1e-6, -math.pi / 2 + 1e-6)),
       psi=st.floats(-math.pi, math.pi),
       F=st.lists(st.floats(-200.0, 200.0), min_size=3, max_size=3),
       zp=st.floats(-math.pi, math.pi))
def test_round_trip_hypothesis(theta, psi, F, zp):
    check_round_trip(F, theta, psi, (math.sin(zp), math.cos(zp)))


def test_regular_case_phibar_zero_when_force_in_plane():
    for theta in (0.0, 0.4, math.pi / 2, 2.5):
        Rl = so3.Rz(0.3) @ so3.Ry(theta)
        f_local = np.array([3.0, 0.0, -7.0])
        out = allocate_singularity_free(Rl @ f_local, theta, 0.3)
        assert out['phibar'] == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(out['R_0d'], Rl, atol=1e-12)
        assert np.allclose(out['F0'], f_local, atol=1e-12)
        assert np.allclose(out['z3'], f_local / np.linalg.norm(f_local))
        # z3 x z1 = e2 (R_z = [z1, e2, z3] is right handed)
        assert np.allclose(np.cross(out['z3'], out['z1']), [0, 1, 0])


def test_vertical_configuration_hover():
    out = allocate_singularity_free([0.0, 0.0, M * G], math.pi / 2, 0.0)
    assert np.allclose(out['F0'], [-M * G, 0.0, 0.0], atol=1e-12)
    assert np.allclose(out['R_0d'], so3.Ry(math.pi / 2), atol=1e-12)


def _y_sweep(n, theta, psi, Rl, max_step):
    zp = (math.sin(0.3), math.cos(0.3))
    prev = None
    worst_R = worst_F = 0.0
    # the local force sweeps through the pure +y direction: (s, 10, 0) with s from 1 to -1,
    # then stays at s = -1 for 200 steps
    for s in np.concatenate([np.linspace(1.0, -1.0, n), -np.ones(200)]):
        F = Rl @ np.array([s, 10.0, 0.0])
        R, F0, z3 = check_round_trip(F, theta, psi, zp, max_step)
        zp = z3
        if prev is not None:
            worst_R = max(worst_R, so3.geodesic_error(prev[0], R))
            worst_F = max(worst_F, np.linalg.norm(prev[1] - F0))
        prev = (R, F0)
    return worst_R, worst_F, zp


def test_degenerate_force_along_local_y_is_continuous_and_finite():
    theta, psi = 0.7, -0.4
    Rl = so3.Rz(psi) @ so3.Ry(theta)
    max_step = 20.0 * 0.002           # z3_rate_max * dt
    for n in (401, 4001):
        worst_R, worst_F, z3 = _y_sweep(n, theta, psi, Rl, max_step)
        # bounded change per step: the z3 rate limit plus the (smooth) phibar change
        assert worst_R < max_step + 0.02
        assert worst_F < 10.0 * (max_step + 0.02)
        # after the crossing z3 has caught up with the projection direction (-x)
        assert np.allclose(z3, (-1.0, 0.0), atol=1e-9)
    # without memory (the paper's map) the crossing is a jump of about pi/2 in R_0,d
    R0, _, _ = check_round_trip(Rl @ np.array([1e-6, 10.0, 0.0]), theta, psi)
    R1, _, _ = check_round_trip(Rl @ np.array([-1e-6, 10.0, 0.0]), theta, psi)
    assert so3.geodesic_error(R0, R1) > 1.0
    # exactly along y: the previous z3 is held, rotation by -pi/2 about z1
    R0d, F0, z3, phibar, lag, zero = _singularity_free(
        tuple(Rl @ np.array([0.0, 10.0, 0.0])), theta, psi, (0.6, 0.8), EPS, max_step)
    assert z3 == pytest.approx((0.6, 0.8))
    assert phibar == pytest.approx(-math.pi / 2)
    assert np.allclose(F0, [6.0, 0.0, 8.0])


def test_zero_force_gives_zero_thrust_and_R_l():
    for theta in (0.0, 1.0, math.pi / 2):
        out = allocate_singularity_free([0.0, 0.0, 0.0], theta, 0.2, z3_prev=[0.6, 0, 0.8])
        assert np.allclose(out['F0'], 0.0)
        assert np.allclose(out['R_0d'], so3.Rz(0.2) @ so3.Ry(theta))
        assert out['zero_force']
    # continuous as the force shrinks to zero from an arbitrary direction
    d = np.array([0.3, -0.8, 0.5])
    prev = None
    for s in np.geomspace(1.0, 1e-12, 2000):
        out = allocate_singularity_free(s * d, 0.5, 0.0, z3_prev=[0, 0, 1])
        if prev is not None:
            assert so3.geodesic_error(prev, out['R_0d']) < 0.05
        prev = out['R_0d']
    assert so3.geodesic_error(prev, so3.Ry(0.5)) < 1e-9


def hover_sweep(alloc, thetas, dt=0.002):
    mem = alloc.initial_memory()
    Rs = []
    for th in thetas:
        sp, mem = alloc.update(np.zeros(3), FlatReference(theta=th), mem, dt)
        Rs.append(so3.quat_to_matrix(sp.q_d))
    return Rs


def test_pitch_sweep_singularity_free_continuous_baseline_jumps():
    thetas = np.linspace(0.0, 3.0, 3001)         # through pi/2 and beyond, dtheta = 1e-3
    sf = hover_sweep(FlatnessAllocator(M, G), thetas)
    steps = [so3.geodesic_error(a, b) for a, b in zip(sf[:-1], sf[1:])]
    assert max(steps) < 2e-3                      # bounded change per step
    bl = hover_sweep(BaselineAllocator(M, G), thetas)
    steps_bl = [so3.geodesic_error(a, b) for a, b in zip(bl[:-1], bl[1:])]
    # the baseline flips its roll by pi where the force crosses the local x axis
    k = int(np.argmax(steps_bl))
    assert steps_bl[k] > 3.0
    assert abs(thetas[k] - math.pi / 2) < 2e-3


def test_baseline_blows_up_near_vertical_under_small_lateral_force():
    """Near pitch pi/2 a tiny lateral force swings the baseline's roll by ~pi/2."""
    th = math.pi / 2 - 1e-4
    for alloc, expect_large in ((BaselineAllocator(M, G), True),
                                (FlatnessAllocator(M, G), False)):
        mem = alloc.initial_memory()
        Rs = []
        for fy in (-0.01, 0.0, 0.01):     # 0.01 N of lateral force error
            sp, mem = alloc.update(np.array([0.0, fy, 0.0]), FlatReference(theta=th), mem,
                                   0.002)
            Rs.append(so3.quat_to_matrix(sp.q_d))
        change = so3.geodesic_error(Rs[0], Rs[2])
        if expect_large:
            assert change > 1.0
        else:
            assert change < 1e-2


def test_filtered_feed_forward_matches_analytic_rate():
    alloc = FlatnessAllocator(M, G)
    mem = alloc.initial_memory()
    dt, rate = 0.002, 0.8
    for k in range(400):
        th = rate * k * dt
        sp, mem = alloc.update(np.zeros(3), FlatReference(theta=th, psi=0.0), mem, dt)
    # hover force: R_0,d = Ry(theta) -> omega_d = (0, theta_dot, 0), omega_dot_d = 0
    assert np.allclose(sp.omega_d, [0.0, rate, 0.0], atol=1e-6)
    assert np.allclose(sp.omega_dot_d, 0.0, atol=1e-4)
    # yaw-pitch: omega_d = Ry(theta)^T (0, 0, psi_dot) + (0, theta_dot, 0)
    mem = alloc.initial_memory()
    for k in range(600):
        t = k * dt
        sp, mem = alloc.update(np.zeros(3), FlatReference(theta=0.5 + 0.3 * t, psi=0.6 * t),
                               mem, dt)
    th = 0.5 + 0.3 * t
    expect = so3.Ry(th).T @ [0, 0, 0.6] + [0, 0.3, 0]
    # first-order lag of tau = 0.02 s on a slowly rotating vector: small error
    assert np.allclose(sp.omega_d, expect, atol=5e-3)


def test_feed_forward_is_norm_clipped_and_first_call_zero():
    alloc = FlatnessAllocator(M, G, omega_d_max=5.0, omega_dot_d_max=50.0)
    mem = alloc.initial_memory()
    sp, mem = alloc.update(np.zeros(3), FlatReference(theta=0.0), mem, 0.002)
    assert np.allclose(sp.omega_d, 0.0)
    sp, mem = alloc.update(np.zeros(3), FlatReference(theta=1.0), mem, 0.002)   # a step
    assert np.linalg.norm(sp.omega_d) <= 5.0 + 1e-9
    assert np.linalg.norm(sp.omega_dot_d) <= 50.0 + 1e-9
