"""The plant node's side of ``--actuation mavlink``: two PX4 SITL instances in its process.

:class:`SitlPlantLink` owns the :class:`paduav_sim.sitl.SitlAutopilots` of a
:class:`~paduav_sim.plant_node.PlantNode` and does what a SITL launcher and an operator do:

- input: a thread waits on both UDP sockets (``select``) and wakes the plant's executor through
  a guard condition; the callback reads the frames, so all protocol and plant work stays on the
  executor's thread. A 20 ms steady timer steps the protocol too (HEARTBEATs before the flight);
- the lockstep condition (:meth:`ready`): both commands stamped t_k received AND both autopilots
  hold the setpoint keyed t_k (``paduav_sim.sitl``);
- the engagement before t_0: while the bridge streams step 0's setpoints (the plant publishes
  step 0 again every ``REPUBLISH_S``, the controllers answer with their cached commands, so the
  bridge's commands stay fresh), it calls the bridge's ``~/set_offboard`` then ``~/arm``
  services, retrying every ``RETRY_S`` until ``nodes.plant.startup_timeout``; step 0 is applied
  once both autopilots report armed and in OFFBOARD.
"""

import math
import select
import socket
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2
from std_srvs.srv import Trigger

from paduav_control.bridge.frames import odometry_fields
from paduav_control.nodes.timing import stamp_to_ns, steady_clock
from paduav_msgs.msg import BridgeStatus

from .sitl import SitlAutopilots

REPUBLISH_S = 0.05  # s (wall), step 0 published again while engaging
RETRY_S = 1.0       # s (wall), between refused engagement attempts
POLL_S = 0.02       # s (wall), protocol timer


class SitlPlantLink:
    """The SITL autopilots of a plant node (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        ports = [int(node.p(f'nodes.plant.sitl_port{i}')) for i in (1, 2)]
        self.aps = SitlAutopilots(node.world, ports, node.p('nodes.plant.profile'),
                                  node.p('nodes.plant.tune'), seed=node.seed)
        fault = node.p('nodes.plant.sitl_fault')
        if fault != 'none':
            self.aps.schedule_fault(fault, int(node.p('nodes.plant.sitl_fault_subplane')),
                                    float(node.p('nodes.plant.sitl_fault_time')))
        for i in (1, 2):
            node.create_subscription(BridgeStatus, f'/paduav/subplane{i}/bridge_status',
                                     lambda msg, i=i: self._on_status(i, msg), 10)
        if node.p('nodes.plant.odom_source') == 'mavlink':   # the centre autopilot
            node._pub_odom = CentreOdometry(node, int(node.p('nodes.plant.odom_port')))
        bridge = node.p('nodes.plant.bridge_node')
        self._clients = {name: node.create_client(Trigger, f'{bridge}/{name}')
                         for name in ('set_offboard', 'arm')}
        self.state = 'waiting for setpoints'
        self._next_try = 0.0
        self._last_republish = 0.0
        self.attempts = 0
        self._guard = node.create_guard_condition(self._on_input)
        self._drained = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._wait_input, name='sitl-input', daemon=True)
        self._thread.start()
        self._timer = node.create_timer(POLL_S, self._tick, clock=steady_clock())

    # ---------------------------------------------------------------- hooks of the plant
    def ready(self):
        """True when the current step may be applied (both commands and both setpoints)."""
        n = self.node
        return (n.waiting and n.fresh[1] is not None and n.fresh[2] is not None
                and self.aps.ready(n.current_ns))

    def apply(self, cmd1, cmd2):
        """The plant's ``apply`` in this mode: the autopilots' setpoints, not the commands."""
        if not self.aps.flying:
            self.node.get_logger().info('both autopilots armed and in OFFBOARD: flying')
        return self.aps.command(cmd1, cmd2)

    def advance(self, duration):
        """The plant's ``advance``: the plant with the flight controllers, then the protocol."""
        self.aps.advance(duration)

    def summary(self):
        """``summary.json`` additions."""
        out = self.aps.summary()
        out['engagement_attempts'] = self.attempts
        return out

    def close(self):
        """Stop the input thread and close the sockets."""
        self._stop.set()
        self._drained.set()
        self._thread.join(1.0)
        self.aps.close()

    def _on_status(self, i, msg):
        """The bridge's status: a subplane it does not stream to is not waited for."""
        released = bool(msg.safe_action_active and not msg.streaming and self.aps.flying)
        if released != self.aps.released[i - 1]:
            self.aps.released[i - 1] = released
            self.node.get_logger().warn(
                f'subplane {i}: bridge {"stopped" if released else "resumed"} streaming '
                f'({msg.safe_reason or "fresh commands"}): the step '
                f'{"no longer waits" if released else "waits again"} for its setpoint')
        self._try_step()

    # ---------------------------------------------------------------- input and protocol
    def _wait_input(self):
        socks = self.aps.sockets()
        while not self._stop.is_set():
            try:
                readable, _, _ = select.select(socks, [], [], 0.2)
            except (OSError, ValueError):
                return
            if readable and not self._stop.is_set():
                self._drained.clear()
                self._guard.trigger()
                self._drained.wait(1.0)

    def _on_input(self):
        self.aps.poll()
        self._drained.set()
        self._try_step()

    def _try_step(self):
        n = self.node
        if self.ready():
            n.consecutive_timeouts = 0
            n._step(n.fresh[1], n.fresh[2], True)

    def _tick(self):
        n = self.node
        self.aps.poll()
        if not self.aps.flying and n.waiting and n.k == 0:
            self._engage()
        self._try_step()
        if n.waiting and self.aps.flying and time.monotonic() - n._published_wall > 0.4:
            self.node.get_logger().warn(
                f'waiting at t = {n.world.t:.3f} s: setpoint keys {self.aps.keys} '
                f'(step {n.current_ns / 1e6:.0f} ms), waited for '
                f'{[self.aps.waits_for(i) for i in (0, 1)]}, commands '
                f'{[n.fresh[i] is not None for i in (1, 2)]}', throttle_duration_sec=1.0)

    def _engage(self):
        n = self.node
        now = time.monotonic()
        if now - self._last_republish >= REPUBLISH_S:   # keep the bridge's commands fresh
            self._last_republish = now
            for publisher, msg in n._step_msgs:
                publisher.publish(msg)
            n._published_wall = now
        if n.wall_start is not None and \
                now - n.wall_start > float(n.p('nodes.plant.startup_timeout')):
            n.abort(f'autopilots not engaged within nodes.plant.startup_timeout ({self.state})')
            return
        if self.state.endswith('pending') or now < self._next_try:
            return
        if self.aps.engaged():
            return
        if any(k is None for k in self.aps.keys):
            self.state = 'waiting for setpoints'
            return
        name = 'arm' if all(s.in_offboard for s in self.aps.sims) else 'set_offboard'
        client = self._clients[name]
        if not client.service_is_ready():
            self.state = f'waiting for the bridge service {name}'
            return
        self.attempts += 1
        self.state = f'{name} pending'
        future = client.call_async(Trigger.Request())
        future.add_done_callback(lambda f, name=name: self._answered(name, f))

    def _answered(self, name, future):
        log = self.node.get_logger()
        try:
            res = future.result()
        except Exception as exc:  # noqa: BLE001 - a failed call is one more retry
            res = None
            log.warn(f'bridge {name}: call failed: {exc}')
        if res is not None and res.success:
            log.info(f'bridge {name}: {res.message}')
            self.state = f'{name} done'
            self._next_try = 0.0
        else:
            if res is not None:
                log.warn(f'bridge {name} refused: {res.message}; again in {RETRY_S:g} s')
            self.state = f'{name} refused'
            self._next_try = time.monotonic() + RETRY_S


