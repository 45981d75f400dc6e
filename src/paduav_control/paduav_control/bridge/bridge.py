"""The two-subplane bridge: I/O thread, joint-angle estimate and both-or-neither services.

ROS-free: the node (``paduav_control.nodes.mavlink_bridge``) only converts messages and calls
:class:`Bridge`. Usable headless too::

    bridge = Bridge(load_config('config/bridge.yaml'))
    bridge.start()
    bridge.submit_command(cmd)      # core.types.SubplaneCommand, at the controller's rate
    ok, why = bridge.arm()
"""

from dataclasses import dataclass, field
import math
import select
import threading
import time

import numpy as np

from paduav_control.bridge import frames, heading
from paduav_control.bridge.commands import MAV_CMD_DO_SET_MODE
from paduav_control.bridge.link import SubplaneLink
from paduav_control.bridge.modes import set_mode_params
from paduav_control.bridge.services import BridgeServices
from paduav_control.bridge.transport import open_transport

# Faults that are the autopilot's own doing (or the pilot's): the bridge leaves that subplane's
# mode alone. After the others (the controller stopped, the partner lost) the failsafe_mode
# policy commands the subplane's failsafe_mode.
OWN_FAULTS = ('disarmed', 'mode_left', 'reboot', 'silent', 'emergency')


@dataclass
class LinkStatus:
    """Snapshot of one subplane link for publishing (ROS frames, SI units)."""

    subplane: int = 1
    link_up: bool = False
    heartbeat_age: float = math.inf
    armed: bool = False
    mode: str = 'UNKNOWN'
    custom_mode: int = 0
    system_status: int = 0
    autopilot: str = 'px4'
    profile: str = 'attitude_thrust'
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    orientation_valid: bool = False
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    joint_angle_estimate: float = math.nan
    joint_off_axis: float = math.nan
    streaming: bool = False
    safe_action_active: bool = True
    safe_reason: str = ''
    commands_received: int = 0
    commands_rejected: int = 0
    setpoints_sent: int = 0
    saturations: int = 0
    last_statustext: str = ''
    voltage: float = math.nan
    current: float = math.nan
    remaining: float = math.nan
    rx_counts: dict = field(default_factory=dict)
    tx_counts: dict = field(default_factory=dict)
    rx_foreign: int = 0
    rx_bad: int = 0
    rx_errors: int = 0
    drops: int = 0
    duplicates: int = 0
    reordered: int = 0
    link_down_events: int = 0
    fault: str = ''               # 'ERROR <kind>: <text>' while a supervision fault is latched
    fault_t: float = math.nan     # s, link clock, when it was detected
    heading_offset: float = math.nan   # rad, autopilot heading minus body heading (about z)
    heading_known: bool = False
    autopilot_ok: bool = None     # HEARTBEAT.autopilot is the configured firmware (None: unseen)
    params: dict = field(default_factory=dict)
    clock_problem: str = ''
    rx_bad_signature: int = 0


