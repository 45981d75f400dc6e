"""Thrust allocation (Algorithm 1) against the forward actuation map of eq. 45; joints."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core.actuation import allocation_matrix, body_wrench
from paduav_control.core.errors import InvalidInput
from paduav_control.core.joint import JointTracker
from paduav_control.core.thrust_allocation import (
    _cost,
    min_dbeta_split,
    ThrustAllocator,
    ThrustMemory,
)

D, TMAX = 0.4, 40.0


def forward(out):
    tau_sub = np.array([[out.tau_x[0], 0.3, out.tau_z[0]], [out.tau_x[1], -0.2, out.tau_z[1]]])
    return body_wrench(out.thrust, out.beta_d, tau_sub, D)


def test_A_pseudo_inverse_is_transpose_over_two():
    for b in np.random.default_rng(0).uniform(-7, 7, size=(100, 2)):
        A = allocation_matrix(b)
        assert np.allclose(A @ A.T, 2 * np.eye(2))
        assert np.allclose(np.linalg.pinv(A), A.T / 2)


def test_body_wrench_lever_arm_sign_and_joint_torque_option():
    # subplane 1 at +x pushing up pitches the nose up: negative torque about +y
    F, tau = body_wrench([10.0, 0.0], [0.0, 0.0], np.zeros((2, 3)), D)
    assert np.allclose(F, [0, 0, 10]) and np.allclose(tau, [0, -4.0, 0])
    _, tau = body_wrench([0.0, 0.0], [0.0, 0.0], [[0, 1.0, 0], [0, 2.0, 0]], D,
                         include_joint_torque=True)
    assert np.allclose(tau, [0, 3.0, 0])


@pytest.mark.parametrize('method', ['min_dbeta', 'equal_split'])
def test_round_trip_random_wrenches_vectorised(method):
    rng = np.random.default_rng(5)
    alloc = ThrustAllocator(D, TMAX, method=method)
    n = 10000
    checked = 0
    for i in range(n):
        fb = np.array([rng.normal() * 20, 0.0, rng.normal() * 20])
        tb = rng.normal(size=3) * 2.0
        # previous angles: the equal-split angles plus up to ~0.3 rad (continuity), or, for
        # one sample in ten, anywhere
        a0 = np.array([math.atan2(fb[0] / 2, (fb[2] - tb[1] / D) / 2),
                       math.atan2(fb[0] / 2, (fb[2] + tb[1] / D) / 2)])
        prev = a0 + rng.normal(size=2) * 0.3 + 2 * math.pi * rng.integers(-2, 3, size=2)
        if i % 10 == 0:
            prev = rng.uniform(-4, 4, size=2)
        mem = ThrustMemory(beta=tuple(prev), initialized=True)
        out, mem2 = alloc.update(fb, tb, mem, 0.002)
        assert np.all(np.isfinite(out.thrust)) and np.all(np.isfinite(out.beta_d))
        assert np.all(out.thrust >= 0) and np.all(out.thrust <= TMAX)
        # continuity: beta_d on the branch nearest the previous angle
        assert np.all(np.abs(out.beta_d - np.array(mem.beta)) <= math.pi + 1e-12)
        if out.saturated:
            assert np.any(out.thrust_unclipped > TMAX)
            continue
        F, tau = forward(out)
        assert np.allclose([F[0], F[2]], [fb[0], fb[2]], atol=1e-9)
        assert np.allclose(tau, tb, atol=1e-9)
        checked += 1
    assert checked > 0.9 * n


@settings(max_examples=300, deadline=None, database=None)
@given(F=st.floats(-50, 50), a=st.floats(-30, 30), b=st.floats(-30, 30),
       p1=st.floats(-4, 4), p2=st.floats(-4, 4))
def test_min_dbeta_is_a_minimum_on_a_grid(F, a, b, p1, p2):
    reg = 1e-2 / TMAX ** 2
    t, _ = min_dbeta_split(F, a, b, p1, p2, reg)
    J = _cost(t, F, a, b, p1, p2, reg)[0]
    assert J <= _cost(0.5 * F, F, a, b, p1, p2, reg)[0] + 1e-12      # never worse than eq. 59
    c1, c2 = math.cos(p1), math.cos(p2)
    cands = []
    if a * c1 > 0 and abs(a) > 1e-9:
        cands.append(a * math.tan(p1))
    if b * c2 > 0 and abs(b) > 1e-9:
        cands.append(F - b * math.tan(p2))
    for c in cands:                                                  # nor than t1*, t2*
        assert J <= _cost(c, F, a, b, p1, p2, reg)[0] + 1e-12
    is_candidate = any(abs(t - c) < 1e-12 for c in cands + [0.5 * F])
    if len(cands) == 2 and not is_candidate:     # regular case: a local minimum
        for h in (1e-3, 1e-2, 1e-1, 1.0):
            for s in (-h, h):
                assert J <= _cost(t + s, F, a, b, p1, p2, reg)[0] + 1e-10


def test_hover_equal_split_and_vertical_configuration():
    alloc = ThrustAllocator(D, TMAX)
    mg = 3.753 * 9.81
    out, _ = alloc.update([0, 0, mg], [0, 0, 0], alloc.initial_memory(), 0.002)
    assert np.allclose(out.thrust, mg / 2) and np.allclose(out.beta_d, 0)
    # vertical: F0 = (-mg, 0, 0), previous beta = -pi/2 -> both at -pi/2, equal thrusts
    mem = alloc.initial_memory((-math.pi / 2, -math.pi / 2))
    out, _ = alloc.update([-mg, 0, 0], [0.1, 0.0, 0.05], mem, 0.002)
    assert np.allclose(out.beta_d, -math.pi / 2, atol=1e-6)
    assert np.allclose(out.thrust, mg / 2, atol=1e-3)
    # a pitch torque in the vertical configuration is feasible: tilt the subplanes
    out, _ = alloc.update([-mg, 0, 0], [0.0, 0.5, 0.0], mem, 0.002)
    F, tau = forward(out)
    assert np.allclose(tau, [0, 0.5, 0], atol=1e-9) and np.allclose(F, [-mg, 0, 0])


def test_beta_unwrapped_and_held_at_zero_thrust():
    alloc = ThrustAllocator(D, TMAX)
    mem = alloc.initial_memory((2 * math.pi + 0.1, -4 * math.pi))
    out, mem = alloc.update([1.0, 0, 10.0], [0, 0, 0], mem, 0.002)
    assert abs(out.beta_d[0] - (2 * math.pi + math.atan2(out.T_x[0], out.T_z[0]))) < 1e-12
    assert abs(out.beta_d[1] - (-4 * math.pi + math.atan2(out.T_x[1], out.T_z[1]))) < 1e-12
    out, mem2 = alloc.update([0, 0, 0], [0, 0, 0], mem, 0.002)
    assert np.allclose(out.beta_d, mem.beta) and np.allclose(out.thrust, 0)


def test_continuity_through_vertical_sweep_and_beta_dot():
    """Hover force rotating in the body frame from +z through -x to -z (pitch 0 -> pi)."""
    alloc = ThrustAllocator(D, TMAX)
    mem = alloc.initial_memory()
    mg = 36.8
    prev = None
    dt = 0.002
    for th in np.linspace(0.0, math.pi, 3001):
        fb = mg * np.array([-math.sin(th), 0, math.cos(th)])
        out, mem = alloc.update(fb, [0.0, 0.02 * math.sin(7 * th), 0.0], mem, dt)
        if prev is not None:
            assert np.all(np.abs(out.beta_d - prev) < 5e-3)
        prev = out.beta_d
    assert np.allclose(out.beta_d, -math.pi, atol=1e-2)   # unwrapped past -pi/2, no wrap
    # beta_dot_d: filtered derivative of a steady ramp equals the ramp rate
    rate = -(math.pi / 3000) / dt
    assert np.allclose(out.beta_dot_d, rate, rtol=0.05)


def test_saturation_reported():
    alloc = ThrustAllocator(D, TMAX)
    out, _ = alloc.update([0, 0, 100.0], [0, 0, 0], alloc.initial_memory(), 0.002)
    assert out.saturated and out.saturated_each == (True, True)
    assert np.allclose(out.thrust, TMAX) and np.allclose(out.thrust_unclipped, 50.0)
    with pytest.raises(InvalidInput):
        alloc.update([math.inf, 0, 1], [0, 0, 0], None, 0.002)


def test_joint_tracker_wrapped_error():
    jt = JointTracker(2.0, 5.0)
    assert jt.update(0.1, 0.0, 0.0, 0.0) == pytest.approx(-0.2)
    # beta_d unwrapped by 2 pi: same configuration, same torque
    assert jt.update(0.1, 0.0, 2 * math.pi, 0.0) == pytest.approx(-0.2)
    assert jt.update(0.0, 1.0, 0.0, 0.5) == pytest.approx(-2.5)
    out = jt.update([0.1, -0.1], [0, 0], [0, 0], [0, 0])
    assert np.allclose(out, [-0.2, 0.2])
    with pytest.raises(InvalidInput):
        jt.update(math.nan, 0, 0, 0)
