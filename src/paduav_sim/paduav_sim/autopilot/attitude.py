"""PX4's multicopter attitude loop (quaternion error, reduced yaw weight, rate limits).

Source: PX4-Autopilot ``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp``
(v1.14 form, ``AttitudeControl::update``; newer trees add a reference model in front of the
same law) and ``mc_att_control_main.cpp`` (MC_*_P, MC_YAW_WEIGHT, MC_*RATE_MAX, the attitude
setpoint's ``yaw_sp_move_rate`` fed forward). Frames as in the firmware: attitude FRD -> NED;
quaternions here are (x, y, z, w) like everywhere in the stack.

The law, with ``q`` the estimated and ``q_d`` the desired attitude:

1. reduced attitude: ``q_red`` turns the current thrust axis ``z`` onto the desired one
   ``z_d`` by the shortest rotation, ``q_red = Q(z, z_d) q`` (world frame);
2. yaw weight: the remaining rotation ``q_mix = q_red^-1 q_d`` is a pure rotation about z;
   its angle is scaled by ``w = MC_YAW_WEIGHT`` and ``q_d' = q_red q_mix^w``;
3. error ``e = 2 sign(qe_w) vec(qe)``, ``qe = q^-1 q_d'`` (body frame), rates
   ``omega_sp = K e`` with ``K = (MC_ROLL_P, MC_PITCH_P, MC_YAW_P / w)`` (PX4 divides the yaw
   gain by the weight so that the yaw response is that of MC_YAW_P);
4. yaw-rate feed-forward ``omega_sp += yawspeed R^T e_z`` (world yaw rate in body axes);
5. each axis clipped to +-MC_*RATE_MAX.

Because the error is ``sin(angle / 2)`` of the shortest rotation (``canonical``), the loop
never unwinds: an error of 350 deg turns 10 deg the short way.
"""

import math

import numpy as np

from paduav_control.bridge.frames import quat_multiply
from paduav_control.core import so3


def quat_conj(q):
    """Inverse of a unit quaternion (x, y, z, w)."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quat_canonical(q):
    """``q`` or ``-q``, whichever has w >= 0 (PX4 ``Quaternion::canonical``)."""
    return -q if q[3] < 0.0 else q


def quat_between(src, dst):
    """Shortest rotation (x, y, z, w) taking the direction ``src`` onto ``dst``.

    PX4's ``Quatf(v1, v2)`` constructor, including its choice of axis for opposite vectors.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    cr = np.cross(src, dst)
    dt = float(src @ dst)
    if np.linalg.norm(cr) < 1e-6 and dt < 0.0:
        a = np.abs(src)
        if a[0] < a[1]:
            axis = np.array([1.0, 0.0, 0.0]) if a[0] < a[2] else np.array([0.0, 0.0, 1.0])
        else:
            axis = np.array([0.0, 1.0, 0.0]) if a[1] < a[2] else np.array([0.0, 0.0, 1.0])
        q = np.array([*np.cross(src, axis), 0.0])
    else:
        q = np.array([cr[0], cr[1], cr[2], dt + math.sqrt((src @ src) * (dst @ dst))])
    return q / np.linalg.norm(q)


def quat_z_axis(q):
    """Third column of the rotation of ``q`` (the body z axis in the world frame)."""
    x, y, z, w = q
    return np.array([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])


class AttitudeControl:
    """The attitude loop of one flight controller.

    Parameters
    ----------
    p_gain : (3,) MC_ROLL_P, MC_PITCH_P, MC_YAW_P [1/s]
    yaw_weight : MC_YAW_WEIGHT in [0, 1]
    rate_limit : (3,) MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX [rad/s]
    """

    def __init__(self, p_gain, yaw_weight, rate_limit):
        self.set_gains(p_gain, yaw_weight, rate_limit)

    def set_gains(self, p_gain, yaw_weight, rate_limit):
        """``setProportionalGain`` (yaw gain divided by the weight) and ``setRateLimit``."""
        p = np.array(p_gain, dtype=float)
        w = min(max(float(yaw_weight), 0.0), 1.0)
        if w > 1e-4:
            p[2] /= w
        self.p_gain = p
        self.yaw_weight = w
        self.rate_limit = np.array(rate_limit, dtype=float)

    def update(self, q, q_d, yawspeed_ff=math.nan):
        """Body rate setpoint [rad/s; FRD] from the attitude ``q`` and the setpoint ``q_d``.

        Parameters
        ----------
        q, q_d : (4,) attitudes FRD -> NED, (x, y, z, w), unit
        yawspeed_ff : world yaw rate feed-forward [rad/s] (NaN: none)
        """
        q = np.asarray(q, dtype=float)
        q_d = np.asarray(q_d, dtype=float)
        e_z, e_z_d = quat_z_axis(q), quat_z_axis(q_d)
        q_red = quat_between(e_z, e_z_d)
        if abs(q_red[0]) > 1.0 - 1e-5 or abs(q_red[1]) > 1.0 - 1e-5:
            # thrust axes opposite: full attitude control already yields the right yaw
            q_red = q_d
        else:
            q_red = quat_multiply(q_red, q)
        q_mix = quat_canonical(quat_multiply(quat_conj(q_red), q_d))
        cw = min(max(q_mix[3], -1.0), 1.0)
        sz = min(max(q_mix[2], -1.0), 1.0)
        w = self.yaw_weight
        q_dp = quat_multiply(q_red, np.array([0.0, 0.0, math.sin(w * math.asin(sz)),
                                              math.cos(w * math.acos(cw))]))
        qe = quat_canonical(quat_multiply(quat_conj(q), q_dp))
        rate_sp = self.p_gain * (2.0 * qe[0:3])
        if math.isfinite(yawspeed_ff):
            rate_sp = rate_sp + so3.quat_to_matrix(q).T @ np.array([0.0, 0.0, yawspeed_ff])
        return np.clip(rate_sp, -self.rate_limit, self.rate_limit)
