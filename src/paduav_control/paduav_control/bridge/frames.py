"""ENU/FLU <-> NED/FRD conversions: the only place in the stack where NED/FRD exists.

ROS side (``docs/conventions.md``): world ENU, body and subplane FLU, quaternions ``(x, y, z, w)``
mapping the body frame to the world frame. MAVLink side: local frame NED, body frame FRD,
quaternions ``(w, x, y, z)`` mapping FRD to NED (the ``q`` of SET_ATTITUDE_TARGET and
ATTITUDE_QUATERNION).

The two world frames differ by the fixed rotation ``T_ned_enu`` (swap x and y, negate z), the two
body frames by ``T_flu_frd = diag(1, -1, -1)`` (a half turn about x). Hence

    R_ned_frd = T_ned_enu R_enu_flu T_flu_frd.

Only numpy is used, so this module runs on the companion computer without SciPy.
"""

import math

import numpy as np

from paduav_control.core import so3

#: Rotation matrix ENU -> NED (maps ENU coordinates of a vector to NED coordinates); symmetric.
T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Rotation matrix FRD -> FLU (and FLU -> FRD): half turn about x.
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])

_S = math.sqrt(0.5)
#: T_NED_ENU as a quaternion (x, y, z, w): half turn about (1, 1, 0)/sqrt(2).
Q_NED_ENU = np.array([_S, _S, 0.0, 0.0])
#: T_FLU_FRD as a quaternion (x, y, z, w): half turn about x.
Q_FLU_FRD = np.array([1.0, 0.0, 0.0, 0.0])


