"""The centre flight controller's body estimate as MAVLink ODOMETRY, and back (issue 15 item 3).

On the vehicle a flight controller in the centre of the frame estimates the body's state and
sends it as ODOMETRY (#331, ``common.xml``); the companion converts it into ``/paduav/odom``
(nav_msgs/Odometry, ENU/FLU). These two ROS-free functions are both ends of that conversion, as
PX4's ODOMETRY stream fills the message (``src/modules/mavlink/streams/ODOMETRY.hpp``):

- ``frame_id`` MAV_FRAME_LOCAL_NED: position ``x, y, z`` [m] NED and ``q`` (w, x, y, z) FRD -> NED;
- ``child_frame_id`` MAV_FRAME_BODY_FRD: velocity ``vx, vy, vz`` [m/s] and rates
  ``rollspeed, pitchspeed, yawspeed`` [rad/s] in the body FRD frame;
- ``pose_covariance`` (x, y, z, roll, pitch, yaw) and ``velocity_covariance``
  (vx, vy, vz, rollspeed, pitchspeed, yawspeed): the upper-right triangle of each 6 x 6
  matrix, row by row (21 floats); NaN in the first element means unknown.

Frame conversions are the bridge's (:mod:`paduav_control.bridge.frames`); covariances are
rotated with the same fixed matrices, ``C' = T C T^T``.
"""

import math

import numpy as np

from paduav_control.bridge import frames
from paduav_control.core import so3
from paduav_control.core.types import BodyState

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12
MAV_ESTIMATOR_TYPE_VIO = 3

_IU = np.triu_indices(6)


def _blockdiag(a, b):
    out = np.zeros((6, 6))
    out[0:3, 0:3], out[3:6, 3:6] = a, b
    return out


#: position ENU -> NED with rotation-vector FLU -> FRD; body velocity and rates FLU -> FRD
T_POSE = _blockdiag(frames.T_NED_ENU, frames.T_FLU_FRD)
T_TWIST = _blockdiag(frames.T_FLU_FRD, frames.T_FLU_FRD)


def pack_covariance(C):
    """Upper-right triangle (21,) of a symmetric 6 x 6 covariance, row by row."""
    C = np.asarray(C, dtype=float)
    if C.shape != (6, 6):
        raise ValueError(f'covariance must be 6 x 6, got {C.shape}')
    return C[_IU].tolist()


def unpack_covariance(u):
    """Symmetric 6 x 6 covariance of a 21-float upper triangle (NaN first entry: all NaN)."""
    u = np.asarray(u, dtype=float)
    if u.shape != (21,):
        raise ValueError(f'covariance triangle must have 21 entries, got {u.shape}')
    if math.isnan(u[0]):
        return np.full((6, 6), math.nan)
    C = np.zeros((6, 6))
    C[_IU] = u
    return C + np.triu(C, 1).T


def odometry_fields(state, time_usec, pose_cov=None, twist_cov=None):
    """ODOMETRY fields (a dict for ``MAVLink.odometry_encode``) of a body state.

    Parameters
    ----------
    state : BodyState (p, v world ENU; q FLU -> ENU (x, y, z, w); omega body FLU)
    time_usec : timestamp [us]
    pose_cov, twist_cov : (6, 6) covariances in the ROS frames (position ENU and rotation
        vector about FLU; body-FLU velocity and rates), or None (sent as unknown)

    Raises
    ------
    ValueError
        On a non-finite state (nothing is sent from a broken estimate).
    """
    vals = np.concatenate([state.p, state.v, state.q, state.omega]).astype(float)
    if not np.all(np.isfinite(vals)):
        raise ValueError('odometry: non-finite body state')
    R = so3.quat_to_matrix(frames.quat_normalize(state.q))
    p = frames.vec_enu_to_ned(state.p)
    v = frames.vec_flu_to_frd(R.T @ np.asarray(state.v, dtype=float))
    w = frames.vec_flu_to_frd(state.omega)
    unknown = [math.nan] + [0.0] * 20

    def cov(C, T):
        return unknown if C is None else pack_covariance(T @ np.asarray(C, float) @ T.T)
    return {
        'time_usec': int(time_usec), 'frame_id': MAV_FRAME_LOCAL_NED,
        'child_frame_id': MAV_FRAME_BODY_FRD,
        'x': float(p[0]), 'y': float(p[1]), 'z': float(p[2]),
        'q': [float(c) for c in frames.mavlink_q_from_ros(state.q)],
        'vx': float(v[0]), 'vy': float(v[1]), 'vz': float(v[2]),
        'rollspeed': float(w[0]), 'pitchspeed': float(w[1]), 'yawspeed': float(w[2]),
        'pose_covariance': cov(pose_cov, T_POSE), 'velocity_covariance': cov(twist_cov, T_TWIST),
        'reset_counter': 0, 'estimator_type': MAV_ESTIMATOR_TYPE_VIO, 'quality': 100,
    }


def state_from_odometry(msg):
    """Body state (ENU/FLU) and covariances of an ODOMETRY message (or its field dict).

    Returns
    -------
    state : BodyState with p, v (world ENU), q (FLU -> ENU), omega (body FLU); beta untouched
        (zeros), ``t`` from ``time_usec``
    pose_cov, twist_cov : (6, 6) in the ROS frames (NaN when unknown)

    Raises
    ------
    ValueError
        On frames other than LOCAL_NED / BODY_FRD or non-finite values.
    """
    get = msg.get if isinstance(msg, dict) else (lambda k: getattr(msg, k))
    if get('frame_id') != MAV_FRAME_LOCAL_NED or get('child_frame_id') != MAV_FRAME_BODY_FRD:
        raise ValueError(f'odometry: unsupported frames {get("frame_id")}/'
                         f'{get("child_frame_id")} (expected LOCAL_NED / BODY_FRD)')
    vals = np.array([get(k) for k in ('x', 'y', 'z', 'vx', 'vy', 'vz', 'rollspeed',
                                      'pitchspeed', 'yawspeed')] + list(get('q')), dtype=float)
    if not np.all(np.isfinite(vals)):
        raise ValueError('odometry: non-finite field')
    q = frames.ros_q_from_mavlink(get('q'))
    R = so3.quat_to_matrix(q)
    v_body = frames.vec_frd_to_flu(vals[3:6])
    state = BodyState(p=frames.vec_ned_to_enu(vals[0:3]), v=R @ v_body, q=q,
                      omega=frames.vec_frd_to_flu(vals[6:9]), t=1e-6 * get('time_usec'))
    pose = unpack_covariance(get('pose_covariance'))
    twist = unpack_covariance(get('velocity_covariance'))
    # T_POSE and T_TWIST are their own inverses (T^T = T^-1 = T for these half turns/swaps)
    return state, T_POSE.T @ pose @ T_POSE, T_TWIST.T @ twist @ T_TWIST
