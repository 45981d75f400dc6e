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

import select
import threading
import time

from std_srvs.srv import Trigger

from paduav_control.nodes.timing import steady_clock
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
