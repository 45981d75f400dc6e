"""Companion-computer attitude loop through the rates (``rate_feedback``, ``rates_thrust``).

ROS-free; applied by ``mavlink_bridge`` (the node feeds it ``/paduav/odom`` and
``/paduav/joint_states``) and by the in-process chain (``paduav_sim.autopilot.chain``) through
the same :class:`CompanionShaper`.

With ``rates_thrust`` the controller's ``omega_d`` is only a feed-forward (the filtered
derivative of R_0,d Ry(beta_d)): alone, the autopilot's rate loop integrates it open loop and
every gyro bias and every disturbance accumulates into attitude drift (docs/deploy_path.md:
case 1 loses the vertical, 35.8 deg). The companion closes the attitude loop itself, on the
body odometry and the joint angles it already has::

    omega_sp = omega_d + K log(R_s^T R_d),   R_s = R_b Ry(beta)

``R_s`` the measured subplane attitude (FLU -> ENU) from the body attitude ``R_b`` and the
joint angle ``beta`` (hinge = body y = subplane y), ``R_d`` the command's ``q_d``,
``K = diag(k)`` [1/s] about subplane FLU x, y, z, the sum clipped to ``rate_max`` [rad/s]. The
error is formed in the ROS world frame, so an autopilot's heading offset does not enter. For a
small error ``log(R_s^T R_d)`` is the rotation vector from the measured to the desired attitude
in subplane axes, so each axis is a proportional attitude loop (``test_bridge_companion.py``).

The heading-offset estimator of ``attitude_thrust`` is :mod:`paduav_control.bridge.heading`
(one estimator for the bridge and the chain).

Measurement matching (:class:`CompanionShaper`): a command is shaped with the body attitude and
joint angle of the command's own stamp (the stack stamps each command with the stamp of the
odometry and joint states it was computed from), so the result does not depend on which of the
three messages the bridge happened to read first. A command whose measurement has not arrived
yet is held (one per subplane, the newest) until it does, or until a newer measurement
arrives (then that one is used); without measurements it is never sent (the bridge's stream then
goes stale: safe action, as for any missing command).
"""

import numpy as np

from paduav_control.core import so3
from paduav_control.core.types import SubplaneCommand

KEEP = 64   # complete measurements kept (stamps), 0.3 s at 200 Hz


def subplane_rotation(q_body, beta):
    """Subplane attitude ``R_b Ry(beta)`` (3, 3), FLU -> ENU, of a body attitude (x, y, z, w)."""
    return so3.quat_to_matrix(np.asarray(q_body, dtype=float)) @ so3.Ry(float(beta))


def command_with(cmd, **changes):
    """A plain :class:`SubplaneCommand` with ``cmd``'s fields and ``changes`` applied.

    ``cmd`` is any command-like object (e.g. the controller's own command type).
    """
    fields = {'subplane': cmd.subplane, 'thrust': float(cmd.thrust),
              'torque': np.asarray(cmd.torque, dtype=float), 'beta_d': float(cmd.beta_d),
              'beta_dot_d': float(cmd.beta_dot_d), 'q_d': np.asarray(cmd.q_d, dtype=float),
              'omega_d': np.asarray(cmd.omega_d, dtype=float), 'saturated': bool(cmd.saturated),
              't': float(cmd.t)}
    fields.update(changes)
    return SubplaneCommand(**fields)


class RateAttitudeFeedback:
    """``omega_sp = omega_d + K log(R_s^T R_d)``, clipped (see the module docstring).

    Parameters
    ----------
    k : (3,) attitude gains [1/s] about subplane FLU x, y, z (>= 0)
    rate_max : (3,) rate clip [rad/s] (> 0)
    """

    def __init__(self, k, rate_max):
        self.k = np.asarray(k, dtype=float).reshape(3)
        self.rate_max = np.asarray(rate_max, dtype=float).reshape(3)

    def rates(self, omega_d, q_d, q_body, beta):
        """(3,) rate setpoint [rad/s; subplane FLU] for the desired ``q_d`` (x, y, z, w)."""
        R_s = subplane_rotation(q_body, beta)
        e = so3.log_so3(R_s.T @ so3.quat_to_matrix(np.asarray(q_d, dtype=float)))
        return np.clip(np.asarray(omega_d, dtype=float) + self.k * e,
                       -self.rate_max, self.rate_max)

    def shape(self, cmd, q_body, beta):
        """A copy of ``cmd`` (core.types.SubplaneCommand) with ``omega_d`` = :meth:`rates`."""
        return command_with(cmd, omega_d=self.rates(cmd.omega_d, cmd.q_d, q_body, beta))


