"""Loopback harness: a bridge wired to two simulated autopilots over real UDP on 127.0.0.1."""

import copy
import threading
import time

import numpy as np

from paduav_control.bridge.bridge import Bridge
from paduav_control.bridge.config import config_from_tree
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot


def wait_for(predicate, timeout=5.0, period=0.01):
    """Poll ``predicate`` until true or ``timeout`` [s]; return its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return predicate()


def deep_update(base, extra):
    """Recursively merge mapping ``extra`` into a copy of ``base``."""
    out = copy.deepcopy(base)
    for key, value in (extra or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_update(out[key], value)
        else:
            out[key] = value
    return out


# Body level and facing north (ENU yaw 90 deg): the heading of a SimAutopilot at its default
# attitude (identity FRD -> NED), so the heading offsets are zero.
BODY_NORTH = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])

BASE_TREE = {
    'stream_rate_hz': 50.0,
    'command_timeout_s': 0.2,
    'heartbeat_timeout_s': 3.0,
    'ack_timeout_s': 0.3,
    'command_retries': 3,
    'subplane1': {'url': 'udpin:127.0.0.1:0', 'target_system': 1, 'autopilot': 'px4',
                  'profile': 'attitude_thrust',
                  'thrust_calibration': {'type': 'linear', 'thrust_max_n': 40.0}},
    'subplane2': {'url': 'udpin:127.0.0.1:0', 'target_system': 2, 'autopilot': 'px4',
                  'profile': 'attitude_thrust',
                  'thrust_calibration': {'type': 'linear', 'thrust_max_n': 40.0}},
}


# Loopback runs the bridge and both autopilots as threads of the test process on the wall clock.
# On a loaded machine an autopilot's sender can stall there for longer than the shipped 0.3 s
# silence timeout (measured: 0.35 s with the fuzz test beside 8 CPU-bound processes), and the
# bridge then rightly latches 'silent'. Silence supervision is tested on the simulated clock
# (``rig.Rig``, test_bridge_supervision.py); the wall-clock harness gives it the longest
# timeout the schema allows unless a test sets its own.
LOOPBACK_TREE = {'silence_timeout_s': 5.0}


def sim_defaults(cfg, sub):
    """SimAutopilot arguments for subplane config ``sub``.

    Its ids, its firmware, and the offboard-loss timeout set to ``offboard_loss_timeout_s`` as
    docs/mavlink_bridge.md asks of the autopilots.
    """
    return dict(sysid=sub.target_system, autopilot=sub.autopilot,
                com_of_loss_t=cfg.offboard_loss_timeout_s)


class Loopback:
    """Bridge (udpin on ephemeral ports) plus one SimAutopilot per subplane (udpout to it).

    Parameters
    ----------
    tree : dict, optional
        Overrides merged into :data:`BASE_TREE` and :data:`LOOPBACK_TREE`.
    sim_kwargs : list of dict, optional
        Extra SimAutopilot arguments per subplane.
    """

    def __init__(self, tree=None, sim_kwargs=None):
        self.cfg = config_from_tree(deep_update(deep_update(BASE_TREE, LOOPBACK_TREE), tree))
        self.bridge = Bridge(self.cfg)
        self.bridge.start()
        sim_kwargs = sim_kwargs or [{}, {}]
        self.sims = []
        for i, link in enumerate(self.bridge.links):
            port = link.transport.local_address[1]
            kw = sim_defaults(self.cfg, link.cfg)
            kw.update(sim_kwargs[i])
            self.sims.append(SimAutopilot(f'udpout:127.0.0.1:{port}', **kw).start())
        # The body odometry the node would forward: the heading offsets are known and zero.
        self.body_q = BODY_NORTH.copy()
        self._stop = threading.Event()
        self._body = threading.Thread(target=self._feed_body, daemon=True)
        self._body.start()

    def _feed_body(self):
        while not self._stop.wait(0.02):
            self.bridge.set_body_attitude(self.body_q)

    def wait_up(self, timeout=10.0):
        """Wait until both links are up."""
        return wait_for(lambda: all(lk.link_up for lk in self.bridge.links), timeout)

    def close(self):
        """Stop everything."""
        self._stop.set()
        self._body.join(1.0)
        self.bridge.stop()
        for sim in self.sims:
            sim.stop()
