"""Deterministic rig: the bridge and two simulated autopilots on one simulated clock.

No sockets and no background threads: in-memory transports connect each
:class:`~paduav_control.bridge.bridge.Bridge` link to its
:class:`~.sim_autopilot.SimAutopilot`, and :meth:`Rig.step` advances the clock by ``dt``, steps
both autopilots, forwards the body attitude and the controller's commands, and polls the bridge.
Every time (frame sent, fault detected) is on that clock, so latencies are exact numbers of the
simulation, independent of the machine's load. A blocking service (``arm``, ``set_offboard``)
runs in a helper thread while the caller keeps stepping (:meth:`Rig.call`).
"""

from collections import deque
import math
import threading
import time

import numpy as np

from paduav_control.bridge.bridge import Bridge
from paduav_control.bridge.config import config_from_tree
from paduav_control.bridge.heading import rz_quat
from paduav_control.bridge.testing.harness import BASE_TREE, BODY_NORTH, deep_update, sim_defaults
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot
from paduav_control.core.types import SubplaneCommand


class SimClock:
    """A clock that only moves when told [s]."""

    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


class MemoryTransport:
    """Bridge-side transport to one SimAutopilot; either direction can be cut."""

    server = False
    peer = None
    local_address = None
    can_send = True

    def __init__(self):
        self.inbox = deque()
        self.sim = None
        self.cut_to_sim = False     # the bridge's frames are lost (one-way loss)
        self.cut_from_sim = False

    def from_sim(self, data):
        if not self.cut_from_sim:
            self.inbox.append(data)

    def write(self, buf):
        if not self.cut_to_sim and self.sim is not None:
            self.sim.feed(bytes(buf))
        return True

    def read(self):
        out = []
        while self.inbox:
            out.append((self.inbox.popleft(), 'sim'))
        return out

    def fileno(self):
        return None

    def pin(self, address):
        pass

    def close(self):
        pass


def hover_command(i, thrust=18.0, yaw_deg=0.0):
    """A plausible level command for subplane ``i`` (FLU/ENU)."""
    q = rz_quat(math.radians(yaw_deg))
    return SubplaneCommand(subplane=i, thrust=thrust, torque=np.zeros(3), q_d=q,
                           omega_d=np.array([0.0, 0.0, 0.1]))


class Rig:
    """Bridge + two SimAutopilots on a :class:`SimClock`.

    Parameters
    ----------
    tree : dict, optional
        Bridge configuration overrides (merged into ``harness.BASE_TREE``).
    sim_kwargs : list of two dicts, optional
        Extra SimAutopilot arguments.
    dt : float
        Step [s] of the simulated clock.
    """

    def __init__(self, tree=None, sim_kwargs=None, dt=0.001):
        self.clock = SimClock()
        self.dt = dt
        self.cfg = config_from_tree(deep_update(BASE_TREE, tree))
        self.transports = [MemoryTransport(), MemoryTransport()]
        self.sims = []
        for i, (sub, tr) in enumerate(zip(self.cfg.subplanes, self.transports)):
            kw = sim_defaults(self.cfg, sub)
            kw.update((sim_kwargs or [{}, {}])[i])
            sim = SimAutopilot(None, clock=self.clock, sink=tr.from_sim, **kw)
            tr.sim = sim
            self.sims.append(sim)
        self.bridge = Bridge(self.cfg, clock=self.clock, transports=self.transports,
                             sleep=lambda s: time.sleep(0.0002))
        self.body_q = BODY_NORTH.copy()
        self.make_command = hover_command
        self.commanding = True
        self.command_period = 0.01
        self._next_cmd = self._next_body = self.clock.t

    def step(self):
        """Advance the clock one ``dt`` and run everything once."""
        self.clock.t += self.dt
        now = self.clock.t
        for sim in self.sims:
            sim.step(now)
        if now >= self._next_body:
            self._next_body = now + 0.02
            self.bridge.set_body_attitude(self.body_q, now)
        if self.commanding and now >= self._next_cmd:
            self._next_cmd = now + self.command_period
            for i in (1, 2):
                self.bridge.submit_command(self.make_command(i), now)
        self.bridge.poll(now)

    def run(self, seconds):
        """Step for ``seconds`` of simulated time."""
        end = self.clock.t + seconds
        while self.clock.t < end:
            self.step()

    def run_until(self, predicate, timeout):
        """Step until ``predicate()`` or ``timeout`` simulated seconds; return its value."""
        end = self.clock.t + timeout
        while self.clock.t < end:
            value = predicate()
            if value:
                return value
            self.step()
        return predicate()

    def call(self, fn, *args, timeout=30.0):
        """Run blocking ``fn(*args)`` in a helper thread while stepping; return its result."""
        box = {}
        th = threading.Thread(target=lambda: box.setdefault('r', fn(*args)), daemon=True)
        th.start()
        end = self.clock.t + timeout
        while th.is_alive() and self.clock.t < end:
            self.step()
            time.sleep(0)
        th.join(5.0)
        if 'r' not in box:
            raise TimeoutError(f'{fn.__name__} did not return within {timeout} s (sim)')
        return box['r']

    def engage(self):
        """Link up, streaming, heading known, both armed and offboard: the flying state."""
        assert self.run_until(lambda: all(lk.link_up for lk in self.bridge.links), 5.0)
        self.run_until(lambda: not self.bridge.offboard_blockers(), 5.0)
        ok, msg = self.call(self.bridge.arm)
        assert ok, msg
        ok, msg = self.call(self.bridge.set_offboard)
        assert ok, msg
        return msg
