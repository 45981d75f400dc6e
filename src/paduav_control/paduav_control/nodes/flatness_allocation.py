"""Flatness allocation node: commanded force, desired pitch and yaw -> attitude setpoint.

Inputs: ``/paduav/force_command`` (geometry_msgs/WrenchStamped, world, F_ext,d) and
``/paduav/reference`` (paduav_msgs/FlatReference, theta_d and psi_d). Output:
``/paduav/attitude_setpoint`` (paduav_msgs/AttitudeSetpoint: R_0,d, its filtered rate and
acceleration, and the body force F0 = (F_x, 0, F_z)), stamped with the input stamp.

``nodes.controller`` selects the allocation: ``singularity_free`` (Theorem 1, eqs. 12-18 and
31-35, :class:`paduav_control.core.allocation.FlatnessAllocator`) or ``baseline`` (the
conventional ZYX allocation, singular at pitch pi/2).
"""

from geometry_msgs.msg import WrenchStamped

from paduav_control.core.errors import InvalidInput
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import msg_to_reference, msg_to_wrench, setpoint_to_msg
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import gain_specs, schema_specs, vehicle_specs
from paduav_control.nodes.timing import ns_to_sec, StampSynchronizer
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_msgs.msg import (
    AttitudeSetpoint as AttitudeSetpointMsg,
    FlatReference as FlatReferenceMsg,
)

SPECS = vehicle_specs() + gain_specs() + [
    *schema_specs('nodes.controller'),
    # its period is the time step of the first step and of a step whose stamp does not advance
    *schema_specs('sim.control_rate_hz', read_only=True),
]


class FlatnessAllocationNode(PaduavNode):
    """Glue around :class:`FlatnessAllocator` / :class:`BaselineAllocator`."""

    def __init__(self, **kwargs):
        super().__init__('flatness_allocation', SPECS, **kwargs)
        self._build()
        self._last_ns = None
        self._sync = StampSynchronizer(('force', 'reference'), self._fire,
                                       on_repeat=self.resend)
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub = self.create_publisher(AttitudeSetpointMsg, TOPICS['attitude_setpoint'], qos)
        self.create_subscription(WrenchStamped, TOPICS['force_command'], self._on_force, qos)
        self.create_subscription(FlatReferenceMsg, TOPICS['reference'], self._on_reference, qos)
        self.watch_input('force_command')
        self.watch_input('reference')

    def _build(self):
        self._alloc = self.core_chain(allocation=self.p('nodes.controller')).allocator
        self._memory = self._alloc.initial_memory()
        self.get_logger().info(f'allocation: {self.p("nodes.controller")}')

    def _on_force(self, msg):
        got = self.accept('force_command', msg_to_wrench, msg)
        if got is not None:
            self.offer(self._sync, 'force', got[0], got[1], 'force_command')

    def _on_reference(self, msg):
        got = self.accept('reference', msg_to_reference, msg)
        if got is not None:
            self.offer(self._sync, 'reference', got[0], got[1])

    def _fire(self, ns, inputs):
        if self.take_reconfigure():
            self._build()  # a new allocation starts from a fresh memory
        nominal = 1.0 / self.p('sim.control_rate_hz')
        dt = ns_to_sec(ns - self._last_ns) if self._last_ns is not None else nominal
        if not dt > 0.0:
            dt = nominal
        try:
            setpoint, memory = self._alloc.update(inputs['force'], inputs['reference'],
                                                  self._memory, dt)
        except InvalidInput as exc:
            self.count('core_rejected')
            self.get_logger().warn(f'allocation: {exc}', throttle_duration_sec=1.0)
            return
        self._memory = memory
        self._last_ns = ns
        self.send(ns, self._pub, setpoint_to_msg(setpoint, ns, AttitudeSetpointMsg))
        self.count('published')


def main(args=None):
    """Run the flatness allocation node."""
    return run_single(FlatnessAllocationNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
