"""Heading offset between an autopilot's estimator and the body odometry, and its correction.

Each autopilot applies an attitude setpoint in its own estimator's world frame, whose heading can
differ from the ROS world heading of ``/paduav/odom`` (magnetometer, EKF origin). Model: the
attitude the autopilot reports is ``R_ap = Rz(delta) R_s`` where ``R_s`` is the subplane's true
attitude in the ROS world (ENU) and ``delta`` [rad] the offset about world z (up).

The hinge axis is the body y axis and the subplane y axis alike (``R_s = R_b Ry(beta)`` keeps
``R_s e_y = R_b e_y``), so whatever beta is, ``R_ap e_y = Rz(delta) R_b e_y``: delta is the angle
from the horizontal projection of the body y axis to that of the autopilot's y axis. It is
defined while the hinge axis is not vertical (the PADUAV never rolls the body to 90 deg), and it
does not depend on beta, so it can be estimated in flight. A set-point ``q_d`` in the ROS world is
sent as ``Rz(delta) q_d`` (the same attitude, in the autopilot's frame); or, with
``heading_alignment: external_heading``, the autopilot is told ``Rz(-delta) R_ap`` (its own
roll and pitch with the body's heading) as an external heading and ``q_d`` is sent unrotated.
"""

import math

import numpy as np

from paduav_control.bridge import frames

MIN_HORIZONTAL = 0.5   # -, |horizontal part| of the y axes below this: no estimate (axis steep)


def offset_sample(q_body, q_ap):
    """One heading-offset measurement [rad] from body and autopilot attitudes (FLU -> ENU, xyzw).

    Returns NaN when either y axis is too close to vertical for a heading.
    """
    a = frames.quat_to_matrix(q_body)[:, 1]
    b = frames.quat_to_matrix(q_ap)[:, 1]
    na, nb = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
    if na < MIN_HORIZONTAL or nb < MIN_HORIZONTAL:
        return math.nan
    return math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])


def rz_quat(angle):
    """Rotation by ``angle`` [rad] about z as a quaternion (x, y, z, w)."""
    return np.array([0.0, 0.0, math.sin(0.5 * angle), math.cos(0.5 * angle)])


def to_autopilot_frame(q_ros, delta):
    """Attitude ``q_ros`` (FLU -> ENU, xyzw) in an autopilot world offset by ``delta`` [rad]."""
    return frames.quat_multiply(rz_quat(delta), q_ros)


class HeadingOffset:
    """Filtered heading offset of one autopilot (circular mean with time constant ``tau_s``).

    Parameters
    ----------
    tau_s : float
        Averaging time constant [s].
    min_samples : int
        Samples needed before the offset counts as known.
    stale_s : float
        Without a sample for this long [s] the offset is unknown again.
    """

    def __init__(self, tau_s=0.1, min_samples=10, stale_s=1.0):
        self.tau_s, self.min_samples, self.stale_s = tau_s, min_samples, stale_s
        self.reset()

    def reset(self):
        """Forget the estimate (e.g. after an autopilot reboot: a new estimator)."""
        self.c = self.s = 0.0
        self.samples = 0
        self.last_t = None

    def update(self, q_body, q_ap, now):
        """Add the measurement from the two attitudes at time ``now`` [s]; return it (or NaN)."""
        d = offset_sample(q_body, q_ap)
        if not math.isfinite(d):
            return d
        dt = 0.0 if self.last_t is None else max(now - self.last_t, 0.0)
        w = 1.0 if self.last_t is None else 1.0 - math.exp(-dt / self.tau_s)
        if self.samples < self.min_samples:
            w = max(w, 1.0 / (self.samples + 1))
        self.c += w * (math.cos(d) - self.c)
        self.s += w * (math.sin(d) - self.s)
        self.samples += 1
        self.last_t = now
        return d

    def known(self, now):
        """True when enough recent samples agree (their mean vector is not short)."""
        return (self.samples >= self.min_samples and self.last_t is not None
                and now - self.last_t <= self.stale_s and math.hypot(self.c, self.s) > 0.9)

    @property
    def offset(self):
        """Estimated offset [rad] (NaN before the first sample)."""
        return math.atan2(self.s, self.c) if self.samples else math.nan
