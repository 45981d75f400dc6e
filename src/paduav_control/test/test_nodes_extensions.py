"""The controller extensions in the node stack equal the headless chain, step by step, in-process.

The five controller nodes (position controller, flatness allocation, attitude controller, both
joint trackers) are built in one rclpy context with the hardware profile (integral, force
management, thrust projection on) and zero subscription delays, and wired by the in-process bus
of the direct layout (``nodes.local_bus``), drained by hand. Each step the same measured state
and reference go to them and to :class:`PaduavController` (``core.controller``): every command
agrees. The states swing the attitude up to about 100 deg from the setpoint, the joints far
from their targets and the thrust into saturation, so every extension acts. Then the lockstep
feedback of the integral's anti-windup (``/paduav/allocation_status``): a status that arrives
after the next step's inputs, and a lost one (the plant repeats the step and the attitude
controller re-sends it), change nothing.
"""

import math
import os

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy not available: source install/setup.bash')
pytest.importorskip('paduav_msgs.msg', reason='paduav_msgs not built')

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from paduav_control.core.controller import PaduavController  # noqa: E402
from paduav_control.core.params import load_params  # noqa: E402
from paduav_control.core.schema import STREAMS  # noqa: E402
from paduav_control.core.types import BodyState, FlatReference  # noqa: E402
from paduav_control.domain_lease import lease_domain  # noqa: E402
from paduav_control.nodes import local_bus  # noqa: E402
from paduav_control.nodes.attitude_controller import AttitudeControllerNode  # noqa: E402
from paduav_control.nodes.conversions import (  # noqa: E402
    arrays_to_joint_state,
    msg_to_command,
    reference_to_msg,
    state_to_odom,
)
from paduav_control.nodes.flatness_allocation import FlatnessAllocationNode  # noqa: E402
from paduav_control.nodes.joint_tracker import JointTrackerNode  # noqa: E402
from paduav_control.nodes.position_controller import PositionControllerNode  # noqa: E402
from paduav_control.nodes.timing import ns_to_sec, stamp_to_ns  # noqa: E402
from paduav_control.nodes.topics import LOOP_TOPICS, TOPICS  # noqa: E402
from paduav_msgs.msg import FlatReference as FlatReferenceMsg  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
HARDWARE = os.path.join(ROOT, 'config', 'profiles', 'hardware.yaml')
PERIOD_NS = 5_000_000   # 200 Hz (sim.control_rate_hz)
STEPS = 300
TOL = 1e-9   # N, N m, rad: the messages round R_0,d through a quaternion (about 1e-16)


def _overrides():
    params = load_params(HARDWARE)
    c = params.raw['control']
    assert c['integral_gain'] > 0.0 and c['force_management'] and c['thrust_projection']
    assert c['torque_priority'] and c['torque_at_measured_joints']
    values = [('control.integral_gain', float(c['integral_gain'])),
              ('control.force_management', True), ('control.thrust_projection', True),
              ('control.torque_priority', True), ('control.torque_at_measured_joints', True)]
    values += [(f'delays.{name}', 0.0) for name in STREAMS]
    return params, [Parameter(n, value=v) for n, v in values]


def _inputs(k, phase, q_d):
    """State and reference of step k: smooth, with large attitude, joint and force demands.

    The attitude is the previous setpoint ``q_d`` turned by 0 to 86 deg (the error swings
    through the taper and the integral's hold threshold).
    """
    t = k * PERIOD_NS / 1e9
    ph = phase
    axis = np.array([math.sin(0.9 * t + ph[0]), math.cos(1.1 * t), 0.5])
    angle = 1.5 * math.sin(1.7 * t + ph[1]) ** 2
    rot = Rotation.from_quat(q_d) * Rotation.from_rotvec(angle * axis / np.linalg.norm(axis))
    state = BodyState(
        p=np.array([0.8 * math.sin(1.1 * t + ph[3]), 0.6 * math.cos(0.7 * t), 1.0 + 0.4 * t]),
        v=np.array([0.5 * math.cos(1.7 * t), -0.3, 0.2 * math.sin(t)]),
        q=rot.as_quat(), omega=np.array([0.1 * math.sin(3.0 * t), -0.05, 0.1 * math.cos(t)]),
        beta=np.array([1.6 * math.sin(1.9 * t + ph[4]), -1.4 * math.cos(1.2 * t)]),
        beta_dot=np.array([0.5, -0.5]), t=t)
    ref = FlatReference(p=np.array([0.0, 0.0, 1.0]), v=np.zeros(3),
                        a=np.array([3.0 * math.sin(1.0 * t), 0.0, 9.0 * math.sin(3.0 * t)]),
                        theta=0.5 * math.sin(0.5 * t + ph[2]), psi=0.2, t=t)
    return state, ref


