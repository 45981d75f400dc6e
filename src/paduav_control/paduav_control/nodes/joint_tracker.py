"""Joint tracker node, one per subplane: allocation + joint state -> final subplane command.

Parameter ``subplane`` (1 or 2) selects the joint ``beta<i>`` and the topics
``/paduav/subplane<i>/allocation`` (input, paduav_msgs/SubplaneCommand from the attitude
controller) and ``/paduav/subplane<i>/command`` (output). Joint input ``/paduav/joint_states``
(sensor_msgs/JointState; the angle delayed by ``delays.joint_angle``, the rate by
``delays.joint_rate``). The output is the allocation with ``torque.y`` = tau_iy of eq. 64
(:class:`paduav_control.core.joint.JointTracker`), stamped with the input stamp; with
``control.thrust_projection`` (beyond the paper,
:func:`paduav_control.core.extensions.commanded_thrust`) its thrust is the allocation's times
max(0, cos(beta_i - beta_i,d)), beta_i the measured (delayed) joint angle.
"""

from sensor_msgs.msg import JointState

from paduav_control.core.errors import InvalidInput
from paduav_control.core.extensions import commanded_thrust
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import command_to_msg, joint_state_to_arrays, msg_to_command
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import (
    delay_spec,
    gain_specs,
    ParamSpec,
    schema_specs,
    vehicle_specs,
)
from paduav_control.nodes.timing import DelayedSignal, StampSynchronizer
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_control.nodes.validation import clip_symmetric
from paduav_msgs.msg import SubplaneCommand as SubplaneCommandMsg

SPECS = vehicle_specs() + gain_specs() + [
    ParamSpec('subplane', 1, 'which subplane (joint beta<i>) this tracker drives', '', 1, 2,
              read_only=True),
    delay_spec('joint_angle'), delay_spec('joint_rate'),
    *schema_specs('control.thrust_projection'),
]


class JointTrackerNode(PaduavNode):
    """Glue around :class:`JointTracker` for one subplane."""

    def __init__(self, node_name=None, **kwargs):
        super().__init__(node_name or 'joint_tracker', SPECS, **kwargs)
        self.subplane = int(self.p('subplane'))
        self._index = self.subplane - 1
        self._build()
        self._angle = DelayedSignal(self.p('delays.joint_angle'))
        self._rate = DelayedSignal(self.p('delays.joint_rate'))
        self._sync = StampSynchronizer(('allocation', 'joint_states'), self._fire,
                                       on_repeat=self.resend)
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub = self.create_publisher(
            SubplaneCommandMsg, TOPICS['command'].format(i=self.subplane), qos)
        self.create_subscription(SubplaneCommandMsg,
                                 TOPICS['allocation'].format(i=self.subplane),
                                 self._on_allocation, qos)
        self.create_subscription(JointState, TOPICS['joint_states'], self._on_joints, qos)
        self.watch_input('allocation')
        self.watch_input('joint_states')

    def _build(self):
        chain = self.core_chain()
        self._tracker = chain.joint
        self._options = chain.options
        self._tau_y_max = float(chain.torque_max[1])

    def _on_allocation(self, msg):
        got = self.accept('allocation', msg_to_command, msg, self.subplane)
        if got is not None:
            self.offer(self._sync, 'allocation', got[0], got[1])

    def _on_joints(self, msg):
        got = self.accept('joint_states', joint_state_to_arrays, msg)
        if got is None:
            return
        ns, beta, beta_dot = got
        self._angle.push(ns, float(beta[self._index]))
        self._rate.push(ns, float(beta_dot[self._index]))
        self.offer(self._sync, 'joint_states', ns, None)

    def _fire(self, ns, inputs):
        measured = self.delayed(ns, self._angle, self._rate)
        if measured is None:
            return False
        beta, beta_dot = measured
        if self.take_reconfigure():
            self._build()
        cmd = inputs['allocation']
        try:
            tau_y = self._tracker.update(beta, beta_dot, cmd.beta_d, cmd.beta_dot_d)
        except InvalidInput as exc:
            self.count('core_rejected')
            self.get_logger().warn(f'joint tracker: {exc}', throttle_duration_sec=1.0)
            return
        tau_y, saturated = clip_symmetric(float(tau_y), self._tau_y_max)
        if saturated:
            self.count('torque_saturated')
        cmd.torque = cmd.torque.copy()
        cmd.torque[1] = tau_y
        cmd.thrust = commanded_thrust(self._options, cmd.thrust, beta, cmd.beta_d)
        self.send(ns, self._pub, command_to_msg(cmd, ns, SubplaneCommandMsg))
        self.count('published')


def main(args=None):
    """Run one joint tracker (``-p subplane:=1`` or ``2``; name it with ``-r __node:=...``)."""
    return run_single(JointTrackerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
