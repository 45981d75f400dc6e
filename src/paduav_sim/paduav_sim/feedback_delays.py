"""Per-stream transport delays of the simulated sensor samples (Section 5).

:class:`FeedbackDelays` applies the delays of the ``delays:`` section to
:meth:`paduav_sim.world.SimWorld.sense` samples with
:class:`paduav_control.core.delay.DelayLine`, the same DelayLine the ROS subscriptions use.
"""

from paduav_control.core.delay import DelayLine
from paduav_control.core.schema import STREAMS
from paduav_control.core.types import BodyState


class FeedbackDelays:
    """Per-stream transport delays of sensor samples (Section 5) built on DelayLine.

    Parameters
    ----------
    delays : dict stream -> delay [s] (keys of :data:`STREAMS`)
    """

    def __init__(self, delays):
        self.lines = {name: DelayLine(float(delays[name])) for name in STREAMS}

    def push(self, sample):
        """Add a ``BodyState`` sample (stamped ``sample.t``) to every stream."""
        for line in self.lines.values():
            line.push(sample.t, sample)

    def prime(self, sample):
        """Fill every stream with ``sample`` as if it had been held since ``-inf``."""
        for line in self.lines.values():
            line.push(sample.t - line.delay - 1.0, sample)

    def get(self, now):
        """Delayed measurement at ``now`` [s], or None until every stream has a sample.

        p from the position stream, v from the velocity stream, q from attitude, omega from
        angular_velocity, beta from joint_angle, beta_dot from joint_rate; ``t`` is the stamp
        of the attitude sample.
        """
        got = {}
        for name, line in self.lines.items():
            item = line.get(now)
            if item is None:
                return None
            got[name] = item[1]
        return BodyState(p=got['position'].p, v=got['velocity'].v, q=got['attitude'].q,
                         omega=got['angular_velocity'].omega, beta=got['joint_angle'].beta,
                         beta_dot=got['joint_rate'].beta_dot, t=got['attitude'].t)