def quat_multiply(a, b):
    """Hamilton product ``a * b`` of quaternions in (x, y, z, w) order.

    Parameters
    ----------
    a, b : array_like, shape (4,)
        Quaternions (x, y, z, w).

    Returns
    -------
    numpy.ndarray, shape (4,)
        The product, (x, y, z, w).
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_normalize(q):
    """Return ``q`` (x, y, z, w) scaled to unit norm with w >= 0; raise on zero or non-finite."""
    q = np.asarray(q, dtype=float)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f'quaternion {q!r} cannot be normalised')
    q = q / n
    return -q if q[3] < 0.0 else q


def quat_to_matrix(q):
    """Rotation matrix (3,3) of the quaternion ``q`` (x, y, z, w), validated and normalised.

    The conversion itself is :func:`paduav_control.core.so3.quat_to_matrix` (one tested
    module for every quaternion in the stack).
    """
    return so3.quat_to_matrix(quat_normalize(q))


def matrix_to_quat(r):
    """Unit quaternion (x, y, z, w), ``w >= 0``, of the rotation matrix ``r`` (core's)."""
    return so3.matrix_to_quat(np.asarray(r, dtype=float))


def vec_enu_to_ned(v):
    """World vector ENU -> NED: ``(e, n, u) -> (n, e, -u)`` [any unit]."""
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def vec_ned_to_enu(v):
    """World vector NED -> ENU: ``(n, e, d) -> (e, n, -d)`` [any unit]."""
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def vec_flu_to_frd(v):
    """Body vector FLU -> FRD: ``(x, y, z) -> (x, -y, -z)`` (rates rad/s, torques N m, ...)."""
    v = np.asarray(v, dtype=float)
    return np.array([v[0], -v[1], -v[2]])


def vec_frd_to_flu(v):
    """Body vector FRD -> FLU: ``(x, y, z) -> (x, -y, -z)``."""
    return vec_flu_to_frd(v)


def quat_enu_flu_to_ned_frd(q_xyzw):
    """Attitude FLU -> ENU (x, y, z, w) to attitude FRD -> NED (x, y, z, w).

    ``q_ned_frd = Q_NED_ENU * q_enu_flu * Q_FLU_FRD``.
    """
    q = quat_normalize(q_xyzw)
    return quat_normalize(quat_multiply(quat_multiply(Q_NED_ENU, q), Q_FLU_FRD))


def quat_ned_frd_to_enu_flu(q_xyzw):
    """Attitude FRD -> NED (x, y, z, w) to attitude FLU -> ENU (x, y, z, w) (inverse of above)."""
    q = quat_normalize(q_xyzw)
    # Q_NED_ENU and Q_FLU_FRD are half turns: each is its own inverse up to sign.
    return quat_normalize(quat_multiply(quat_multiply(Q_NED_ENU, q), Q_FLU_FRD))


def xyzw_to_wxyz(q):
    """Reorder (x, y, z, w) -> (w, x, y, z) (MAVLink order)."""
    return np.array([q[3], q[0], q[1], q[2]], dtype=float)


def wxyz_to_xyzw(q):
    """Reorder (w, x, y, z) (MAVLink order) -> (x, y, z, w)."""
    return np.array([q[1], q[2], q[3], q[0]], dtype=float)


def mavlink_q_from_ros(q_enu_flu_xyzw):
    """ROS attitude (FLU -> ENU, x y z w) to the MAVLink ``q`` field (FRD -> NED, w x y z)."""
    return xyzw_to_wxyz(quat_enu_flu_to_ned_frd(q_enu_flu_xyzw))


def ros_q_from_mavlink(q_ned_frd_wxyz):
    """MAVLink ``q`` (FRD -> NED, w x y z) to ROS attitude (FLU -> ENU, x y z w)."""
    return quat_ned_frd_to_enu_flu(wxyz_to_xyzw(q_ned_frd_wxyz))


def yaw_of(q_xyzw):
    """ZYX yaw [rad] of a rotation given as quaternion (x, y, z, w), about the frame's own z."""
    r = quat_to_matrix(q_xyzw)
    return math.atan2(r[1, 0], r[0, 0])


def level_attitude_ned(yaw_ned):
    """Level attitude FRD -> NED with the given NED yaw [rad] (clockwise from north), (x,y,z,w)."""
    return np.array([0.0, 0.0, math.sin(0.5 * yaw_ned), math.cos(0.5 * yaw_ned)])


def rotation_angle(r):
    """Angle [rad, in [0, pi]] of the rotation matrix ``r``."""
    c = 0.5 * (float(np.trace(r)) - 1.0)
    return math.acos(max(-1.0, min(1.0, c)))


def ry(beta):
    """Rotation about +y by ``beta`` [rad]."""
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def joint_angle_estimate(q_world_body, q_world_subplane):
    """Estimate the joint angle beta from the body and subplane attitudes.

    ``R_rel = R_body^T R_subplane`` should be ``Ry(beta)`` (``docs/conventions.md``). Real
    estimates also carry rotation about the other axes (hinge play, a yaw offset between the two
    estimators' headings, misalignment of the autopilot board). The estimate is the rotation about
    y closest to ``R_rel`` in the Frobenius norm, ``beta = atan2(R02 - R20, R00 + R22)``, which is
    exact for a pure y rotation and ignores the off-axis part to first order; the angle of the
    remaining rotation ``Ry(beta)^T R_rel`` is returned so that callers can flag it.

    Parameters
    ----------
    q_world_body : array_like, shape (4,)
        Body attitude, FLU -> ENU, (x, y, z, w).
    q_world_subplane : array_like, shape (4,)
        Subplane attitude, FLU -> ENU, (x, y, z, w).

    Returns
    -------
    beta : float
        Joint angle [rad], in (-pi, pi].
    off_axis : float
        Angle [rad] of the rotation not about the hinge axis.
    """
    r_rel = quat_to_matrix(q_world_body).T @ quat_to_matrix(q_world_subplane)
    beta = math.atan2(r_rel[0, 2] - r_rel[2, 0], r_rel[0, 0] + r_rel[2, 2])
    off_axis = rotation_angle(ry(beta).T @ r_rel)
    return beta, off_axis


# --------------------------------------------------------------------------- odometry
def odometry_to_mavlink(p_enu, q_enu_flu, v_flu, w_flu):
    """ROS odometry -> the fields of a MAVLink ODOMETRY (issue 15: the centre autopilot).

    Parameters
    ----------
    p_enu : (3,) position [m; world ENU]
    q_enu_flu : (4,) attitude FLU -> ENU (x, y, z, w)
    v_flu, w_flu : (3,) linear [m/s] and angular [rad/s] velocity in the body frame FLU
        (nav_msgs/Odometry's twist, REP-105)

    Returns
    -------
    p_ned : (3,) position [m; MAV_FRAME_LOCAL_NED]
    q : (4,) attitude FRD -> NED (w, x, y, z), the ODOMETRY ``q``
    v_frd, w_frd : (3,) velocities in MAV_FRAME_BODY_FRD
    """
    return (vec_enu_to_ned(p_enu), mavlink_q_from_ros(q_enu_flu), vec_flu_to_frd(v_flu),
            vec_flu_to_frd(w_flu))


def odometry_from_mavlink(p_ned, q_wxyz, v_frd, w_frd):
    """The inverse of :func:`odometry_to_mavlink`: ``(p_enu, q_enu_flu xyzw, v_flu, w_flu)``."""
    return (vec_ned_to_enu(p_ned), ros_q_from_mavlink(q_wxyz), vec_frd_to_flu(v_frd),
            vec_frd_to_flu(w_frd))


def odometry_fields(p_enu, q_enu_flu, v_flu, w_flu, pose_cov=None, twist_cov=None):
    """The ODOMETRY fields of a ROS odometry sample (the centre autopilot's side).

    :func:`odometry_to_mavlink` plus the covariances: ``pose_cov`` (6, 6) of (position ENU,
    rotation vector about world ENU) and ``twist_cov`` (6, 6) of (linear, angular velocity
    body FLU), as nav_msgs/Odometry carries them, converted with :func:`covariance_between` and
    packed as 21-float upper-right triangles; None is sent as unknown (NaN first element).

    Returns
    -------
    (p_ned (3,), q (4,) FRD -> NED (w, x, y, z), v_frd (3,), w_frd (3,), pose_urt (21,),
    twist_urt (21,)): the ``x y z``, ``q``, ``vx vy vz``, rates and covariance fields with
    ``frame_id`` MAV_FRAME_LOCAL_NED and ``child_frame_id`` MAV_FRAME_BODY_FRD.
    """
    unknown = np.array([math.nan] + [0.0] * 20)

    def urt(c, t):
        return unknown if c is None else covariance_to_urt(covariance_between(c, t))
    return odometry_to_mavlink(p_enu, q_enu_flu, v_flu, w_flu) + (
        urt(pose_cov, T_NED_ENU), urt(twist_cov, T_FLU_FRD))


def covariance_from_urt(urt):
    """ODOMETRY's 21-element upper-right triangle (row-major) -> symmetric (6, 6) matrix."""
    c = np.zeros((6, 6))
    c[np.triu_indices(6)] = np.asarray(urt, dtype=float)
    return c + np.triu(c, 1).T


def covariance_to_urt(c):
    """Symmetric (6, 6) matrix -> ODOMETRY's 21-element upper-right triangle (row-major)."""
    return np.asarray(c, dtype=float)[np.triu_indices(6)]


def covariance_between(c, t):
    """(6, 6) covariance of a (translation, rotation) pair re-expressed by rotation ``t`` (3, 3).

    ``blkdiag(t, t) C blkdiag(t, t)^T``: ``t = T_NED_ENU`` for the pose (position and the
    rotation vector about world axes), ``T_FLU_FRD`` for the body twist. Both are their own
    inverse, so the same call converts either way.
    """
    b = np.zeros((6, 6))
    b[:3, :3] = b[3:, 3:] = t
    return b @ np.asarray(c, dtype=float) @ b.T
