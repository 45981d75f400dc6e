"""``mavlink_odometry``: the centre autopilot's ODOMETRY -> nav_msgs/Odometry (issue 15)."""

import math

import numpy as np
import pytest

pytest.importorskip('nav_msgs.msg')
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from paduav_control.bridge.frames import odometry_fields  # noqa: E402
from paduav_control.nodes.mavlink_odometry import odometry_message  # noqa: E402


def _wire(p, q, v, w, pose_var, twist_var, usec=1_235_000):
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)
    f = odometry_fields(p, q, v, w, np.diag(pose_var), np.diag(twist_var))
    msg = mav.odometry_encode(usec, 1, 12, *map(float, f[0]), [float(c) for c in f[1]],
                              *map(float, f[2]), *map(float, f[3]), [float(c) for c in f[4]],
                              [float(c) for c in f[5]], 0, 3, 100)
    return mavlink2.MAVLink(None).parse_buffer(msg.pack(mav))[0]


def test_odometry_round_trip_through_the_wire():
    """A ROS sample sent as ODOMETRY comes back as itself (float32), stamped time_usec."""
    rng = np.random.default_rng(4)
    for _ in range(50):
        p, v, w = rng.normal(0, 2, 3), rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        pose_var = rng.uniform(1e-6, 1e-2, 6)
        twist_var = rng.uniform(1e-6, 1e-2, 6)
        out = odometry_message(_wire(p, q, v, w, pose_var, twist_var))
        pp, po = out.pose.pose.position, out.pose.pose.orientation
        np.testing.assert_allclose([pp.x, pp.y, pp.z], p, atol=1e-6)
        assert abs(abs(float(np.dot([po.x, po.y, po.z, po.w], q))) - 1.0) < 1e-6
        tl, ta = out.twist.twist.linear, out.twist.twist.angular
        np.testing.assert_allclose([tl.x, tl.y, tl.z], v, atol=1e-6)
        np.testing.assert_allclose([ta.x, ta.y, ta.z], w, atol=1e-6)
        np.testing.assert_allclose(np.diag(np.reshape(out.pose.covariance, (6, 6))), pose_var,
                                   rtol=1e-6)
        np.testing.assert_allclose(np.diag(np.reshape(out.twist.covariance, (6, 6))),
                                   twist_var, rtol=1e-6)
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (1, 235_000_000)
        assert out.header.frame_id == 'world' and out.child_frame_id == 'base_link'


def test_non_finite_odometry_is_dropped():
    msg = _wire([math.nan, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0] * 3, [0.0] * 3, [1e-4] * 6,
                [1e-4] * 6)
    assert odometry_message(msg) is None