class Graph:
    """The controller nodes on one in-process bus; ``step`` feeds a stamp and drains."""

    def __init__(self, context, overrides):
        self.bus = local_bus.install(local_bus.LocalBus(LOOP_TOPICS))
        kw = dict(context=context, parameter_overrides=overrides)
        try:
            self.nodes = [
                PositionControllerNode(**kw), FlatnessAllocationNode(**kw),
                AttitudeControllerNode(**kw),
                JointTrackerNode('joint_tracker1', context=context,
                                 parameter_overrides=overrides + [Parameter('subplane', value=1)]),
                JointTrackerNode('joint_tracker2', context=context,
                                 parameter_overrides=overrides + [Parameter('subplane', value=2)])]
        finally:
            local_bus.uninstall()
        self.position, self.attitude = self.nodes[0], self.nodes[2]
        self.commands = {}
        self.statuses = []
        self.allocations = {}
        for i in (1, 2):
            self.bus.subscribe(TOPICS['command'].format(i=i), self._on_command)
            self.bus.subscribe(TOPICS['allocation'].format(i=i), self._on_allocation)
        self.bus.subscribe(TOPICS['allocation_status'], self.statuses.append)

    def _on_command(self, msg):
        ns, cmd = msg_to_command(msg)
        self.commands.setdefault(ns, {})[cmd.subplane] = cmd

    def _on_allocation(self, msg):
        ns, cmd = msg_to_command(msg)
        self.allocations.setdefault(ns, {})[cmd.subplane] = cmd

    def post_step(self, ns, state, ref):
        """What the plant and the reference node publish for stamp ``ns``."""
        self.bus.post(TOPICS['odom'], state_to_odom(state, ns, Odometry))
        self.bus.post(TOPICS['joint_states'],
                      arrays_to_joint_state(ns, state.beta, state.beta_dot, JointState))
        self.bus.post(TOPICS['reference'], reference_to_msg(ref, ns, FlatReferenceMsg))

    def drain(self):
        while self.bus.pending:
            self.bus.drain()

    def close(self):
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def setup():
    lease = lease_domain()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    params, overrides = _overrides()
    graph = Graph(context, overrides)
    try:
        yield params, graph
    finally:
        graph.close()
        rclpy.try_shutdown(context=context)
        lease.release()


def _compare(graph, ctrl, ns, state, ref):
    out = ctrl.update(state, ref, ns_to_sec(PERIOD_NS))
    got = graph.commands.get(ns)
    assert got is not None and set(got) == {1, 2}, f'no commands for step {ns}'
    for i, cmd in enumerate(out.commands, start=1):
        assert got[i].thrust == pytest.approx(cmd.thrust, abs=TOL), (ns, i)
        np.testing.assert_allclose(got[i].torque, cmd.torque, atol=TOL, rtol=0)
        assert got[i].beta_d == pytest.approx(cmd.beta_d, abs=TOL)
        assert got[i].saturated == cmd.saturated
    return out


def test_node_chain_with_the_extensions_equals_the_headless_chain(setup):
    params, graph = setup
    ctrl = PaduavController(params)
    phase = np.random.default_rng(7).uniform(0.0, 2.0 * math.pi, 5)
    q_d = np.array([0.0, 0.0, 0.0, 1.0])
    torque_scaled = 0
    for k in range(STEPS):
        ns = k * PERIOD_NS
        state, ref = _inputs(k, phase, q_d)
        graph.post_step(ns, state, ref)
        graph.drain()
        out = _compare(graph, ctrl, ns, state, ref)
        q_d = out.setpoint.q_d
        torque_scaled += out.allocation.torque_limited
    # every extension acted: the integral moved and was frozen, the force was tapered, the
    # torque split scaled a demand, the thrust saturated, and projected below the allocation's
    assert torque_scaled > 0
    limit = ctrl.options.integral_hold_error
    assert np.any(np.abs(ctrl.integral_memory.z) > 1e-3)
    assert any(s.force_scale < 0.9 for s in graph.statuses)
    assert any(s.attitude_error > limit for s in graph.statuses)
    assert any(s.thrust_saturated for s in graph.statuses)
    assert any(graph.commands[ns][i].thrust < graph.allocations[ns][i].thrust - 0.1
               for ns in graph.commands for i in (1, 2))
    np.testing.assert_allclose(graph.position._imem.z, ctrl.integral_memory.z, atol=1e-12)


@pytest.mark.parametrize('fault', ['late', 'lost'])
def test_late_or_lost_allocation_status_changes_nothing(setup, fault):
    # GIVEN the position controller's status subscription delayed by one step (a status that
    # arrives after the next step's state and reference) or one status lost
    params, graph = setup
    ctrl = PaduavController(params)
    phase = np.random.default_rng(3).uniform(0.0, 2.0 * math.pi, 5)
    deliver = graph.position._on_status
    graph.bus.unsubscribe(TOPICS['allocation_status'], deliver)
    held = []
    graph.bus.subscribe(TOPICS['allocation_status'], held.append)
    lost_at = 40
    dropped = []

    def deliver_held(ns):
        """Deliver the held statuses of the steps before ``ns`` (after step ns's inputs)."""
        batch = [m for m in held if stamp_to_ns(m.header.stamp) < ns]
        del held[:len(batch)]
        for msg in batch:
            stamp = stamp_to_ns(msg.header.stamp)
            if fault == 'lost' and stamp == lost_at * PERIOD_NS and not dropped:
                dropped.append(stamp)   # lost on its way
                continue
            deliver(msg)
            graph.drain()

    q_d = np.array([0.0, 0.0, 0.0, 1.0])
    for k in range(80):
        ns = k * PERIOD_NS
        state, ref = _inputs(k, phase, q_d)
        graph.post_step(ns, state, ref)
        graph.drain()
        # the step waits until the status of the previous one is applied
        assert (ns in graph.commands) == (k == 0)
        deliver_held(ns)
        if fault == 'lost' and k == lost_at + 1:
            # WHEN the status of step lost_at was lost, step k is still waiting for it
            assert ns not in graph.commands
            # the plant repeats the step; the attitude controller re-sends the status
            graph.post_step(ns, state, ref)
            graph.drain()
            assert graph.attitude.counters['allocation_status.resent'] == 1
            deliver_held(ns)
        # THEN every step is computed with the integral the headless chain has
        q_d = _compare(graph, ctrl, ns, state, ref).setpoint.q_d
    assert dropped == ([lost_at * PERIOD_NS] if fault == 'lost' else [])
    assert graph.position.counters.get('allocation_status.missing', 0) == 0