class CompanionShaper:
    """The commands of both subplanes, shaped with the measurement of their stamp.

    Parameters
    ----------
    feedback : RateAttitudeFeedback or None
        None: every command passes unchanged.
    subplanes : iterable of int
        The subplanes it applies to (those flying ``rates_thrust``); the others pass.

    Stamps are integer keys (e.g. ns). :meth:`attitude` and :meth:`joints` add the two halves
    of a measurement, :meth:`command` offers a command; each returns the list of commands that
    may go out now (``(link 1 or 2, command)``).
    """

    def __init__(self, feedback, subplanes=(1, 2)):
        self.feedback = feedback
        self.subplanes = {int(i) for i in subplanes} if feedback is not None else set()
        self._att, self._joint = {}, {}
        self.measurements = {}          # stamp -> (q_body (4,), beta (2,))
        self.newest = None              # newest complete stamp
        self.held = {}                  # subplane -> (stamp, cmd) waiting for its measurement
        self.held_total = 0
        self.superseded = 0             # held commands replaced by a newer one before release

    @property
    def active(self):
        """True when some subplane's commands are shaped."""
        return bool(self.subplanes)

    def attitude(self, stamp, q_body):
        """Body attitude FLU -> ENU (x, y, z, w) measured at ``stamp``."""
        return self._add(self._att, self._joint, stamp, np.asarray(q_body, dtype=float), True)

    def joints(self, stamp, beta):
        """Joint angles (beta1, beta2) [rad] measured at ``stamp``."""
        return self._add(self._joint, self._att, stamp, np.asarray(beta, dtype=float), False)

    def _add(self, mine, other, stamp, value, is_attitude):
        if not self.active:
            return []
        stamp = int(stamp)
        mine[stamp] = value
        if stamp in other:
            q, beta = (value, other[stamp]) if is_attitude else (other[stamp], value)
            self.measurements[stamp] = (q, beta)
            if self.newest is None or stamp > self.newest:
                self.newest = stamp
            for table in (mine, other, self.measurements):
                for key in sorted(table)[:-KEEP]:
                    del table[key]
        elif len(mine) > KEEP:
            del mine[min(mine)]
        return self._release()

    def command(self, i, stamp, cmd):
        """Offer the command stamped ``stamp`` for subplane ``i``'s link (1 or 2).

        ``i`` is the link the command arrived for (its topic), not ``cmd.subplane``: a command
        on the wrong topic is the link's to reject (``bridge.setpoint.validate``).
        """
        i = int(i)
        if i not in self.subplanes:
            return [(i, cmd)]
        if i in self.held:
            self.superseded += 1
        self.held[i] = (int(stamp), cmd)
        self.held_total += 1
        return self._release()

    def _release(self):
        out = []
        if self.newest is None:
            return out
        for i, (stamp, cmd) in sorted(self.held.items()):
            if stamp in self.measurements:
                q, beta = self.measurements[stamp]
            elif stamp < self.newest:
                q, beta = self.measurements[self.newest]   # its own never came: the newest
            else:
                continue
            del self.held[i]
            out.append((i, self.feedback.shape(cmd, q, beta[i - 1])))
        return out


def shaper_from_config(cfg):
    """The :class:`CompanionShaper` of a :class:`~paduav_control.bridge.config.BridgeConfig`.

    ``rate_feedback: true`` shapes the subplanes whose profile is ``rates_thrust`` with
    ``rate_feedback_k`` and ``rate_feedback_max``; otherwise nothing is shaped.
    """
    feedback = RateAttitudeFeedback(cfg.rate_feedback_k, cfg.rate_feedback_max) \
        if cfg.rate_feedback else None
    return CompanionShaper(feedback, [s.index for s in cfg.subplanes
                                      if s.profile == 'rates_thrust'])