class CentreOdometry:
    """The centre flight controller's ODOMETRY, in place of the plant's ``/paduav/odom``.

    Stands in for the plant's odometry publisher (same ``publish``, ``topic_name`` and
    subscription count, so the lockstep protocol, its re-sends included, is unchanged): each
    step's sample (``SimWorld.sense()``: noisy, stamped t_k) leaves as a MAVLink ODOMETRY of
    system 3 to ``mavlink_odometry`` on ``127.0.0.1:port`` (``time_usec`` = t_k; pose NED, twist
    FRD, covariances = the plant's noise variances), which publishes ``/paduav/odom``. The
    priming sample (stamped -100 s, a simulation artefact no autopilot sends) stays on ROS.
    """

    def __init__(self, node, port):
        self.ros = node._pub_odom
        self.topic_name = self.ros.topic_name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.peer = ('127.0.0.1', port)
        self.mav = mavlink2.MAVLink(_Writer(self), srcSystem=3, srcComponent=1)
        att = math.radians(float(node.p('noise.attitude_deg')))
        pos, vel, rate = (float(node.p(f'noise.{k}'))
                          for k in ('position', 'velocity', 'angular_velocity'))
        self.pose_var = [pos ** 2] * 3 + [att ** 2] * 3
        self.twist_var = [vel ** 2] * 3 + [rate ** 2] * 3
        self.sent = 0

    def get_subscription_count(self):
        """Subscribers of ``/paduav/odom``."""
        return self.ros.get_subscription_count()

    def publish(self, msg):
        """Send the sample ``msg`` (nav_msgs/Odometry) as ODOMETRY (the priming one on ROS)."""
        ns = stamp_to_ns(msg.header.stamp)
        if ns < 0:
            self.ros.publish(msg)
            return
        pp, po = msg.pose.pose.position, msg.pose.pose.orientation
        tl, ta = msg.twist.twist.linear, msg.twist.twist.angular
        p, q, v, w, pose_cov, vel_cov = odometry_fields(
            [pp.x, pp.y, pp.z], [po.x, po.y, po.z, po.w], [tl.x, tl.y, tl.z],
            [ta.x, ta.y, ta.z], np.diag(self.pose_var), np.diag(self.twist_var))
        self.mav.odometry_send(
            ns // 1000, mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD,
            *[float(c) for c in p], [float(c) for c in q], *[float(c) for c in v],
            *[float(c) for c in w], [float(c) for c in pose_cov], [float(c) for c in vel_cov],
            0, mavlink2.MAV_ESTIMATOR_TYPE_VIO, 100)
        self.sent += 1


class _Writer:
    def __init__(self, owner):
        self.owner = owner

    def write(self, buf):
        try:
            self.owner.sock.sendto(buf, self.owner.peer)
        except OSError:
            pass
