"""ODOMETRY <-> nav_msgs/Odometry conversions of ``bridge.frames`` (issue 15, item 3)."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np

from paduav_control.bridge import frames
from paduav_control.core import so3

finite = st.floats(-50.0, 50.0, allow_nan=False)
vec = st.tuples(finite, finite, finite).map(np.array)
quat = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 4).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(lambda q: np.array(q) / np.linalg.norm(q))


@settings(max_examples=300, deadline=None)
@given(vec, quat, vec, vec)
def test_odometry_round_trip(p, q, v, w):
    """ROS -> MAVLink -> ROS is the identity (the quaternion up to sign)."""
    back = frames.odometry_from_mavlink(*frames.odometry_to_mavlink(p, q, v, w))
    np.testing.assert_allclose(back[0], p, atol=1e-12)
    assert abs(abs(float(np.dot(back[1], q))) - 1.0) < 1e-12
    np.testing.assert_allclose(back[2], v, atol=1e-12)
    np.testing.assert_allclose(back[3], w, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(vec, quat, vec)
def test_world_velocity_is_the_same_vector_in_both_conventions(p, q, v):
    """R v (world velocity) from either side's attitude and body velocity is one vector."""
    p_ned, q_ned, v_frd, _ = frames.odometry_to_mavlink(p, q, v, np.zeros(3))
    world_enu = so3.quat_to_matrix(q) @ v
    world_ned = so3.quat_to_matrix(frames.wxyz_to_xyzw(q_ned)) @ v_frd
    np.testing.assert_allclose(frames.vec_ned_to_enu(world_ned), world_enu, atol=1e-9)


def test_closed_form_level_heading_east():
    """Level, nose east (ENU yaw 0) is NED yaw +90 deg; 1 m north, 2 m up is (1, 0, -2) NED."""
    p_ned, q, v_frd, w_frd = frames.odometry_to_mavlink(
        [0.0, 1.0, 2.0], [0.0, 0.0, 0.0, 1.0], [1.0, 0.5, 0.2], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(p_ned, [1.0, 0.0, -2.0])
    assert math.isclose(frames.yaw_of(frames.wxyz_to_xyzw(q)), math.pi / 2, abs_tol=1e-12)
    np.testing.assert_allclose(v_frd, [1.0, -0.5, -0.2])
    np.testing.assert_allclose(w_frd, [0.1, -0.2, -0.3])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=36, max_size=36))
def test_covariance_round_trip(values):
    """URT packing and the frame change both invert; positive definiteness is kept."""
    a = np.array(values).reshape(6, 6)
    c = a @ a.T + 1e-3 * np.eye(6)
    np.testing.assert_allclose(frames.covariance_from_urt(frames.covariance_to_urt(c)), c)
    for t in (frames.T_NED_ENU, frames.T_FLU_FRD):
        c2 = frames.covariance_between(c, t)
        np.testing.assert_allclose(frames.covariance_between(c2, t), c, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(c2) > 0.0)
        np.testing.assert_allclose(np.trace(c2), np.trace(c), rtol=1e-12)


def test_odometry_round_trip_through_mavlink_bytes_with_full_covariances():
    """ROS sample -> ODOMETRY fields -> packed MAVLink 2 -> parsed -> the sample (float32)."""
    from pymavlink.dialects.v20 import common as mavlink2
    rng = np.random.default_rng(7)
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
    parser = mavlink2.MAVLink(None)
    for _ in range(200):
        p, v, w = rng.normal(0, 3, 3), rng.normal(0, 1, 3), rng.normal(0, 2, 3)
        q = frames.quat_normalize(rng.normal(size=4))
        A = rng.normal(size=(6, 6))
        pose_cov, twist_cov = A @ A.T, np.diag(rng.uniform(0.01, 1.0, 6))
        f = frames.odometry_fields(p, q, v, w, pose_cov, twist_cov)
        buf = mav.odometry_encode(123, 1, 12, *map(float, f[0]), [float(c) for c in f[1]],
                                  *map(float, f[2]), *map(float, f[3]),
                                  [float(c) for c in f[4]], [float(c) for c in f[5]],
                                  0, 3, 100).pack(mav)
        msg = parser.decode(bytearray(buf))
        back = frames.odometry_from_mavlink([msg.x, msg.y, msg.z], list(msg.q),
                                            [msg.vx, msg.vy, msg.vz],
                                            [msg.rollspeed, msg.pitchspeed, msg.yawspeed])
        tol = dict(rtol=1e-5, atol=1e-5)       # float32 on the wire
        np.testing.assert_allclose(back[0], p, **tol)
        assert so3.quat_geodesic_error(back[1], q) < 1e-5
        np.testing.assert_allclose(back[2], v, **tol)
        np.testing.assert_allclose(back[3], w, **tol)
        pc = frames.covariance_between(frames.covariance_from_urt(msg.pose_covariance),
                                       frames.T_NED_ENU)
        tc = frames.covariance_between(frames.covariance_from_urt(msg.velocity_covariance),
                                       frames.T_FLU_FRD)
        np.testing.assert_allclose(pc, pose_cov, **tol)
        np.testing.assert_allclose(tc, twist_cov, **tol)


def test_unknown_covariance_is_sent_as_nan_first():
    f = frames.odometry_fields(np.zeros(3), [0.0, 0.0, 0.0, 1.0], np.zeros(3), np.zeros(3))
    assert math.isnan(f[4][0]) and math.isnan(f[5][0]) and not np.any(f[4][1:])
