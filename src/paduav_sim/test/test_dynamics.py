"""Verification of the multibody dynamics (eq. 44) and the RKMK4 integrator."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core.actuation import body_wrench
from paduav_control.core.params import VehicleParams
from paduav_sim.dynamics import hat, PaduavDynamics, ry
from paduav_sim.integrator import expm_so3, rkmk4_step

NO_INPUT = (0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None, None)


def asymmetric(gravity=0.0):
    """A deliberately asymmetric vehicle (unequal subplanes, offset hinges) to excite coupling."""
    return PaduavDynamics(1.2, (1.1, 1.4), (0.019, 0.021, 0.039),
                          ((0.0167, 0.021, 0.0167), (0.02, 0.03, 0.01)),
                          ((0.4, 0.05, 0.02), (-0.35, 0.0, -0.03)), gravity=gravity)


def table1(gravity=9.81):
    return PaduavDynamics.from_vehicle(VehicleParams(), gravity=gravity)


def mat(R):
    return np.array(R).reshape(3, 3)


def run(dyn, p, R, beta, zeta, u, h, n):
    for _ in range(n):
        p, R, beta, zeta = rkmk4_step(dyn.accel, p, R, beta, zeta, u, h)
    return p, R, beta, zeta


def tumbling():
    R = list(expm_so3(0.3, -0.7, 1.1))
    return [0.1, -0.2, 0.3], R, [0.3, -0.5], [0.5, -0.2, 0.1, 2.0, -1.5, 3.0, 4.0, -3.0]


def test_fast_path_matches_reference_terms():
    rng = np.random.default_rng(3)
    for dyn in (asymmetric(9.81), table1()):
        for _ in range(20):
            R = list(expm_so3(*rng.normal(size=3)))
            beta = rng.normal(size=2) * 2.0
            zeta = rng.normal(size=8) * 3.0
            T = rng.uniform(0.0, 40.0, 2)
            tau = rng.normal(size=(2, 3))
            fd, nd = rng.normal(size=3), rng.normal(size=3)
            q = dyn.generalized_input(beta, T, tau, mat(R), fd, nd)
            ref = dyn.accel_reference(mat(R), beta, zeta, q)
            fast = dyn.accel(R, list(beta), list(zeta),
                             (T[0], T[1], tuple(tau[0]), tuple(tau[1]), tuple(fd), tuple(nd)))
            np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-10)


def test_input_mapping_matches_eq45_actuation():
    dyn = table1()
    rng = np.random.default_rng(4)
    for _ in range(20):
        beta = rng.uniform(-math.pi, math.pi, 2)
        T = rng.uniform(0.0, 40.0, 2)
        tau = rng.normal(size=(2, 3))
        q = dyn.generalized_input(beta, T, tau)
        F, tb = body_wrench(T, beta, tau, 0.4, include_joint_torque=True)
        np.testing.assert_allclose(q[0:3], F, atol=1e-12)
        np.testing.assert_allclose(q[3:6], tb, atol=1e-12)
        np.testing.assert_allclose(q[6:8], tau[:, 1], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0))
def test_mass_matrix_symmetric_positive_definite(b1, b2):
    for dyn in (table1(), asymmetric()):
        M = dyn.mass_matrix((b1, b2))
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 1e-3


def test_conservation_without_gravity_and_input():
    """Energy, linear and angular momentum (about the COM, world) over 10 s of tumbling."""
    for dyn in (asymmetric(), table1(gravity=0.0)):
        p, R, beta, zeta = tumbling()
        E0 = dyn.energy(mat(R), p, beta, zeta)
        L0, H0 = dyn.momentum(mat(R), p, beta, zeta)
        p, R, beta, zeta = run(dyn, p, R, beta, zeta, NO_INPUT, 1e-3, 10000)
        E = dyn.energy(mat(R), p, beta, zeta)
        L, H = dyn.momentum(mat(R), p, beta, zeta)
        assert abs(E - E0) / E0 < 1e-9
        np.testing.assert_allclose(L, L0, atol=1e-9)
        np.testing.assert_allclose(H, H0, atol=1e-9 * max(1.0, np.linalg.norm(H0)))
        # the joints really moved and the body really tumbled
        assert abs(beta[0] - 0.3) > 1.0 and np.linalg.norm(zeta[3:6]) > 0.5


def test_rotation_stays_orthonormal_over_long_run():
    dyn = asymmetric()
    p, R, beta, zeta = tumbling()
    p, R, beta, zeta = run(dyn, p, R, beta, zeta, NO_INPUT, 1e-3, 50000)
    Rm = mat(R)
    assert np.abs(Rm.T @ Rm - np.eye(3)).max() < 1e-12
    assert abs(np.linalg.det(Rm) - 1.0) < 1e-12


def test_fourth_order_convergence():
    dyn = asymmetric()
    out = []
    for h, n in ((0.02, 50), (0.01, 100), (0.005, 200)):
        out.append(run(dyn, *tumbling(), NO_INPUT, h, n))
    e1 = np.linalg.norm(np.array(out[0][3]) - out[2][3])
    e2 = np.linalg.norm(np.array(out[1][3]) - out[2][3])
    # Richardson: e(h) - e(h/4) over e(h/2) - e(h/4) = (16 - 1)/(4 - 1)... for order 4: 17 ~ 16
    ratio = e1 / e2
    assert 12.0 < ratio < 22.0


def test_free_fall_closed_form():
    """Gravity only: the composite COM (= body centre, eq. 50) follows p0 + v0 t - g t^2 / 2."""
    dyn = table1()
    p0 = np.array([0.0, 0.0, 10.0])
    R0 = list(expm_so3(0.2, 0.1, -0.3))
    vw = np.array([1.0, -0.5, 2.0])
    vb = mat(R0).T @ vw
    zeta = list(vb) + [0.5, -1.0, 0.8, 2.0, -1.0]
    p, R, beta, zeta = run(dyn, list(p0), R0, [0.2, -0.4], zeta, NO_INPUT, 1e-3, 2000)
    t = 2.0
    expect = p0 + vw * t - 0.5 * 9.81 * t * t * np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(p, expect, atol=1e-9)
    np.testing.assert_allclose(mat(R) @ np.array(zeta[0:3]), vw - [0.0, 0.0, 9.81 * t],
                               atol=1e-9)


def test_hover_equilibrium():
    """T_i = m_L g / 2, beta = 0, level body: stays put for 5 s."""
    dyn = table1()
    T = dyn.m_total * 9.81 / 2.0
    u = (T, T, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None, None)
    I9 = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
    p, R, beta, zeta = run(dyn, [0.0, 0.0, 1.0], I9, [0.0, 0.0], [0.0] * 8, u, 1e-3, 5000)
    np.testing.assert_allclose(p, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(zeta, 0.0, atol=1e-12)
    np.testing.assert_allclose(R, I9, atol=1e-12)


def test_identical_subplanes_com_at_body_centre():
    """Eq. 50: m_1 = m_2 and p_c1 = -p_c2 put the composite COM at the body centre."""
    dyn = table1()
    np.testing.assert_allclose(dyn.s, 0.0, atol=1e-15)
    p, R, beta, zeta = tumbling()
    for _ in range(5):
        p, R, beta, zeta = run(dyn, p, R, beta, zeta, NO_INPUT, 1e-3, 200)
        np.testing.assert_allclose(dyn.com(mat(R), p), p, atol=1e-15)
    # and the translation decouples: M_vw = 0 for all beta
    for b in np.linspace(-3.0, 3.0, 7):
        np.testing.assert_allclose(dyn.mass_matrix((b, -b))[0:3, 3:8], 0.0, atol=1e-15)


def test_eq54_decoupling():
    """J_ixx = J_izz, J_iyy -> 0: M_res w_dot + w x M_res w = tau_b, J_iyy lambda_dot = tau_iy."""
    a, eps, d, m = 0.0167, 1e-9, 0.4, 1.251
    Jb = np.array([0.019, 0.021, 0.039])
    dyn = PaduavDynamics(1.251, (m, m), Jb, ((a, eps, a), (a, eps, a)),
                         ((d, 0.0, 0.0), (-d, 0.0, 0.0)), gravity=9.81)
    M_res = np.diag(Jb) + 2.0 * m * hat([d, 0, 0]).T @ hat([d, 0, 0]) + \
        2.0 * a * np.diag([1.0, 0.0, 1.0])
    rng = np.random.default_rng(7)
    for _ in range(20):
        R = list(expm_so3(*rng.normal(size=3)))
        beta = rng.uniform(-math.pi, math.pi, 2)
        zeta = rng.normal(size=8) * 2.0
        T = rng.uniform(0.0, 40.0, 2)
        tau = rng.normal(size=(2, 3))
        acc = np.array(dyn.accel(R, list(beta), list(zeta),
                                 (T[0], T[1], tuple(tau[0]), tuple(tau[1]), None, None)))
        _, tau_b = body_wrench(T, beta, tau, d)          # eq. 45 form (lambda coordinates)
        w = zeta[3:6]
        w_dot = np.linalg.solve(M_res, tau_b - np.cross(w, M_res @ w))
        np.testing.assert_allclose(acc[3:6], w_dot, rtol=1e-6, atol=1e-6)
        lam_dot = acc[4] + acc[6:8]
        np.testing.assert_allclose(lam_dot * eps, tau[:, 1], rtol=1e-6, atol=1e-9)


def _power(dyn, R, beta, zeta, T, tau, fd, nd):
    """Physical power of the inputs: F_i . v_ci + tau_i . w_i + f_d . v + n_d . w."""
    v, w = np.array(zeta[0:3]), np.array(zeta[3:6])
    P = 0.0
    for k in range(2):
        rk = ry(beta[k])
        P += T[k] * rk[:, 2] @ (v + np.cross(w, dyn.p_c[k]))
        P += np.asarray(tau[k]) @ (rk.T @ w + zeta[6 + k] * np.array([0.0, 1.0, 0.0]))
    return P + np.asarray(fd) @ (mat(R) @ v) + np.asarray(nd) @ w


def test_virtual_power_equals_energy_rate():
    rng = np.random.default_rng(11)
    for dyn in (asymmetric(9.81), table1()):
        for _ in range(5):
            p = list(rng.normal(size=3))
            R = list(expm_so3(*rng.normal(size=3)))
            beta = list(rng.normal(size=2))
            zeta = list(rng.normal(size=8))
            T = rng.uniform(0.0, 30.0, 2)
            tau = rng.normal(size=(2, 3))
            fd, nd = rng.normal(size=3), rng.normal(size=3)
            u = (T[0], T[1], tuple(tau[0]), tuple(tau[1]), tuple(fd), tuple(nd))
            h = 1e-5  # central difference: O(h^2) ~ 1e-8 relative truncation
            fwd = rkmk4_step(dyn.accel, p, R, beta, zeta, u, h)
            bwd = rkmk4_step(dyn.accel, p, R, beta, zeta, u, -h)
            e_rate = (dyn.energy(mat(fwd[1]), fwd[0], fwd[2], fwd[3]) -
                      dyn.energy(mat(bwd[1]), bwd[0], bwd[2], bwd[3])) / (2.0 * h)
            P = _power(dyn, R, beta, zeta, T, tau, fd, nd)
            assert e_rate == pytest.approx(P, rel=1e-7, abs=1e-7)


def test_reduced_inertia_matches_control_core_m_res():
    """Table 1 (J_ixx = J_izz): in (omega, lambda) coordinates M has the core's M_res block.

    For every beta, so the controller's model of the rotation is exact on this vehicle.
    """
    from paduav_control.core.attitude import residual_inertia
    dyn = table1()
    m_res = residual_inertia(VehicleParams())
    for b in np.linspace(-3.0, 3.0, 9):
        M = dyn.mass_matrix((b, 0.7 - b))
        # (omega, beta) -> (omega, lambda): beta_dot_i = lambda_i - omega_y
        S = np.eye(8)
        S[6, 4] = S[7, 4] = -1.0
        Ml = S.T @ M @ S
        np.testing.assert_allclose(Ml[3:6, 3:6], m_res, atol=1e-12)
        np.testing.assert_allclose(Ml[3:6, 6:8], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.diag(Ml[6:8, 6:8]), [0.021, 0.021], atol=1e-15)


HINGE = {'range': [-0.6, 0.4], 'stop_stiffness': 40.0, 'stop_damping': 0.0,
         'friction_viscous': 0.0, 'friction_coulomb': 0.0, 'friction_smoothing': 0.05}


def with_hinge(**changes):
    hinge = dict(HINGE, **changes)
    return PaduavDynamics(1.2, (1.1, 1.4), (0.019, 0.021, 0.039),
                          ((0.0167, 0.021, 0.0167), (0.02, 0.03, 0.01)),
                          ((0.4, 0.05, 0.02), (-0.35, 0.0, -0.03)), gravity=0.0, hinge=hinge)


def _stop_energy(beta):
    k, (lo, hi) = HINGE['stop_stiffness'], HINGE['range']
    return sum(0.5 * k * (max(0.0, b - hi) ** 2 + max(0.0, lo - b) ** 2) for b in beta)


def test_hinge_stop_is_an_internal_conservative_spring():
    """An undamped end stop conserves momentum and energy + its spring energy, and bounces."""
    dyn = with_hinge()
    p, R, beta, zeta = tumbling()
    E0 = dyn.energy(mat(R), p, beta, zeta) + _stop_energy(beta)
    L0, H0 = dyn.momentum(mat(R), p, beta, zeta)
    lows, highs = [], []
    for _ in range(20):
        p, R, beta, zeta = run(dyn, p, R, beta, zeta, NO_INPUT, 2e-4, 500)
        E = dyn.energy(mat(R), p, beta, zeta) + _stop_energy(beta)
        L, H = dyn.momentum(mat(R), p, beta, zeta)
        assert abs(E - E0) / E0 < 1e-6
        np.testing.assert_allclose(L, L0, atol=1e-9)
        np.testing.assert_allclose(H, H0, atol=1e-8 * max(1.0, np.linalg.norm(H0)))
        lows.append(min(beta))
        highs.append(max(beta))
    # the free joints would turn several radians (test above); the stops keep them near range
    assert min(lows) > -0.6 - 1.0 and max(highs) < 0.4 + 1.0


def test_hinge_friction_and_stop_damping_dissipate_but_conserve_momentum():
    for changes in ({'friction_viscous': 0.02}, {'friction_coulomb': 0.05},
                    {'stop_damping': 0.5}):
        dyn = with_hinge(**changes)
        p, R, beta, zeta = tumbling()
        L0, H0 = dyn.momentum(mat(R), p, beta, zeta)
        energy = [dyn.energy(mat(R), p, beta, zeta) + _stop_energy(beta)]
        for _ in range(10):
            p, R, beta, zeta = run(dyn, p, R, beta, zeta, NO_INPUT, 2e-4, 500)
            energy.append(dyn.energy(mat(R), p, beta, zeta) + _stop_energy(beta))
        assert all(b < a + 1e-9 for a, b in zip(energy, energy[1:])), changes
        assert energy[-1] < 0.99 * energy[0], changes
        L, H = dyn.momentum(mat(R), p, beta, zeta)
        np.testing.assert_allclose(L, L0, atol=1e-9)
        np.testing.assert_allclose(H, H0, atol=1e-8 * max(1.0, np.linalg.norm(H0)))


def test_hinge_torque_model():
    dyn = with_hinge(stop_damping=2.0, friction_viscous=0.1, friction_coulomb=0.3)
    assert dyn.hinge_torque(0.0, 0.0) == 0.0
    # beyond beta_max, moving further: spring and damper push back
    assert dyn.hinge_torque(0.5, 1.0) == pytest.approx(-(40.0 * 0.1 + 2.0) - 0.1
                                                        - 0.3 * math.tanh(20.0))
    # beyond beta_min and leaving the stop fast: the stop never pulls (clipped at 0)
    assert dyn.hinge_torque(-0.61, -0.0) == pytest.approx(40.0 * 0.01)
    assert dyn.hinge_torque(-0.61, 5.0) == pytest.approx(-0.5 - 0.3 * math.tanh(100.0))
    # the fast path and the NumPy terms agree with the joint torques
    rng = np.random.default_rng(8)
    for _ in range(20):
        R = list(expm_so3(*rng.normal(size=3)))
        beta, zeta = rng.normal(size=2), rng.normal(size=8) * 3.0
        T, tau = rng.uniform(0.0, 40.0, 2), rng.normal(size=(2, 3))
        q = dyn.generalized_input(beta, T, tau, beta_dot=zeta[6:8])
        ref = dyn.accel_reference(mat(R), beta, zeta, q)
        fast = dyn.accel(R, list(beta), list(zeta),
                         (T[0], T[1], tuple(tau[0]), tuple(tau[1]), None, None))
        np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-10)
