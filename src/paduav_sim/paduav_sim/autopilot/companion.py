"""Companion-computer side of the deploy path: what the bridge adds to the setpoints it sends.

Two ROS-free transformations of a :class:`~paduav_control.core.types.SubplaneCommand`, applied
before the bridge's own :func:`paduav_control.bridge.setpoint.encode` (they change only fields
the bridge already sends, so current PX4 accepts the result):

:class:`RateAttitudeFeedback` (``rates_thrust``)
    The controller's ``omega_d`` is a feed-forward (the filtered derivative of R_0,d Ry(beta_d)):
    alone, the autopilot's rate loop integrates it open loop and every gyro bias and every
    disturbance accumulates into attitude drift. The companion closes the attitude loop itself,
    on the body odometry and the joint angles it already has:
    ``omega_sp = omega_d + K log(R_s^T R_d)``, ``R_s = R_b Ry(beta)`` (measured subplane attitude,
    FLU -> ENU), ``R_d`` = the command's ``q_d``, ``K = diag(k_attitude)`` [1/s], clipped to
    ``rate_max``. The autopilot's rate loop then only has to follow rates, and its heading
    offset does not enter at all (the error is formed in the ROS world frame).

:class:`HeadingAlignment` (``attitude_thrust``)
    Each autopilot holds ``q_d`` in its own estimator's frame; an estimator heading that differs
    from the ROS world heading by ``psi_i`` makes subplane ``i`` hold ``q_d`` rotated by
    ``-psi_i``, and two different offsets twist the two subplanes against each other through
    the frame. The companion estimates ``psi_i`` from the autopilot's ATTITUDE_QUATERNION and
    the odometry's subplane attitude (``R_off = R_ap R_s^T``, its rotation about the world
    vertical, low-passed) and sends ``Rz(psi_i) R_d`` instead.
"""

import math

import numpy as np

from paduav_control.core import so3
from paduav_control.core.types import SubplaneCommand


def command_with(cmd, **changes):
    """A plain :class:`SubplaneCommand` with ``cmd``'s fields and ``changes`` applied."""
    fields = {'subplane': cmd.subplane, 'thrust': float(cmd.thrust),
              'torque': np.asarray(cmd.torque, dtype=float), 'beta_d': float(cmd.beta_d),
              'beta_dot_d': float(cmd.beta_dot_d), 'q_d': np.asarray(cmd.q_d, dtype=float),
              'omega_d': np.asarray(cmd.omega_d, dtype=float), 'saturated': bool(cmd.saturated),
              't': float(cmd.t)}
    fields.update(changes)
    return SubplaneCommand(**fields)


def subplane_rotation(q_body, beta):
    """Subplane attitude ``R_b Ry(beta)`` (3, 3), FLU -> ENU, of a body attitude (x, y, z, w)."""
    return so3.quat_to_matrix(q_body) @ so3.Ry(beta)


class RateAttitudeFeedback:
    """Companion attitude loop for ``rates_thrust`` (see the module docstring).

    Parameters
    ----------
    k_attitude : (3,) attitude gains [1/s] about subplane FLU x, y, z
    rate_max : (3,) rate clip [rad/s]
    """

    def __init__(self, k_attitude, rate_max):
        self.k = np.asarray(k_attitude, dtype=float)
        self.rate_max = np.asarray(rate_max, dtype=float)

    def shape(self, cmd, q_body, beta):
        """A copy of ``cmd`` whose ``omega_d`` [rad/s; subplane FLU] has the feedback added.

        ``q_body`` (4,) is the measured body attitude (x, y, z, w), ``beta`` the measured joint
        angle of the command's subplane [rad].
        """
        R_s = subplane_rotation(q_body, beta)
        e = so3.log_so3(R_s.T @ so3.quat_to_matrix(np.asarray(cmd.q_d, dtype=float)))
        omega = np.clip(np.asarray(cmd.omega_d, dtype=float) + self.k * e,
                        -self.rate_max, self.rate_max)
        return command_with(cmd, omega_d=omega)


class HeadingAlignment:
    """Estimate of one autopilot's heading offset and the re-aimed attitude setpoint.

    Parameters
    ----------
    tau : time constant [s] of the offset's low-pass
    """

    def __init__(self, tau=1.0):
        self.tau = float(tau)
        self.psi = None

    def observe(self, R_autopilot, R_subplane, dt):
        """Update the offset from the autopilot's reported attitude and the odometry's (ENU)."""
        R_off = R_autopilot @ R_subplane.T
        psi = math.atan2(R_off[1, 0] - R_off[0, 1], R_off[0, 0] + R_off[1, 1])
        if self.psi is None:
            self.psi = psi
        else:
            a = min(1.0, dt / self.tau) if self.tau > 0.0 else 1.0
            self.psi = self.psi + a * so3.wrap_pi(psi - self.psi)
        return self.psi

    def shape(self, cmd):
        """A copy of ``cmd`` with ``q_d`` rotated into the autopilot's heading frame."""
        if self.psi is None:
            return cmd
        R_d = so3.Rz(self.psi) @ so3.quat_to_matrix(np.asarray(cmd.q_d, dtype=float))
        return command_with(cmd, q_d=so3.matrix_to_quat(R_d))