class Bridge(BridgeServices):
    """Both subplane links, driven by one I/O thread (or by :meth:`poll`).

    Parameters
    ----------
    cfg : paduav_control.bridge.config.BridgeConfig
    clock : callable
        Monotonic seconds (a simulated clock in deterministic tests).
    transports : list, optional
        Pre-opened transports (tests); default opens each subplane's URL.
    wall : callable
        Unix seconds, for the signing timestamps.
    sleep : callable
        Sleeps while a service waits (``time.sleep``).

    Attributes
    ----------
    fault_listeners : list of callables ``f(subplane, fault)``
        Called from the I/O thread at once when a link latches a supervision fault (the node
        publishes ``/diagnostics`` and logs from it).
    """

    def __init__(self, cfg, clock=time.monotonic, transports=None, wall=time.time,
                 sleep=time.sleep):
        self.cfg = cfg
        self.clock = clock
        self.sleep = sleep
        if transports is None:
            transports = [open_transport(s.url, s.baud) for s in cfg.subplanes]
        self.body_q = None
        self.body_t = None
        self._body_lock = threading.Lock()
        self.links = [SubplaneLink(s, cfg, t, clock, wall, self._body)
                      for s, t in zip(cfg.subplanes, transports)]
        self._service_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self.loop_errors = 0
        self.last_loop_error = ''
        self.fault_listeners = []
        self.policy_actions = []   # (t, subplane, text) of the pair policy

    # ----------------------------------------------------------------- I/O thread
    def start(self):
        """Start the I/O thread (daemon)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name='mavlink-bridge', daemon=True)
            self._thread.start()

    def stop(self, timeout=2.0):
        """Stop the I/O thread and close the links."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        for link in self.links:
            link.transport.close()

    @property
    def running(self):
        """True while the I/O thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def poll(self, now=None):
        """Read what every transport has, ingest it, run the timers and the pair policy.

        Non-blocking: the deterministic tests call it in a loop with a simulated clock.
        Returns the time [s] at which the links next need a tick.
        """
        for link in self.links:
            for data, addr in link.transport.read():
                link.ingest(data, addr, now)
        due = min(link.tick(now) for link in self.links)
        self._act_on_faults()
        return due

    def _act_on_faults(self):
        for link in self.links:
            while link.new_faults:
                self._pair_policy(link, link.new_faults.popleft())

    def _pair_policy(self, link, fault):
        """One subplane lost the armed-offboard state: both-or-neither for the other.

        Every other subplane latches a 'partner' fault (stops streaming; re-engaging needs the
        services). With ``failsafe_policy: failsafe_mode`` the bridge then commands its
        ``failsafe_mode`` to each subplane whose fault is not the autopilot's own doing (the
        partner, and this one when its fault is a stale command), so both end in the same
        configured failsafe whatever their firmware's own offboard-loss reaction would be.
        """
        for other in self.links:
            if other is not link:
                other.raise_fault('partner', f'subplane {link.cfg.index} lost: {fault.kind}',
                                  fault.t)
        for cb in self.fault_listeners:
            cb(link.cfg.index, fault)
        if self.cfg.failsafe_policy != 'failsafe_mode':
            return
        for lk in self.links:
            if lk.fault is None or lk.fault.kind in OWN_FAULTS or not lk.link_up:
                continue
            if lk.sup.autopilot_matches is not True:
                self.policy_actions.append((fault.t, lk.cfg.index, 'autopilot type unverified: '
                                            'no failsafe mode command'))
                continue
            params, _ = set_mode_params(lk.cfg.autopilot, lk.cfg.failsafe_mode)
            lk.send_command(MAV_CMD_DO_SET_MODE, params)
            self.policy_actions.append((fault.t, lk.cfg.index, f'to {lk.cfg.failsafe_mode}'))
            lk.events.append((fault.t, f'pair policy: commanded {lk.cfg.failsafe_mode}'))

    def spin_once(self, max_wait=0.02):
        """Ingest what is pending and run the timers (:meth:`poll`), then wait for input.

        Input is read before the timers run, so a loop that was stalled (a loaded machine)
        ingests the frames queued meanwhile before it judges an autopilot silent.
        """
        due = self.poll(self.clock())
        wait = min(max(due - self.clock(), 0.0), max_wait)
        fds = [fd for fd in (lk.transport.fileno() for lk in self.links) if fd is not None]
        if len(fds) == len(self.links):
            try:
                select.select(fds, [], [], wait)
            except (OSError, ValueError):
                pass
        else:
            time.sleep(min(wait, 0.005))

    def _run(self):
        while not self._stop.is_set():
            try:
                self.spin_once()
            except Exception as exc:  # noqa: BLE001 - keep the link alive, count and report
                self.loop_errors += 1
                self.last_loop_error = repr(exc)
                time.sleep(0.01)

    # ----------------------------------------------------------------- inputs
    def link(self, subplane):
        """The :class:`SubplaneLink` of subplane 1 or 2."""
        return self.links[int(subplane) - 1]

    def submit_command(self, cmd, now=None):
        """Forward a core.types.SubplaneCommand to its subplane; return the rejection or None."""
        if int(cmd.subplane) not in (1, 2):
            return f'unknown subplane {cmd.subplane}'
        return self.link(cmd.subplane).submit_command(cmd, now)

    def set_body_attitude(self, q_xyzw, now=None):
        """Body attitude FLU -> ENU (x, y, z, w) from odometry, for the joint-angle estimate."""
        q = np.asarray(q_xyzw, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 0.1:
            return False
        with self._body_lock:
            self.body_q = frames.quat_normalize(q)
            self.body_t = self.clock() if now is None else now
        return True

    def _body(self):
        with self._body_lock:
            return self.body_q, self.body_t

    def joint_estimate(self, subplane, now=None):
        """(beta [rad], off-axis angle [rad]) of subplane i, or (nan, nan) without fresh data.

        Both attitudes must be younger than ``body_attitude_timeout_s``. The autopilot's
        attitude is first rotated by its estimated heading offset (``bridge.heading``), so the
        offset is not read as hinge misalignment. The off-axis angle is the part of the
        relative rotation not about the hinge (see ``frames.joint_angle_estimate``); beyond
        ``max_off_axis`` the estimate is still returned but diagnostics warn.
        """
        now = self.clock() if now is None else now
        timeout = self.cfg.body_attitude_timeout_s
        with self._body_lock:
            qb, tb = self.body_q, self.body_t
        link = self.link(subplane)
        with link.lock:
            qs, ts = link.attitude_q, link.attitude_t
            delta = link.heading.offset if link.heading.samples else 0.0
        if qb is None or qs is None or now - tb > timeout or now - ts > timeout:
            return math.nan, math.nan
        return frames.joint_angle_estimate(qb, heading.to_autopilot_frame(qs, -delta))

    def status(self, subplane, now=None):
        """:class:`LinkStatus` snapshot of subplane 1 or 2."""
        now = self.clock() if now is None else now
        link = self.link(subplane)
        beta, off = self.joint_estimate(subplane, now)
        with link.lock:
            st = LinkStatus(
                subplane=link.cfg.index, link_up=link.link_up,
                heartbeat_age=link.heartbeat_age(now), armed=link.armed, mode=link.mode(),
                custom_mode=link.custom_mode, system_status=link.system_status,
                autopilot=link.cfg.autopilot, profile=link.cfg.profile,
                orientation_valid=link.attitude_q is not None,
                joint_angle_estimate=beta, joint_off_axis=off, streaming=link.streaming,
                safe_action_active=link.safe_action_active, safe_reason=link.safe_reason,
                commands_received=link.commands_received,
                commands_rejected=link.commands_rejected, setpoints_sent=link.setpoints_sent,
                saturations=link.saturations, last_statustext=link.last_statustext,
                voltage=link.voltage, current=link.current, remaining=link.remaining,
                rx_counts=dict(link.rx_counts), tx_counts=dict(link.tx_counts),
                rx_foreign=link.rx_foreign, rx_bad=link.rx_bad, rx_errors=link.rx_errors,
                drops=link.drops, duplicates=link.seq.duplicates,
                reordered=link.seq.reordered, link_down_events=link.link_down_events,
                heading_offset=link.heading.offset, heading_known=link.heading.known(now),
                autopilot_ok=link.sup.autopilot_matches, params=dict(link.params),
                clock_problem=link.signing_clock.problem() if link.cfg.signing_key else '',
                rx_bad_signature=link.rx_bad_signature)
            if link.fault is not None:
                st.fault = f'ERROR {link.fault.kind}: {link.fault.text}'
                st.fault_t = link.fault.t
            if link.attitude_q is not None:
                st.orientation = link.attitude_q.copy()
                st.angular_velocity = link.attitude_rates.copy()
        return st

