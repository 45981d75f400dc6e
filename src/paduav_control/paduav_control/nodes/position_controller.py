"""Position controller node: state and reference -> commanded net force F_ext,d (eqs. 30, 55).

Inputs: ``/paduav/odom`` (nav_msgs/Odometry, delayed by ``delays.position`` for p and
``delays.velocity`` for v) and ``/paduav/reference`` (paduav_msgs/FlatReference).
Output: ``/paduav/force_command`` (geometry_msgs/WrenchStamped, frame ``world``: force =
F_ext,d, the desired NET force without gravity; torque zero), stamped with the input stamp.
It fires once per stamp, when the odometry and the reference with that stamp have both arrived.

Position integral (``control.integral_gain`` > 0, beyond the paper,
:class:`paduav_control.core.integral.PositionIntegral`): the force of step k is eq. 55 plus the
integral force of the memory z_k, and z_(k+1) integrates the error of step k unless the step's
thrust was saturated or its attitude error exceeded ``control.integral_hold_error_deg``
(:func:`paduav_control.core.extensions.integral_hold`). Those two facts come from the attitude
controller's allocation of step k, on ``/paduav/allocation_status`` (paduav_msgs/AllocationStatus,
stamped t_k): the step k + 1 is computed once the status of step k has been applied, as the
headless chain does, so lockstep stays exact. Should step k + 2's inputs be complete while the
status of step k is still missing (realtime: a lost message), the integral holds for step k
(``allocation_status.missing``) and step k + 2 is computed.
"""

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np

from paduav_control.core.errors import InvalidInput
from paduav_control.core.extensions import integral_hold
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import (
    msg_to_reference,
    msg_to_status,
    odom_to_state,
    WORLD_FRAME,
    wrench_to_msg,
)
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.parameters import delay_spec, gain_specs, schema_specs, vehicle_specs
from paduav_control.nodes.timing import DelayedSignal, ns_to_sec, StampSynchronizer
from paduav_control.nodes.topics import data_qos, TOPICS
from paduav_msgs.msg import (
    AllocationStatus as AllocationStatusMsg,
    FlatReference as FlatReferenceMsg,
)

SPECS = vehicle_specs() + gain_specs() + [
    delay_spec('position'), delay_spec('velocity'),
    *schema_specs('control.integral_gain', 'control.integral_force_max',
                  'control.integral_error_clip', 'control.integral_hold_error_deg'),
    # its period is the time step of the first step and of a step whose stamp does not advance
    *schema_specs('sim.control_rate_hz', read_only=True),
]


class PositionControllerNode(PaduavNode):
    """Glue around the core's position controller and position integral."""

    def __init__(self, **kwargs):
        super().__init__('position_controller', SPECS, **kwargs)
        self._imem = None
        self._build()
        self._pos = DelayedSignal(self.p('delays.position'))
        self._vel = DelayedSignal(self.p('delays.velocity'))
        self._last_ns = None
        self._awaiting = None   # (stamp, e_p, dt) of the step whose allocation status is due
        self._parked = None     # (stamp, inputs, p, v) of the next step, waiting for that status
        self._sync = StampSynchronizer(('odom', 'reference'), self._fire,
                                       on_repeat=self.resend)
        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub = self.create_publisher(WrenchStamped, TOPICS['force_command'], qos)
        self.create_subscription(Odometry, TOPICS['odom'], self._on_odom, qos)
        self.create_subscription(FlatReferenceMsg, TOPICS['reference'], self._on_reference, qos)
        self.create_subscription(AllocationStatusMsg, TOPICS['allocation_status'],
                                 self._on_status, qos)
        self.watch_input('odom')
        self.watch_input('reference')
        self.watch_input('allocation_status')

    def _build(self):
        chain = self.core_chain()
        self._ctrl = chain.position
        self._integral = chain.integral
        self._options = chain.options
        if self._imem is None:   # the integral keeps its memory over a change of parameters
            self._imem = chain.integral_memory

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

    def _on_status(self, msg):
        got = self.accept('allocation_status', msg_to_status, msg)
        if got is None:
            return
        ns, status = got
        if self._awaiting is None or ns != self._awaiting[0]:
            return   # nothing waits for it: a repeat, or the integral is off
        self._integrate(integral_hold(self._options, status.thrust_saturated,
                                      status.attitude_error))
        if self._parked is not None:
            parked, self._parked = self._parked, None
            self._compute(*parked)

    def _integrate(self, hold):
        _, e_p, dt = self._awaiting
        self._awaiting = None
        self._imem = self._integral.update(self._imem, e_p, dt, hold=hold)
        if self._imem.clamped:
            self.count('integral_clamped')

    def _fire(self, ns, inputs):
        measured = self.delayed(ns, self._pos, self._vel)
        if measured is None:
            return False   # no position sample old enough yet: the stamp waits
        if self.take_reconfigure():
            self._build()
        if self._awaiting is not None and self._integral.enabled:
            if self._parked is None:
                self._parked = (ns, inputs, *measured)   # computed when its status arrives
                return
            # a newer step is complete while the status of the awaited one is still missing
            self.count('allocation_status.missing')
            self.get_logger().warn('allocation status of the previous step missing: the '
                                   'integral holds', throttle_duration_sec=1.0)
            self._parked = None
            self._integrate(hold=True)
        self._awaiting = None
        self._compute(ns, inputs, *measured)

    def _compute(self, ns, inputs, p, v):
        ref = inputs['reference']
        nominal = 1.0 / self.p('sim.control_rate_hz')
        dt = ns_to_sec(ns - self._last_ns) if self._last_ns is not None else nominal
        if not dt > 0.0:
            dt = nominal
        try:
            force = self._ctrl.update(p, v, ref)
        except InvalidInput as exc:
            self.count('core_rejected')
            self.get_logger().warn(f'position controller: {exc}', throttle_duration_sec=1.0)
            return
        self._last_ns = ns
        if self._integral.enabled:   # eq. 55 plus the integral force of the memory
            force = force + np.array(self._integral.force(self._imem))
            self._awaiting = (ns, tuple((p - ref.p).tolist()), dt)
        self.send(ns, self._pub,
                  wrench_to_msg(force, (0.0, 0.0, 0.0), ns, WORLD_FRAME, WrenchStamped))
        self.count('published')


def main(args=None):
    """Run the position controller node."""
    return run_single(PositionControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
