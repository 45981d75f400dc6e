"""core.torque_split: eq. 63 inverts the forward map, and within limits keeps roll before yaw.

The forward map of the subplane torques on the body (docs/conventions.md, "Thrust
allocation"): subplane i at joint angle beta_i adds (c tau_ix + s tau_iz, -s tau_ix + c tau_iz)
to (tau_b,x, tau_b,z). Invariants checked over random and near-vertical joint angles.
"""

import math

from hypothesis import given, settings, strategies as st
import pytest

from paduav_control.core.torque_split import split_torque

angles = st.one_of(st.floats(-7.0, 7.0),
                   st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi, 1e-9]))
torques = st.floats(-20.0, 20.0)
LIMITS = (2.0, 0.5)


def body_torque(tau_x, tau_z, beta):
    """The forward map: subplane torques at the joint angles -> (tau_b,x, tau_b,z)."""
    bx = sum(math.cos(b) * tx + math.sin(b) * tz for tx, tz, b in zip(tau_x, tau_z, beta))
    bz = sum(-math.sin(b) * tx + math.cos(b) * tz for tx, tz, b in zip(tau_x, tau_z, beta))
    return bx, bz


@settings(max_examples=300, deadline=None)
@given(torques, torques, angles, angles)
def test_without_limits_the_split_round_trips(tbx, tbz, b1, b2):
    tau_x, tau_z, scale = split_torque(tbx, tbz, (b1, b2))
    assert scale == (1.0, 1.0)
    bx, bz = body_torque(tau_x, tau_z, (b1, b2))
    assert bx == pytest.approx(tbx, abs=1e-12) and bz == pytest.approx(tbz, abs=1e-12)


@settings(max_examples=500, deadline=None)
@given(torques, torques, angles, angles)
def test_within_limits_roll_comes_first_and_nothing_leaks(tbx, tbz, b1, b2):
    beta = (b1, b2)
    tau_x, tau_z, (mu, lam) = split_torque(tbx, tbz, beta, LIMITS)
    lx, lz = LIMITS
    # the limits hold (to rounding)
    assert all(abs(t) <= lx * (1 + 1e-12) for t in tau_x)
    assert all(abs(t) <= lz * (1 + 1e-12) for t in tau_z)
    # the body gets exactly the scaled demand: no sign change, no leak between the axes
    assert 0.0 <= mu <= 1.0 and 0.0 <= lam <= 1.0
    bx, bz = body_torque(tau_x, tau_z, beta)
    assert bx == pytest.approx(mu * tbx, abs=1e-9) and bz == pytest.approx(lam * tbz, abs=1e-9)
    # within the limits eq. 63 is unchanged
    free_x, free_z, _ = split_torque(tbx, tbz, beta)
    fits = (all(abs(t) <= lx for t in free_x) and all(abs(t) <= lz for t in free_z))
    if fits:
        assert (mu, lam) == (1.0, 1.0) and (tau_x, tau_z) == (free_x, free_z)
    # roll first: the roll demand is whole whenever it fits alone
    roll_x, roll_z, _ = split_torque(tbx, 0.0, beta)
    if all(abs(t) <= lx for t in roll_x) and all(abs(t) <= lz for t in roll_z):
        assert mu == 1.0
    # the yaw scale is the largest that fits: a little more breaks a limit
    if 0.0 < lam < 1.0 - 1e-6 and mu == 1.0:
        more_x, more_z, _ = split_torque(tbx, (lam + 1e-6) * tbz, beta)
        assert (any(abs(t) > lx for t in more_x) or any(abs(t) > lz for t in more_z))


def test_level_joints_closed_form():
    # GIVEN level joints, roll 1 N m (fits) and yaw 3 N m (each subplane could give 0.5)
    tau_x, tau_z, (mu, lam) = split_torque(1.0, 3.0, (0.0, 0.0), LIMITS)
    # THEN each subplane takes half the roll and the yaw is scaled to 2 x 0.5 N m
    assert tau_x == (0.5, 0.5) and tau_z == pytest.approx((0.5, 0.5))
    assert mu == 1.0 and lam == pytest.approx(1.0 / 3.0)


def test_the_leak_that_clipping_makes_is_gone():
    # GIVEN joints at 0.5 rad, a small roll demand and a yaw demand 10x the yaw limit
    beta, tbx, tbz = (0.5, 0.5), -1.0, -5.0
    free_x, free_z, _ = split_torque(tbx, tbz, beta)
    clipped_z = [max(-LIMITS[1], min(LIMITS[1], t)) for t in free_z]
    clipped_x = [max(-LIMITS[0], min(LIMITS[0], t)) for t in free_x]
    # WHEN eq. 63 is clipped per axis THEN the body roll torque has the wrong sign
    assert body_torque(clipped_x, clipped_z, beta)[0] > 0.0
    # WHEN split with roll first THEN the roll is the demanded -1 N m
    tau_x, tau_z, (mu, lam) = split_torque(tbx, tbz, beta, LIMITS)
    assert body_torque(tau_x, tau_z, beta)[0] == pytest.approx(tbx)
    assert mu == 1.0 and 0.0 < lam < 1.0


def test_a_roll_demand_beyond_the_limits_is_scaled_with_no_yaw():
    # level joints: the roll limit is 2 x 2 N m; 10 N m asked
    tau_x, tau_z, (mu, lam) = split_torque(10.0, 1.0, (0.0, 0.0), LIMITS)
    assert mu == pytest.approx(0.4) and tau_x == pytest.approx((2.0, 2.0))
    # the yaw still gets what fits at that roll (level joints: the axes do not share a limit)
    assert lam == 1.0 and tau_z == pytest.approx((0.5, 0.5))
