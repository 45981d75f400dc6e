"""Attitude controller node: attitude setpoint and state -> body torque -> thrust allocation.

The node runs two core stages in sequence, because both work on the same stamp and the body
torque has no other consumer: the hybrid geometric attitude tracker (eqs. 24-29, 55,
:class:`paduav_control.core.attitude.HybridAttitudeController`) and Algorithm 1's
singularity-free thrust allocation (eqs. 56-63,
:class:`paduav_control.core.thrust_allocation.ThrustAllocator`).

Between the two, force management (``control.force_management``, beyond the paper,
:func:`paduav_control.core.extensions.commanded_force`): the body force Algorithm 1 receives is
the setpoint's F0 projected onto the body x-z plane of the measured (delayed) attitude and
tapered by the attitude error. Inside Algorithm 1, the torque split of eq. 63
(:mod:`paduav_control.core.torque_split`): within ``vehicle.torque_max``, roll before yaw
(``control.torque_priority``), at the measured (delayed) joint angles
(``control.torque_at_measured_joints``); a scaled torque counts as ``torque_saturated``.

Inputs: ``/paduav/attitude_setpoint`` (paduav_msgs/AttitudeSetpoint) and ``/paduav/odom``
(nav_msgs/Odometry; q delayed by ``delays.attitude``, omega by ``delays.angular_velocity``).
Outputs, stamped with the input stamp: ``/paduav/subplane{1,2}/allocation``
(paduav_msgs/SubplaneCommand with thrust T_i, torque (tau_ix, 0, tau_iz), beta_i,d and its rate;
the joint trackers fill tau_iy), ``/paduav/allocation_status`` (paduav_msgs/AllocationStatus:
thrust saturated, attitude error, force scale; the position integral's anti-windup) and
``/paduav/body_wrench`` (geometry_msgs/WrenchStamped, frame ``base_link``: the force given to
Algorithm 1, torque tau_b,d; diagnostics). When the plant repeats a step this node has not
answered yet, it re-sends the status of the last step it answered (the position controller may
be waiting for it: a lost message).
"""

import math

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState

from paduav_control.core import so3
from paduav_control.core.errors import InvalidInput
from paduav_control.core.extensions import commanded_force, torque_joint_angles
from paduav_control.core.options import taper_rule_error
from paduav_control.core.types import AllocationStatus, SubplaneCommand
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import (
    BODY_FRAME,
    command_to_msg,
    joint_state_to_arrays,
    msg_to_setpoint,
    odom_to_state,
    status_to_msg,
    wrench_to_msg,
)
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import delay_spec, gain_specs, schema_specs, vehicle_specs
from paduav_control.nodes.timing import DelayedSignal, ns_to_sec, StampSynchronizer
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_control.nodes.validation import clip_symmetric
from paduav_msgs.msg import (
    AllocationStatus as AllocationStatusMsg,
    AttitudeSetpoint as AttitudeSetpointMsg,
    SubplaneCommand as SubplaneCommandMsg,
)

SPECS = vehicle_specs() + gain_specs() + [
    delay_spec('attitude'), delay_spec('angular_velocity'),
    delay_spec('joint_angle'),   # the allocation's continuity seed and eq. 63's joint angles
    *schema_specs('nodes.thrust_method'),
    *schema_specs('control.force_management', 'control.force_taper_start_deg',
                  'control.force_taper_end_deg', 'control.force_taper_min',
                  'control.torque_priority', 'control.torque_at_measured_joints'),
    # its period is the time step of the first step and of a step whose stamp does not advance
    *schema_specs('sim.control_rate_hz', read_only=True),
]


def subplane_setpoint(q_body_d, omega_body_d, beta_d, beta_dot_d):
    """Desired subplane attitude R_0,d Ry(beta_d) (x, y, z, w) and rate (subplane frame).

    Informative fields of the command (``orientation_desired``, ``angular_velocity_desired``),
    used by an autopilot that tracks the subplane attitude (MAVLink bridge).
    """
    Ry = so3.Ry(beta_d)
    q = so3.matrix_to_quat(so3.quat_to_matrix(q_body_d) @ Ry)
    omega = Ry.T @ np.asarray(omega_body_d, dtype=float) + np.array([0.0, beta_dot_d, 0.0])
    return q, omega


