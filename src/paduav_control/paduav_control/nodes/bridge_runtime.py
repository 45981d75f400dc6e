"""The ``mavlink_bridge`` node's runtime pieces: its clock, its executor, its configuration file.

Split out of :mod:`paduav_control.nodes.mavlink_bridge` (the node: messages, parameters,
publishing) by responsibility: :class:`LockstepClock` (the bridge's clock against a lockstep
simulation), :class:`BridgeExecutor` (the data path in one thread, the blocking services in
workers) and the parameter-tree helpers of the node's configuration.
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os
import threading
import time

from rclpy.executors import (
    ConditionReachedException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)


def default_bridge_config():
    """Installed ``share/paduav_control/config/bridge.yaml``, or the repository's, or None."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory('paduav_control'), 'config',
                                       'bridge.yaml'))
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    for up in range(2, 6):
        candidates.append(os.path.join(here, *(['..'] * up), 'config', 'bridge.yaml'))
    for path in candidates:
        if os.path.isfile(path):
            return os.path.abspath(path)
    return ''


def nest_parameters(flat):
    """``{'a.b': v}`` (ROS parameter names) -> ``{'a': {'b': v}}``."""
    tree = {}
    for name, value in flat.items():
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return tree


def merge_trees(dst, src):
    """Merge the nested mapping ``src`` into ``dst`` (``src`` wins); returns ``dst``."""
    for key, value in src.items():
        if isinstance(value, dict) and isinstance(dst.get(key), dict):
            merge_trees(dst[key], value)
        else:
            dst[key] = value
    return dst


class LockstepClock:
    """The bridge's clock [s] against a simulation in lockstep (``clock: lockstep``).

    The wall (steady) clock until the simulation time of ``ros_clock`` (``use_sim_time``)
    first moves past the first value it had (before the flight: links, parameters, arming and
    offboard entry in real time); from then on the simulation time plus a fixed offset, so
    that the clock is continuous and every supervision timeout, stream period and command
    staleness of the flight is measured in simulation time, as the simulated autopilots
    measure theirs: a simulation that pauses (the plant waiting for its commands) pauses the
    bridge too. A late ``/clock`` (a step published again) never moves it back.
    """

    def __init__(self, ros_clock, steady=time.monotonic):
        self.ros_clock = ros_clock
        self.steady = steady
        self.offset = None
        self.t_first = None
        self.value = -math.inf
        self._lock = threading.Lock()

    def __call__(self):
        t_sim = self.ros_clock.now().nanoseconds * 1e-9
        with self._lock:
            if self.offset is None:
                wall = self.steady()
                if self.t_first is None:
                    self.t_first = t_sim
                if t_sim <= self.t_first:
                    self.value = max(self.value, wall)
                    return self.value
                self.offset = max(self.value, wall) - t_sim
            self.value = max(self.value, self.offset + t_sim)
            return self.value


class BridgeExecutor(SingleThreadedExecutor):
    """One thread for the data path, worker threads for the blocking services.

    Every callback (command and odometry subscriptions, status and diagnostics timers,
    parameter services) runs in the spinning thread, as with a
    :class:`~rclpy.executors.SingleThreadedExecutor`: no thread pool hand-off and no lock
    contention per 250 Hz command. The callbacks of ``blocking_group`` (the node's
    ``~/arm``, ``~/disarm``, ``~/set_offboard``, which wait up to seconds for the
    autopilots) run in a pool of ``service_threads`` workers instead, so they never stall
    the data path and a ``~/disarm`` is never queued behind a pending ``~/arm``.

    Parameters
    ----------
    blocking_group : rclpy.callback_groups.CallbackGroup
        The group whose callbacks may block (a ``ReentrantCallbackGroup``).
    service_threads : int
        Worker threads for those callbacks.
    **kwargs
        Passed to :class:`~rclpy.executors.SingleThreadedExecutor` (``context``).
    """

    def __init__(self, blocking_group, service_threads=3, **kwargs):
        super().__init__(**kwargs)
        self._blocking_group = blocking_group
        self._pool = ThreadPoolExecutor(max_workers=service_threads,
                                        thread_name_prefix='bridge-service')
        self._pending = []

    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False):
        try:
            handler, entity, _ = self.wait_for_ready_callbacks(timeout_sec, None,
                                                               wait_condition)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            pass
        else:
            if getattr(entity, 'callback_group', None) is self._blocking_group:
                self._pool.submit(handler)
                self._pending.append(handler)
            else:
                handler()
                if handler.exception() is not None:
                    raise handler.exception()
        for task in self._pending[:]:
            if task.done():
                self._pending.remove(task)
                task.result()   # raise any exception of a service callback here

    def shutdown(self, timeout_sec=None):
        """Shut the executor down, then its service workers (waits for running ones)."""
        ok = super().shutdown(timeout_sec)
        self._pool.shutdown(wait=True)
        return ok
