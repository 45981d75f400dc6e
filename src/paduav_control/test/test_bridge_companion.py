"""The companion's attitude loop through the rates (``bridge.companion``, ``rate_feedback``)."""

import itertools
import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.bridge import companion
from paduav_control.bridge.config import config_from_tree, ConfigError
from paduav_control.core import so3
from paduav_control.core.types import SubplaneCommand

K = np.array([3.0, 6.5, 2.0])
RATE_MAX = np.radians([220.0, 220.0, 200.0])
quat = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 4).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(lambda q: np.array(q) / np.linalg.norm(q))
angle = st.floats(-3.0, 3.0, allow_nan=False)
small = st.tuples(*[st.floats(-0.5, 0.5, allow_nan=False)] * 3).map(np.array)
rates = st.tuples(*[st.floats(-2.0, 2.0, allow_nan=False)] * 3).map(np.array)


def _cmd(q_d, omega_d=(0.0, 0.0, 0.0), subplane=1, t=0.0):
    return SubplaneCommand(subplane=subplane, thrust=18.0, q_d=np.asarray(q_d, dtype=float),
                           omega_d=np.asarray(omega_d, dtype=float), t=t)


@settings(max_examples=300, deadline=None)
@given(quat, angle, small, rates)
def test_feedback_is_k_times_the_rotation_vector_to_the_desired_attitude(q_b, beta, xi, w_d):
    """R_d = R_s exp(xi): omega_sp = omega_d + K xi exactly (log inverts exp for |xi| < pi)."""
    fb = companion.RateAttitudeFeedback(K, np.full(3, 100.0))   # no clipping here
    R_s = companion.subplane_rotation(q_b, beta)
    q_d = so3.matrix_to_quat(R_s @ so3.exp_so3(xi))
    np.testing.assert_allclose(fb.rates(w_d, q_d, q_b, beta), w_d + K * xi, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quat, angle, quat, quat)
def test_feedback_does_not_depend_on_the_world_heading(q_b, beta, q_d, q_world):
    """Rotating the world (body and desired attitude alike) changes nothing: no heading enters.

    (Away from an error of pi, where the log has two answers.)
    """
    R_e = companion.subplane_rotation(q_b, beta).T @ so3.quat_to_matrix(q_d)
    assume(np.linalg.norm(so3.log_so3(R_e)) < 3.0)
    fb = companion.RateAttitudeFeedback(K, RATE_MAX)
    W = so3.quat_to_matrix(q_world)
    a = fb.rates(np.zeros(3), q_d, q_b, beta)
    b = fb.rates(np.zeros(3), so3.matrix_to_quat(W @ so3.quat_to_matrix(q_d)),
                 so3.matrix_to_quat(W @ so3.quat_to_matrix(q_b)), beta)
    np.testing.assert_allclose(a, b, atol=1e-8)


def test_rates_are_clipped_and_shape_keeps_every_other_field():
    fb = companion.RateAttitudeFeedback(K, np.full(3, 0.5))
    cmd = _cmd([0.0, 0.0, 0.0, 1.0], omega_d=[3.0, -3.0, 0.1], subplane=2, t=1.25)
    out = fb.shape(cmd, [0.0, 0.0, 0.0, 1.0], 0.0)
    np.testing.assert_allclose(out.omega_d, [0.5, -0.5, 0.1])
    assert (out.subplane, out.thrust, out.t) == (2, 18.0, 1.25)
    np.testing.assert_array_equal(out.q_d, cmd.q_d)
    np.testing.assert_allclose(cmd.omega_d, [3.0, -3.0, 0.1])   # the input is not changed


def _fly(k, xi0, t_end, dt=1e-3):
    """Kinematic loop R_s' = R_s hat(omega_sp), omega_d = 0, from R_d = R_s exp(xi0)."""
    fb = companion.RateAttitudeFeedback(k, RATE_MAX)
    q_b = so3.matrix_to_quat(so3.Rz(0.7) @ so3.Ry(-0.4))
    beta = -1.2
    q_d = so3.matrix_to_quat(companion.subplane_rotation(q_b, beta) @ so3.exp_so3(xi0))
    R_b = so3.quat_to_matrix(q_b)
    for _ in range(int(round(t_end / dt))):
        w = fb.rates(np.zeros(3), q_d, so3.matrix_to_quat(R_b), beta)
        # the subplane turns by w (RK2 midpoint); the body carries it, the joint angle held
        R_half = R_b @ so3.Ry(beta) @ so3.exp_so3(0.5 * w * dt) @ so3.Ry(beta).T
        w = fb.rates(np.zeros(3), q_d, so3.matrix_to_quat(R_half), beta)
        R_b = R_b @ so3.Ry(beta) @ so3.exp_so3(w * dt) @ so3.Ry(beta).T
    return so3.log_so3((R_b @ so3.Ry(beta)).T @ so3.quat_to_matrix(q_d))