class AttitudeControllerNode(PaduavNode):
    """Glue around the hybrid attitude controller and the thrust allocator."""

    def __init__(self, **kwargs):
        super().__init__('attitude_controller', SPECS, **kwargs)
        self._build()
        self._att = DelayedSignal(self.p('delays.attitude'))
        self._rate = DelayedSignal(self.p('delays.angular_velocity'))
        self._beta = DelayedSignal(self.p('delays.joint_angle'))
        self._last_ns = None
        self._odom_ns = None
        self._status_msg = None   # the status of the last step answered (re-sent on a repeat)
        self._sync = StampSynchronizer(('setpoint', 'odom', 'joint_states'), self._fire,
                                       on_repeat=self.resend)
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pubs = [self.create_publisher(SubplaneCommandMsg,
                                            TOPICS['allocation'].format(i=i), qos)
                      for i in (1, 2)]
        self._wrench_pub = self.create_publisher(WrenchStamped, TOPICS['body_wrench'], qos)
        self._status_pub = self.create_publisher(AllocationStatusMsg,
                                                 TOPICS['allocation_status'], qos)
        self.create_subscription(AttitudeSetpointMsg, TOPICS['attitude_setpoint'],
                                 self._on_setpoint, qos)
        self.create_subscription(Odometry, TOPICS['odom'], self._on_odom, qos)
        self.create_subscription(JointState, TOPICS['joint_states'], self._on_joints, qos)
        self.watch_input('attitude_setpoint')
        self.watch_input('odom')
        self.watch_input('joint_states')

    def _build(self):
        chain = self.core_chain(thrust_method=self.p('nodes.thrust_method'))
        self._options = chain.options
        self._ctrl = chain.attitude
        self._alloc = chain.thrust
        self._torque_max = [float(x) for x in chain.torque_max]
        self._att_memory = self._ctrl.initial_memory()
        self._alloc_memory = None  # seeded with the measured (delayed) beta on the first step

    def validate_parameters(self, values):
        """The taper's start below its end (``ControlOptions``'s cross-key rule), by name."""
        names = ('control.force_taper_start_deg', 'control.force_taper_end_deg')
        if not any(n in values for n in names):
            return None
        start, end = (values[n] if n in values else
                      (self.p(n) if self.has_parameter(n) else None) for n in names)
        if start is None or end is None:
            return None
        return taper_rule_error(math.radians(start), math.radians(end))

    def _on_setpoint(self, msg):
        got = self.accept('attitude_setpoint', msg_to_setpoint, msg)
        if got is not None:
            self.offer(self._sync, 'setpoint', got[0], got[1], 'attitude_setpoint')

    def _on_odom(self, msg):
        got = self.accept('odom', odom_to_state, msg)
        if got is None:
            return
        ns, state = got
        last = self._sync.last_fired
        if ns == self._odom_ns and self._status_msg is not None and (last is None or ns > last):
            # the plant repeats a step not answered yet: the status it may wait on, once more
            self._status_pub.publish(self._status_msg)
            self.count('allocation_status.resent')
        self._odom_ns = ns
        self._att.push(ns, state.q)
        self._rate.push(ns, state.omega)
        self.offer(self._sync, 'odom', ns, None)

    def _on_joints(self, msg):
        got = self.accept('joint_states', joint_state_to_arrays, msg)
        if got is None:
            return
        ns, beta, _ = got
        self._beta.push(ns, beta)
        self.offer(self._sync, 'joint_states', ns, None)

    def _fire(self, ns, inputs):
        measured = self.delayed(ns, self._att, self._rate, self._beta)
        if measured is None:
            return False
        q, omega, beta = measured
        if self.take_reconfigure():
            self._build()
        sp = inputs['setpoint']
        nominal = 1.0 / self.p('sim.control_rate_hz')
        dt = ns_to_sec(ns - self._last_ns) if self._last_ns is not None else nominal
        if not dt > 0.0:
            dt = nominal
        alloc_memory = self._alloc_memory
        if alloc_memory is None:
            alloc_memory = self._alloc.initial_memory(beta)
        try:
            tau_b, att_memory = self._ctrl.update(q, omega, sp, self._att_memory)
            # beyond the paper: force management, and the error for the integral's anti-windup
            force, scale, error = commanded_force(
                self._options, sp.force_body, so3.quat_to_matrix_flat(tuple(q.tolist())),
                so3.quat_to_matrix_flat(tuple(sp.q_d.tolist())))
            alloc, alloc_memory = self._alloc.update(
                force, tau_b, alloc_memory, dt, torque_joint_angles(self._options, beta))
        except InvalidInput as exc:
            self.count('core_rejected')
            self.get_logger().warn(f'attitude controller: {exc}', throttle_duration_sec=1.0)
            return
        self._att_memory, self._alloc_memory = att_memory, alloc_memory
        self._last_ns = ns
        if alloc.saturated:
            self.count('thrust_saturated')
        tmx, _, tmz = self._torque_max
        for k, pub in enumerate(self._pubs):
            q_i, omega_i = subplane_setpoint(sp.q_d, sp.omega_d, alloc.beta_d[k],
                                             alloc.beta_dot_d[k])
            tau_x, sat_x = clip_symmetric(float(alloc.tau_x[k]), tmx)
            tau_z, sat_z = clip_symmetric(float(alloc.tau_z[k]), tmz)
            if sat_x or sat_z or alloc.torque_limited:     # clipped, or scaled (torque_priority)
                self.count('torque_saturated')
            cmd = SubplaneCommand(
                subplane=k + 1, thrust=float(alloc.thrust[k]),
                torque=np.array([tau_x, 0.0, tau_z]),
                beta_d=float(alloc.beta_d[k]), beta_dot_d=float(alloc.beta_dot_d[k]),
                q_d=q_i, omega_d=omega_i, saturated=bool(alloc.saturated_each[k]))
            self.send(ns, pub, command_to_msg(cmd, ns, SubplaneCommandMsg))
        self._status_msg = status_to_msg(AllocationStatus(
            thrust_saturated=bool(alloc.saturated), attitude_error=float(error),
            force_scale=float(scale)), ns, AllocationStatusMsg)
        self.send(ns, self._status_pub, self._status_msg)
        self.send(ns, self._wrench_pub, wrench_to_msg(force, tau_b, ns, BODY_FRAME,
                                               WrenchStamped))
        self.count('published')


def main(args=None):
    """Run the attitude controller node (attitude tracking and thrust allocation)."""
    return run_single(AttitudeControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
