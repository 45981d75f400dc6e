"""Reference node: the flat-output reference y_1,d = (p_d, theta_d, psi_d) on sim time.

Publishes ``/paduav/reference`` (paduav_msgs/FlatReference) once per ``/clock`` tick, stamped with
that tick, so that the lockstep controllers find a reference with the stamp of each state.

Sources (parameter ``reference.source``):

- ``scenario``: the ``reference:`` mapping of a scenario YAML (``reference.scenario``: a name in
  ``config/scenarios`` or a path), validated by the scenario schema of every runner
  (:mod:`paduav_control.core.scenarios`) and sampled by
  :func:`paduav_control.core.reference.from_config` (segments, waypoints, CSV, circle...);
- ``hold``: hover at ``reference.hold_position`` with ``reference.hold_pitch`` / ``hold_yaw``;
- ``relay``: the newest message on ``/paduav/reference_in`` (a user's planner), re-stamped with
  the clock tick; before the first one the hold reference is published.
"""

from rosgraph_msgs.msg import Clock as ClockMsg

from paduav_control.core import reference as core_reference
from paduav_control.core.scenarios import build, load_scenario
from paduav_control.core.schema import ConfigError
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import msg_to_reference, reference_to_msg
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import ParamSpec
from paduav_control.nodes.timing import stamp_to_ns
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_msgs.msg import FlatReference as FlatReferenceMsg


def scenario_trajectory(name):
    """The validated reference of scenario ``name`` (a name or a path) as a FlatTrajectory.

    The hinge-range check of the runners is theirs (they know the effective parameters).
    """
    _, _, traj = build(load_scenario(name), check_hinge=False)
    return traj


SPECS = [
    ParamSpec('reference.source', 'scenario', 'where the reference comes from', '',
              choices=('scenario', 'hold', 'relay')),
    ParamSpec('reference.scenario', 'case1', 'scenario name or YAML path (source scenario)'),
    ParamSpec('reference.hold_position', [0.0, 0.0, 1.0], 'hover position (source hold, and '
              'relay before the first message)', 'm', -1e4, 1e4, length=3),
    ParamSpec('reference.hold_pitch', 0.0, 'hover pitch theta_d', 'rad', -3.2, 3.2),
    ParamSpec('reference.hold_yaw', 0.0, 'hover yaw psi_d', 'rad', -3.2, 3.2),
]


class ReferenceNode(PaduavNode):
    """Publish the reference sampled at every ``/clock`` tick."""

    def __init__(self, **kwargs):
        super().__init__('reference', SPECS, **kwargs)
        self._build()
        self._relayed = None
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub = self.create_publisher(FlatReferenceMsg, TOPICS['reference'], qos)
        self.create_subscription(ClockMsg, TOPICS['clock'], self._on_clock, qos)
        self.create_subscription(FlatReferenceMsg, TOPICS['reference_in'], self._on_relay, qos)
        self.watch_input('clock')
        self.get_logger().info(f'reference source: {self.p("reference.source")}'
                               + (f' ({self.p("reference.scenario")})'
                                  if self.p('reference.source') == 'scenario' else ''))

    def validate_parameters(self, values):
        """Reject a scenario that cannot be loaded (named in the message)."""
        name = values.get('reference.scenario')
        if name is not None and self.has_parameter('reference.source') and \
                values.get('reference.source', self.p('reference.source')) == 'scenario':
            try:
                scenario_trajectory(name)
            except ConfigError as exc:
                return f'reference.scenario: {exc}'
        return None

    def _build(self):
        hold = core_reference.hold(self.p('reference.hold_position'),
                                   self.p('reference.hold_pitch'), self.p('reference.hold_yaw'))
        self._hold = hold
        if self.p('reference.source') == 'scenario':
            self._trajectory = scenario_trajectory(self.p('reference.scenario'))
        else:
            self._trajectory = hold

    def _on_relay(self, msg):
        got = self.accept('reference_in', msg_to_reference, msg, mark_seen=False)
        if got is not None:
            self.count('reference_in.received')
            self._relayed = got[1]

    def _on_clock(self, msg):
        if self.take_reconfigure():
            self._build()
        ns = stamp_to_ns(msg.clock)
        self.seen('clock', ns)
        if self.p('reference.source') == 'relay' and self._relayed is not None:
            ref = self._relayed
        else:
            ref = self._trajectory.sample(ns / 1e9)
        self._pub.publish(reference_to_msg(ref, ns, FlatReferenceMsg))
        self.count('published')


def main(args=None):
    """Run the reference node."""
    return run_single(ReferenceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
