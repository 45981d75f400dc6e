"""Position integral action (core.integral) and force management (core.force_management)."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from paduav_control.core.force_management import manage_force, project_thrust, taper
from paduav_control.core.integral import IntegralMemory, PositionIntegral

M_L = 3.753
G = 9.81


def _simulate_axis(k_p, k_v, k_i, mass_model, mass_true, dF, t_end=40.0, dt=0.005,
                   force_max=15.0, hold=None):
    """One world axis: m_true x'' = F_ctrl + dF with the PD + integral law; returns e(t)."""
    integ = PositionIntegral(mass_model, k_i, force_max, 0.5)
    mem = IntegralMemory()
    x, v = 0.0, 0.0
    out = []
    for k in range(int(t_end / dt)):
        Fi = integ.force(mem)[0]
        F = mass_model * (-k_p * x - k_v * v) + Fi
        a = (F + dF) / mass_true
        held = bool(hold and hold(k * dt))
        mem = integ.update(mem, (x, 0.0, 0.0), dt, hold=held)
        v += a * dt
        x += v * dt
        out.append(x)
    return np.array(out), mem


def test_integral_removes_the_payload_sag():
    # a 30 % payload unknown to the controller: PD alone sags dm g / (m_L k_p) = 2.45 m
    dm = 0.3 * M_L
    e_pd, _ = _simulate_axis(1.2, 1.2, 0.0, M_L, M_L + dm, -dm * G)
    assert e_pd[-1] == pytest.approx(-dm * G / (M_L * 1.2), rel=1e-3)
    e_pi, mem = _simulate_axis(1.2, 1.2, 0.4, M_L, M_L + dm, -dm * G)
    assert abs(e_pi[-1]) < 1e-3
    assert not mem.clamped


def test_integral_bound_and_recovery():
    # a disturbance larger than the bound: the integral force saturates at force_max exactly
    # and the residual error is the PD's share of what is left
    e, mem = _simulate_axis(1.2, 1.2, 0.4, M_L, M_L, -25.0, force_max=15.0)
    integ = PositionIntegral(M_L, 0.4, 15.0, 0.5)
    assert integ.force(mem)[0] == pytest.approx(15.0)
    assert mem.clamped
    assert e[-1] == pytest.approx(-(25.0 - 15.0) / (M_L * 1.2), rel=1e-3)


def test_conditional_integration_freezes_the_state():
    integ = PositionIntegral(M_L, 0.4, 15.0, 0.5)
    mem = integ.update(IntegralMemory(), (0.1, -0.2, 0.3), 0.01)
    assert mem.z == pytest.approx((0.001, -0.002, 0.003))
    assert integ.update(mem, (1.0, 1.0, 1.0), 0.01, hold=True).z == mem.z
    assert integ.update(mem, (1.0, 1.0, 1.0), 0.0).z == mem.z
    # the integrand is clipped at error_clip
    assert integ.update(IntegralMemory(), (5.0, -5.0, 0.0), 1.0).z == pytest.approx(
        (0.5, -0.5, 0.0))


def test_disabled_integral_is_the_paper_law():
    integ = PositionIntegral(M_L, 0.0, 15.0, 0.5)
    assert not integ.enabled
    mem = integ.update(IntegralMemory(), (3.0, 3.0, 3.0), 0.01)
    assert integ.force(mem) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('ratio', [0.9, 1.0, 1.1, 1.3])
def test_integral_gain_is_inside_the_routh_bound_for_mass_mismatch(ratio):
    # e''' + (k_v e'' + k_p e' + k_i e) / ratio = 0: stable iff k_i < k_v k_p / ratio
    k_p = k_v = 1.2
    k_i = 0.4
    roots = np.roots([1.0, k_v / ratio, k_p / ratio, k_i / ratio])
    assert np.all(roots.real < 0.0)
    assert k_i < k_v * k_p / ratio


def test_integral_rejects_bad_gains():
    with pytest.raises(ValueError):
        PositionIntegral(M_L, -0.1, 15.0, 0.5)
    with pytest.raises(ValueError):
        PositionIntegral(M_L, 0.4, 0.0, 0.5)
    with pytest.raises(Exception):
        PositionIntegral(M_L, math.nan, 15.0, 0.5)


def _flat(R):
    return tuple(np.asarray(R, float).reshape(9))


rotations = st.builds(lambda v: Rotation.from_rotvec(v).as_matrix(),
                      st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.array))


@settings(max_examples=200, deadline=None)
@given(rotations, rotations, st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_manage_force_is_the_projection_onto_the_measured_body_plane(R, R0d, F0):
    F0 = np.array([F0[0], 0.0, F0[2]])
    f, s, e = manage_force(F0, _flat(R), _flat(R0d), 0.0, 4.0, 1.0)   # no taper: s = 1
    w = R0d @ F0
    y = R[:, 1]
    expected_world = w - (w @ y) * y                  # orthogonal projection onto span(x, z)
    np.testing.assert_allclose(R @ np.array(f), expected_world, atol=1e-9)
    assert f[1] == 0.0 and s == 1.0
    # the error angle is the geodesic distance
    ang = Rotation.from_matrix(R.T @ R0d).magnitude()
    assert e == pytest.approx(ang, abs=1e-6)
    # the projection never lengthens the force, and is exact when the attitude is the desired
    assert np.linalg.norm(f) <= np.linalg.norm(F0) + 1e-9
    f_same, _, e_same = manage_force(F0, _flat(R0d), _flat(R0d), 0.0, 4.0, 1.0)
    np.testing.assert_allclose(f_same, F0, atol=1e-9)
    assert e_same == pytest.approx(0.0, abs=1e-6)


def test_manage_force_tapers_with_the_attitude_error():
    F0 = (0.0, 0.0, M_L * G)
    lo, hi, smin = math.radians(30.0), math.radians(90.0), 0.2
    I9 = _flat(np.eye(3))
    for deg, scale in ((0.0, 1.0), (30.0, 1.0), (60.0, 0.6), (90.0, 0.2), (150.0, 0.2)):
        Ry = _flat(Rotation.from_euler('y', deg, degrees=True).as_matrix())
        f, s, e = manage_force(F0, Ry, I9, lo, hi, smin)
        assert s == pytest.approx(scale)
        assert e == pytest.approx(math.radians(deg))
        # a pitch error is in the hinge plane: the whole force is producible, only tapered
        assert math.hypot(f[0], f[2]) == pytest.approx(scale * M_L * G)
    # a 90 deg roll error: the measured x-z plane is horizontal, no vertical force is producible
    Rx = _flat(Rotation.from_euler('x', 90.0, degrees=True).as_matrix())
    f, _, _ = manage_force(F0, Rx, I9, lo, hi, smin)
    assert f == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    # inverted (roll 180 deg): the plane is vertical again, the force is along body -z
    Rinv = _flat(Rotation.from_euler('x', 180.0, degrees=True).as_matrix())
    f, s, _ = manage_force(F0, Rinv, I9, lo, hi, smin)
    assert f == pytest.approx((0.0, 0.0, -smin * M_L * G), abs=1e-9)


@given(st.floats(0.0, math.pi), st.floats(0.0, 1.0))
def test_taper_is_continuous_and_monotone(e, smin):
    lo, hi = 0.5, 1.5
    s = taper(e, lo, hi, smin)
    assert smin - 1e-12 <= s <= 1.0 + 1e-12
    assert taper(e + 1e-3, lo, hi, smin) <= s + 1e-12
    assert abs(taper(e + 1e-7, lo, hi, smin) - s) < 1e-5


def test_project_thrust():
    assert project_thrust(10.0, 0.3, 0.3) == pytest.approx(10.0)
    assert project_thrust(10.0, 0.3 + 2.0 * math.pi, 0.3) == pytest.approx(10.0)
    assert project_thrust(10.0, math.radians(60.0), 0.0) == pytest.approx(5.0)
    assert project_thrust(10.0, math.radians(100.0), 0.0) == 0.0
    assert project_thrust(10.0, math.pi, 0.0) == 0.0
