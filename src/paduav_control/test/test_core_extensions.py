"""core.extensions: each extension applied as its option says, the one place both chains call."""

from dataclasses import replace
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from paduav_control.core.extensions import commanded_force, commanded_thrust, integral_hold
from paduav_control.core.force_management import attitude_error_angle, manage_force, project_thrust
from paduav_control.core.options import ControlOptions, paper
from paduav_control.core.params import load_params

ON = replace(ControlOptions.from_tree(load_params().raw), integral_gain=0.4,
             force_management=True, thrust_projection=True)
OFF = paper(ON)

rotations = st.integers(0, 2 ** 32 - 1).map(
    lambda seed: tuple(Rotation.random(random_state=seed).as_matrix().ravel().tolist()))
forces = st.tuples(st.floats(-50.0, 50.0), st.just(0.0), st.floats(-50.0, 50.0))


@settings(max_examples=100, deadline=None)
@given(rotations, rotations, forces)
def test_force_is_the_managed_one_when_on_and_f0_itself_when_off(R, R0d, F0):
    # GIVEN a measured and a desired attitude and a desired body force
    e = attitude_error_angle(R, R0d)
    # WHEN force management is on THEN Algorithm 1 gets manage_force's force, scale and error
    assert commanded_force(ON, F0, R, R0d) == manage_force(
        F0, R, R0d, ON.force_taper_start, ON.force_taper_end, ON.force_taper_min)
    # WHEN off THEN F0 untouched, scale 1, and the error only when asked (the integral's input)
    assert commanded_force(OFF, F0, R, R0d) == (F0, 1.0, e)
    assert commanded_force(OFF, F0, R, R0d, need_error=False) == (F0, 1.0, 0.0)
    assert 0.0 <= e <= math.pi


def test_managed_force_at_the_desired_attitude_is_f0():
    R = tuple(Rotation.from_euler('zyx', [0.3, 1.2, -0.4]).as_matrix().ravel().tolist())
    F0 = (3.0, 0.0, 20.0)
    F0_cmd, scale, e = commanded_force(ON, F0, R, R)
    assert e == pytest.approx(0.0, abs=1e-7) and scale == 1.0
    np.testing.assert_allclose(F0_cmd, F0, atol=1e-12)


@given(st.floats(0.0, 40.0), st.floats(-7.0, 7.0), st.floats(-7.0, 7.0))
def test_thrust_is_projected_when_on_and_untouched_when_off(T, beta, beta_d):
    assert commanded_thrust(OFF, T, beta, beta_d) == T
    got = commanded_thrust(ON, T, beta, beta_d)
    assert got == project_thrust(T, beta, beta_d)
    assert 0.0 <= got <= T
    if math.cos(beta - beta_d) <= 0.0:
        assert got == 0.0


def test_integral_holds_under_saturation_or_a_large_attitude_error():
    limit = ON.integral_hold_error
    assert not integral_hold(ON, False, 0.0)
    assert not integral_hold(ON, False, limit)              # frozen strictly above the limit
    assert integral_hold(ON, False, math.nextafter(limit, 4.0))
    assert integral_hold(ON, True, 0.0)
    assert integral_hold(ON, True, math.pi)

