"""Hybrid attitude controller: closed loop on a rigid body (RK4), 180 deg, hysteresis."""

import math

import numpy as np
import pytest

from paduav_control.core import so3
from paduav_control.core.attitude import (
    AttitudeMemory,
    hybrid_representative,
    HybridAttitudeController,
    residual_inertia,
)
from paduav_control.core.params import VehicleParams
from paduav_control.core.types import AttitudeSetpoint

M_RES = residual_inertia(VehicleParams())


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def rigid_body_rhs(x, tau, M, Minv):
    q, w = x[:4], x[4:]
    qdot = 0.5 * qmul(q, np.array([w[0], w[1], w[2], 0.0]))
    wdot = Minv @ (tau - np.cross(w, M @ w))
    return np.concatenate([qdot, wdot])


def simulate(ctrl, q0, w0, Rd_of_t, omega_d, T=10.0, dt=0.002, flip_every=0):
    """RK4 of M w_dot + w x M w = tau with a zero-order-hold controller."""
    M = M_RES
    Minv = np.linalg.inv(M)
    x = np.concatenate([q0, w0])
    mem = ctrl.initial_memory()
    errs, Vs, jumps = [], [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        Rd = Rd_of_t(t)
        sp = AttitudeSetpoint(q_d=so3.matrix_to_quat(Rd), omega_d=omega_d,
                              omega_dot_d=np.zeros(3))
        q_meas = -x[:4] if flip_every and (k // flip_every) % 2 else x[:4]
        tau, mem = ctrl.update(q_meas, x[4:], sp, mem)
        xi = np.array(mem.xi)
        oe = np.array(mem.omega_e)
        Vs.append(0.5 * ctrl.k_xi[0] * xi @ xi + 0.5 * oe @ oe)
        errs.append(so3.geodesic_error(so3.quat_to_matrix(x[:4]), Rd))
        jumps.append(mem.jumped)
        k1 = rigid_body_rhs(x, tau, M, Minv)
        k2 = rigid_body_rhs(x + 0.5 * dt * k1, tau, M, Minv)
        k3 = rigid_body_rhs(x + 0.5 * dt * k2, tau, M, Minv)
        k4 = rigid_body_rhs(x + dt * k3, tau, M, Minv)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[:4] /= np.linalg.norm(x[:4])
    return np.array(errs), np.array(Vs), np.array(jumps), mem


def test_residual_inertia():
    v = VehicleParams()
    md2 = v.mass_subplane * v.arm_length ** 2
    expect = np.diag([v.inertia_body[0] + 2 * v.inertia_subplane[0],
                      v.inertia_body[1] + 2 * md2,
                      v.inertia_body[2] + 2 * v.inertia_subplane[2] + 2 * md2])
    assert np.allclose(M_RES, expect)


def test_quaternion_sign_gives_same_torque():
    ctrl = HybridAttitudeController(M_RES, 2.0, 5.0, 0.1)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        qd = rng.normal(size=4)
        sp = AttitudeSetpoint(q_d=qd / np.linalg.norm(qd), omega_d=rng.normal(size=3),
                              omega_dot_d=rng.normal(size=3))
        w = rng.normal(size=3)
        t1, _ = ctrl.update(q, w, sp, None)
        t2, _ = ctrl.update(-q, w, sp, None)
        sp.q_d = -sp.q_d
        t3, _ = ctrl.update(q, w, sp, None)
        assert np.allclose(t1, t2) and np.allclose(t1, t3)


@pytest.mark.parametrize('seed', range(6))
def test_closed_loop_convergence_random_initial_attitudes(seed):
    rng = np.random.default_rng(seed)
    ctrl = HybridAttitudeController(M_RES, 16.0, 8.0, 0.1)
    q0 = rng.normal(size=4)
    q0 /= np.linalg.norm(q0)
    w0 = rng.normal(size=3)
    Rd0 = so3.exp_so3(rng.normal(size=3))
    wd = np.array([0.3, -0.2, 0.5])     # constant omega_d: R_d(t) = R_d0 exp(t hat(omega_d))
    errs, Vs, jumps, _ = simulate(ctrl, q0, w0, lambda t: Rd0 @ so3.exp_so3(t * wd), wd,
                                  T=6.0, flip_every=37 if seed % 2 else 0)
    assert errs[-1] < 1e-4
    # Lyapunov function non-increasing along flows (V_dot = -k_omega |omega_e|^2)
    dV = np.diff(Vs)
    flows = ~(jumps[1:] | jumps[:-1])
    assert np.all(dV[flows] <= 1e-6 * (1.0 + Vs[:-1][flows]))


@pytest.mark.parametrize('axis', [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
def test_180_degree_error_converges_without_unwinding(axis):
    axis = np.array(axis, float) / np.linalg.norm(axis)
    ctrl = HybridAttitudeController(M_RES, 2.0, 5.0, 0.1)   # Table 2 gains
    q0 = so3.matrix_to_quat(so3.exp_so3(math.pi * axis))     # exactly 180 deg from identity
    errs, Vs, jumps, mem = simulate(ctrl, q0, np.zeros(3), lambda t: np.eye(3), np.zeros(3),
                                    T=12.0, flip_every=50)
    assert errs[-1] < 0.01 * errs[0]      # slow Table 2 gains: time constant ~2.3 s
    # no unwinding: the error decreases monotonically (never grows past its initial value)
    assert np.all(np.diff(errs) <= 1e-9)
    assert not jumps.any()


def test_error_slightly_beyond_pi_takes_the_short_way():
    """Starting at 170 deg moving away: the hybrid state lets it pass pi+delta only once."""
    ctrl = HybridAttitudeController(M_RES, 2.0, 5.0, 0.1)
    q0 = so3.matrix_to_quat(so3.Rz(math.radians(170.0)))
    w0 = np.array([0.0, 0.0, 3.0])    # spinning outward through 180 deg
    errs, Vs, jumps, mem = simulate(ctrl, q0, w0, lambda t: np.eye(3), np.zeros(3), T=12.0)
    assert errs[-1] < 0.01 * errs[0]      # slow Table 2 gains: time constant ~2.3 s
    assert mem.jumps <= 1


def test_no_chattering_at_the_jump_set_under_noise_below_delta():
    rng = np.random.default_rng(11)
    delta = 0.1
    u = np.array([0.3, -0.5, 0.8])
    u /= np.linalg.norm(u)

    def count_jumps(d, noise):
        prev = None
        n = 0
        for k in range(5000):
            ang = math.pi + rng.uniform(-noise, noise)
            xi0 = so3.log_so3(so3.exp_so3(ang * u))
            xi, jumped = hybrid_representative(tuple(xi0), prev, d)
            assert np.linalg.norm(xi) <= math.pi + d + 1e-12
            assert np.allclose(so3.exp_so3(xi), so3.exp_so3(ang * u), atol=1e-9)
            n += jumped
            prev = xi
        return n

    assert count_jumps(delta, 0.9 * delta) == 0
    # the test can fail: with (almost) no hysteresis the same noise chatters
    assert count_jumps(1e-6, 0.9 * delta) > 100


def test_jump_when_leaving_the_ball_outward():
    u = np.array([0.0, 0.0, 1.0])
    prev = None
    jumps = []
    for ang in np.linspace(3.0, 3.4, 401):      # error grows through pi + delta = 3.2416
        xi0 = so3.log_so3(so3.exp_so3(ang * u))
        prev, jumped = hybrid_representative(tuple(xi0), prev, 0.1)
        jumps.append(jumped)
    assert sum(jumps) == 1
    k = jumps.index(True)
    assert abs(np.linspace(3.0, 3.4, 401)[k] - (math.pi + 0.1)) < 2e-3
    # after the jump the representative is the short one, continuing on the other side
    assert np.linalg.norm(prev) == pytest.approx(2 * math.pi - 3.4, abs=1e-9)


def test_memory_type_and_invalid_inputs():
    from paduav_control.core.errors import InvalidInput
    ctrl = HybridAttitudeController(np.diag(M_RES), 2.0, 5.0, 0.1)
    sp = AttitudeSetpoint()
    tau, mem = ctrl.update([0, 0, 0, 1], [0, 0, 0], sp, None)
    assert isinstance(mem, AttitudeMemory) and np.allclose(tau, 0.0)
    with pytest.raises(InvalidInput):
        ctrl.update([0, 0, math.nan, 1], [0, 0, 0], sp, mem)
    with pytest.raises(InvalidInput):
        ctrl.update([0, 0, 0, 0], [0, 0, 0], sp, mem)
    with pytest.raises(ValueError):
        HybridAttitudeController(-np.eye(3), 2.0, 5.0, 0.1)


def test_per_axis_gains_act_per_axis_and_equal_ones_are_the_scalar_gains():
    # GIVEN a small error about each body axis alone, at rest, no feed-forward
    kx, kw = (20.25, 6.25, 6.25), (9.0, 5.0, 5.0)
    ctrl = HybridAttitudeController(M_RES, kx, kw, 0.1)
    sp = AttitudeSetpoint(q_d=np.array([0.0, 0.0, 0.0, 1.0]), omega_d=np.zeros(3),
                          omega_dot_d=np.zeros(3))
    M = np.diag(M_RES)
    for j in range(3):
        xi = np.zeros(3)
        xi[j] = 1e-3
        w = np.zeros(3)
        w[j] = 2e-3
        tau, _ = ctrl.update(so3.matrix_to_quat(so3.exp_so3(xi)), w, sp, None)
        # THEN the torque is that axis's own law, M_jj (-k_xi,j xi_j - k_omega,j omega_j)
        expect = np.zeros(3)
        expect[j] = M[j] * (-kx[j] * xi[j] - kw[j] * w[j])
        np.testing.assert_allclose(tau, expect, atol=1e-12)
    # AND three equal per-axis gains are the scalar gains, bit for bit
    rng = np.random.default_rng(7)
    scalar = HybridAttitudeController(M_RES, 6.25, 5.0, 0.1)
    triple = HybridAttitudeController(M_RES, (6.25,) * 3, [5.0] * 3, 0.1)
    for _ in range(50):
        q = rng.normal(size=4)
        sp = AttitudeSetpoint(q_d=rng.normal(size=4), omega_d=rng.normal(size=3),
                              omega_dot_d=rng.normal(size=3))
        w = rng.normal(size=3)
        assert np.array_equal(scalar.update(q, w, sp, None)[0], triple.update(q, w, sp, None)[0])


@pytest.mark.parametrize('seed', range(4))
def test_closed_loop_convergence_with_a_faster_roll_axis(seed):
    # the shipped per-axis gains (roll poles -4.5, pitch and yaw -2.5) from random attitudes
    rng = np.random.default_rng(100 + seed)
    ctrl = HybridAttitudeController(M_RES, (20.25, 6.25, 6.25), (9.0, 5.0, 5.0), 0.1)
    q0 = rng.normal(size=4)
    q0 /= np.linalg.norm(q0)
    errs, _, _, _ = simulate(ctrl, q0, rng.normal(size=3), lambda t: np.eye(3), np.zeros(3),
                             T=8.0)
    assert errs[-1] < 1e-3


def test_bad_per_axis_gains_are_refused_and_change_nothing():
    ctrl = HybridAttitudeController(M_RES, 2.0, 5.0, 0.1)
    for bad in ((1.0, -1.0, 1.0), (1.0, 2.0), (1.0, float('nan'), 1.0)):
        with pytest.raises(ValueError):
            ctrl.set_gains(k_xi=bad)
    assert ctrl.k_xi == (2.0, 2.0, 2.0) and ctrl.k_omega == (5.0, 5.0, 5.0)
