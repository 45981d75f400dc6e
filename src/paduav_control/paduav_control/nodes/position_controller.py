"""Position controller node: state and reference -> commanded net force F_ext,d (eqs. 30, 55).

Inputs: ``/paduav/odom`` (nav_msgs/Odometry, delayed by ``delays.position`` for p and
``delays.velocity`` for v) and ``/paduav/reference`` (paduav_msgs/FlatReference).
Output: ``/paduav/force_command`` (geometry_msgs/WrenchStamped, frame ``world``: force =
F_ext,d, the desired NET force without gravity; torque zero), stamped with the input stamp.
It fires once per stamp, when the odometry and the reference with that stamp have both arrived.
"""

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry

from paduav_control.core.errors import InvalidInput
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import (
    msg_to_reference,
    odom_to_state,
    WORLD_FRAME,
    wrench_to_msg,
)
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import delay_spec, gain_specs, vehicle_specs
from paduav_control.nodes.timing import DelayedSignal, StampSynchronizer
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_msgs.msg import FlatReference as FlatReferenceMsg

SPECS = vehicle_specs() + gain_specs() + [
    delay_spec('position'), delay_spec('velocity'),
]


class PositionControllerNode(PaduavNode):
    """Glue around the core's position controller (``PaduavController.position``)."""

    def __init__(self, **kwargs):
        super().__init__('position_controller', SPECS, **kwargs)
        self._build()
        self._pos = DelayedSignal(self.p('delays.position'))
        self._vel = DelayedSignal(self.p('delays.velocity'))
        self._sync = StampSynchronizer(('odom', 'reference'), self._fire,
                                       on_repeat=self.resend)
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub = self.create_publisher(WrenchStamped, TOPICS['force_command'], qos)
        self.create_subscription(Odometry, TOPICS['odom'], self._on_odom, qos)
        self.create_subscription(FlatReferenceMsg, TOPICS['reference'], self._on_reference, qos)
        self.watch_input('odom')
        self.watch_input('reference')

    def _build(self):
        self._ctrl = self.core_chain().position

    def _on_odom(self, msg):
        got = self.accept('odom', odom_to_state, msg)
        if got is None:
            return
        ns, state = got
        self._pos.push(ns, state.p)
        self._vel.push(ns, state.v)
        self.offer(self._sync, 'odom', ns, None)

    def _on_reference(self, msg):
        got = self.accept('reference', msg_to_reference, msg)
        if got is not None:
            self.offer(self._sync, 'reference', got[0], got[1])

    def _fire(self, ns, inputs):
        measured = self.delayed(ns, self._pos, self._vel)
        if measured is None:
            return False
        p, v = measured
        if self.take_reconfigure():
            self._build()
        try:
            force = self._ctrl.update(p, v, inputs['reference'])
        except InvalidInput as exc:
            self.count('core_rejected')
            self.get_logger().warn(f'position controller: {exc}', throttle_duration_sec=1.0)
            return
        self.send(ns, self._pub,
                  wrench_to_msg(force, (0.0, 0.0, 0.0), ns, WORLD_FRAME, WrenchStamped))
        self.count('published')


def main(args=None):
    """Run the position controller node."""
    return run_single(PositionControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