def test_closed_loop_attitude_error_decays_at_the_gains():
    """The closed loop converges at the gains.

    Equal gains: the error keeps its axis and decays as exp(-k t) (closed form); the hinged
    gains: the norm decays at least as fast as with the smallest gain.
    """
    xi0 = np.array([0.3, -0.2, 0.25])
    np.testing.assert_allclose(_fly(np.full(3, 3.0), xi0, 1.0), xi0 * math.exp(-3.0), atol=1e-6)
    err = _fly(K, xi0, 1.0)
    assert np.linalg.norm(err) <= np.linalg.norm(xi0) * math.exp(-K.min() * 1.0) * 1.05
    assert np.linalg.norm(_fly(K, xi0, 3.0)) < 1e-2 * np.linalg.norm(xi0)


def _fed(shaper, order, stamp, q_b, beta, cmds):
    """Feed one step's attitude, joints and commands in ``order``; returns the released ones."""
    out = []
    for item in order:
        if item == 'att':
            out += shaper.attitude(stamp, q_b)
        elif item == 'joint':
            out += shaper.joints(stamp, beta)
        else:
            out += shaper.command(item, stamp, cmds[item])
    return out


def test_each_command_is_shaped_with_the_measurement_of_its_stamp_whatever_the_order():
    fb = companion.RateAttitudeFeedback(K, RATE_MAX)
    rng = np.random.default_rng(3)
    steps = []
    for k in range(4):
        q_b = so3.matrix_to_quat(so3.exp_so3(rng.normal(0.0, 0.5, 3)))
        beta = rng.normal(0.0, 0.5, 2)
        cmds = {i: _cmd(so3.matrix_to_quat(so3.exp_so3(rng.normal(0.0, 0.5, 3))),
                        rng.normal(0.0, 0.5, 3), subplane=i, t=k * 0.005) for i in (1, 2)}
        steps.append((k * 5_000_000, q_b, beta, cmds))
    for order in itertools.permutations(['att', 'joint', 1, 2]):
        shaper = companion.CompanionShaper(fb)
        for stamp, q_b, beta, cmds in steps:
            out = dict(_fed(shaper, order, stamp, q_b, beta, cmds))
            assert sorted(out) == [1, 2], order   # both released within their step
            for i in (1, 2):
                expect = fb.rates(cmds[i].omega_d, cmds[i].q_d, q_b, beta[i - 1])
                np.testing.assert_allclose(out[i].omega_d, expect, atol=1e-12)
        assert not shaper.held and shaper.superseded == 0


def test_a_held_command_goes_out_with_a_newer_measurement_and_the_newest_replaces_it():
    fb = companion.RateAttitudeFeedback(K, RATE_MAX)
    shaper = companion.CompanionShaper(fb)
    level = [0.0, 0.0, 0.0, 1.0]
    assert shaper.command(1, 10, _cmd(level)) == []          # no measurement yet: held
    assert shaper.command(1, 20, _cmd(level, t=0.02)) == []  # newer replaces it
    assert shaper.superseded == 1
    assert shaper.attitude(30, level) == []               # half a measurement
    out = shaper.joints(30, [0.2, -0.1])                  # stamp 20's never came: stamp 30's
    assert [i for i, _ in out] == [1] and out[0][1].t == 0.02
    np.testing.assert_allclose(out[0][1].omega_d, fb.rates(np.zeros(3), level, level, 0.2))
    # a late command (stamp 25 < newest 30) without its own measurement: the newest one
    assert [i for i, _ in shaper.command(1, 25, _cmd(level))] == [1]


def test_unshaped_subplanes_and_an_inactive_shaper_pass_commands_through():
    fb = companion.RateAttitudeFeedback(K, RATE_MAX)
    shaper = companion.CompanionShaper(fb, subplanes=[2])
    cmd = _cmd([0.0, 0.0, 0.0, 1.0])
    assert shaper.command(1, 5, cmd) == [(1, cmd)]
    off = companion.CompanionShaper(None)
    assert not off.active and off.command(2, 5, cmd) == [(2, cmd)]
    assert off.attitude(5, cmd.q_d) == []


def test_configuration_selects_the_rates_thrust_subplanes_and_checks_the_keys():
    cfg = config_from_tree({'rate_feedback': True, 'rate_feedback_k': [1.0, 2.0, 3.0],
                            'subplane1': {'profile': 'rates_thrust', 'hover_thrust_n': 18.0},
                            'subplane2': {'profile': 'attitude_thrust', 'hover_thrust_n': 18.0}})
    shaper = companion.shaper_from_config(cfg)
    assert shaper.subplanes == {1}
    np.testing.assert_allclose(shaper.feedback.k, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(shaper.feedback.rate_max, np.radians([220.0, 220.0, 200.0]))
    assert not companion.shaper_from_config(config_from_tree(
        {'subplane1': {'profile': 'rates_thrust', 'hover_thrust_n': 18.0},
         'subplane2': {'hover_thrust_n': 18.0}})).active
    for key, value in (('rate_feedback_k', [1.0, -2.0, 3.0]), ('rate_feedback_k', [1.0, 2.0]),
                       ('rate_feedback_max', [1.0, 0.0, 1.0]), ('rate_feedback', 'yes'),
                       ('rate_feedback_max', [math.nan, 1.0, 1.0])):
        with pytest.raises(ConfigError, match=key):
            config_from_tree({key: value, 'subplane1': {'hover_thrust_n': 18.0},
                              'subplane2': {'hover_thrust_n': 18.0}})
