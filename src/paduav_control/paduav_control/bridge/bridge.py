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

from paduav_control.bridge import frames
from paduav_control.bridge.link import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    RESULT_NAMES,
    SubplaneLink,
)
from paduav_control.bridge.modes import (
    custom_mode_matches,
    mode_name,
    set_mode_params,
    set_mode_params_raw,
)
from paduav_control.bridge.transport import open_transport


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
    link_down_events: int = 0


class Bridge:
    """Both subplane links, driven by one I/O thread.

    Parameters
    ----------
    cfg : paduav_control.bridge.config.BridgeConfig
    clock : callable
        Monotonic seconds.
    transports : list, optional
        Pre-opened transports (tests); default opens each subplane's URL.
    """

    def __init__(self, cfg, clock=time.monotonic, transports=None):
        self.cfg = cfg
        self.clock = clock
        if transports is None:
            transports = [open_transport(s.url, s.baud) for s in cfg.subplanes]
        self.links = [SubplaneLink(s, cfg, t, clock) for s, t in zip(cfg.subplanes, transports)]
        self.body_q = None
        self.body_t = None
        self._body_lock = threading.Lock()
        self._service_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self.loop_errors = 0
        self.last_loop_error = ''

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

    def spin_once(self, max_wait=0.02):
        """Wait for input (at most until the next timer), ingest it, run the timers."""
        now = self.clock()
        due = min(link.tick(now) for link in self.links)
        wait = min(max(due - self.clock(), 0.0), max_wait)
        fds = {}
        for link in self.links:
            fd = link.transport.fileno()
            if fd is not None:
                fds[fd] = link
        if fds:
            try:
                ready, _, _ = select.select(list(fds), [], [], wait)
            except (OSError, ValueError):
                ready = []
        else:
            time.sleep(min(wait, 0.005))
            ready = []
        polled = [fds[fd] for fd in ready] + [lk for lk in self.links if lk.transport.fileno()
                                              is None]
        for link in polled:
            for data, addr in link.transport.read():
                link.ingest(data, addr)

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

    def joint_estimate(self, subplane, now=None):
        """(beta [rad], off-axis angle [rad]) of subplane i, or (nan, nan) without fresh data.

        Both attitudes must be younger than ``body_attitude_timeout_s``. The off-axis angle is the
        part of the relative rotation not about the hinge (see ``frames.joint_angle_estimate``);
        beyond ``max_off_axis`` the estimate is still returned but diagnostics warn.
        """
        now = self.clock() if now is None else now
        timeout = self.cfg.body_attitude_timeout_s
        with self._body_lock:
            qb, tb = self.body_q, self.body_t
        link = self.link(subplane)
        with link.lock:
            qs, ts = link.attitude_q, link.attitude_t
        if qb is None or qs is None or now - tb > timeout or now - ts > timeout:
            return math.nan, math.nan
        return frames.joint_angle_estimate(qb, qs)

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
                drops=link.drops, link_down_events=link.link_down_events)
            if link.attitude_q is not None:
                st.orientation = link.attitude_q.copy()
                st.angular_velocity = link.attitude_rates.copy()
        return st

    # ----------------------------------------------------------------- services
    def _ack_wait(self):
        return (self.cfg.command_retries + 1) * self.cfg.ack_timeout_s + 0.5

    def _wait_state(self, predicate, timeout):
        end = self.clock() + timeout
        while self.clock() < end:
            if predicate():
                return True
            time.sleep(0.02)
        return predicate()

    def _describe(self, link, pend, t_start):
        texts = link.statustexts_since(t_start)
        why = pend.reason or RESULT_NAMES.get(pend.result, 'no answer')
        if texts:
            why += ' (STATUSTEXT: ' + ' | '.join(repr(t) for t in texts[-3:]) + ')'
        return why

    def _both_up(self):
        down = [lk.cfg.index for lk in self.links if not lk.link_up]
        if down:
            return 'link down on subplane ' + ', '.join(map(str, down)) + '; nothing sent'
        return None

    def _arm_command(self, links, arm):
        pends = [lk.send_command(MAV_CMD_COMPONENT_ARM_DISARM, [1.0 if arm else 0.0])
                 for lk in links]
        for pend in pends:
            pend.wait(self._ack_wait())
        return pends

    def arm(self):
        """Arm both subplanes, or neither.

        Returns
        -------
        (bool, str)
            Success, and what happened on each subplane. When one refuses (or does not answer,
            or does not report armed), the other is disarmed again and the message says why.
        """
        with self._service_lock:
            down = self._both_up()
            if down:
                return False, 'arm refused: ' + down
            t0 = self.clock()
            pends = self._arm_command(self.links, True)
            ok = [p.accepted for p in pends]
            if all(ok):
                ok = [self._wait_state(lambda lk=lk: lk.armed, self.cfg.mode_confirm_timeout_s)
                      for lk in self.links]
                if all(ok):
                    return True, 'both subplanes armed'
                for lk, good in zip(self.links, ok):
                    if not good:
                        pends[lk.cfg.index - 1].reason = 'ACCEPTED but HEARTBEAT not armed'
                        pends[lk.cfg.index - 1].result = None
            parts = []
            for lk, pend, good in zip(self.links, pends, ok):
                if not good:
                    parts.append(f'subplane {lk.cfg.index} did not arm: '
                                 f'{self._describe(lk, pend, t0)}')
            # Every subplane that may be armed now (accepted, or no answer) is disarmed again.
            back = [lk for lk, pend in zip(self.links, pends)
                    if pend.result in (None, 0) or lk.armed]
            parts.append(self._safe_disarm(back))
            return False, 'arm failed, neither armed: ' + '; '.join(parts)

    def _safe_disarm(self, links, again=True):
        if not links:
            return 'nothing to undo'
        pends = self._arm_command(links, False)
        out = []
        for lk, pend in zip(links, pends):
            disarmed = pend.accepted and self._wait_state(
                lambda lk=lk: not lk.armed, self.cfg.mode_confirm_timeout_s)
            if disarmed:
                out.append(f'subplane {lk.cfg.index} disarmed' + (' again' if again else ''))
            else:
                out.append(f'WARNING subplane {lk.cfg.index} could NOT be disarmed '
                           f'({pend.reason or "not confirmed"}): check it')
        return ', '.join(out)

    def disarm(self):
        """Disarm both subplanes (both are always tried). Returns (both disarmed, message)."""
        with self._service_lock:
            links = [lk for lk in self.links if lk.link_up]
            down = [lk.cfg.index for lk in self.links if not lk.link_up]
            msg = self._safe_disarm(links, again=False) if links else ''
            ok = not down and 'NOT' not in msg
            if down:
                msg += ('; ' if msg else '') + 'link down on subplane ' + ', '.join(
                    map(str, down)) + ': not disarmed'
            return ok, msg

    def set_offboard(self):
        """Switch both subplanes to their ``offboard_mode`` (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS).

        Both or neither: the setpoint stream must be running on both first (PX4 refuses offboard
        without it); when one refuses, the other goes back to ``fallback_mode`` ('previous': the
        mode it was in). Returns (bool, message).
        """
        with self._service_lock:
            down = self._both_up()
            if down:
                return False, 'offboard refused: ' + down
            quiet = [lk.cfg.index for lk in self.links
                     if not lk.streaming or lk.safe_action_active]
            if quiet:
                return False, ('offboard refused: no fresh setpoint stream on subplane '
                               + ', '.join(map(str, quiet)) + ' (send commands first); '
                               'nothing sent')
            t0 = self.clock()
            previous = [lk.custom_mode for lk in self.links]
            pends, expected = [], []
            for lk in self.links:
                params, cm = set_mode_params(lk.cfg.autopilot, lk.cfg.offboard_mode)
                expected.append(cm)
                pends.append(lk.send_command(MAV_CMD_DO_SET_MODE, params))
            for pend in pends:
                pend.wait(self._ack_wait())
            ok = []
            for lk, pend, cm in zip(self.links, pends, expected):
                good = pend.accepted and self._wait_state(
                    lambda lk=lk, cm=cm: custom_mode_matches(lk.cfg.autopilot, cm, lk.custom_mode),
                    self.cfg.mode_confirm_timeout_s)
                if pend.accepted and not good:
                    pend.reason = 'ACCEPTED but HEARTBEAT mode did not change'
                ok.append(good)
            if all(ok):
                return True, 'both subplanes in ' + '/'.join(
                    lk.cfg.offboard_mode for lk in self.links)
            parts = [f'subplane {lk.cfg.index} refused {lk.cfg.offboard_mode}: '
                     f'{self._describe(lk, pend, t0)}'
                     for lk, pend, good in zip(self.links, pends, ok) if not good]
            for lk, pend, prev in zip(self.links, pends, previous):
                if pend.result in (None, 0):
                    parts.append(self._restore_mode(lk, prev))
            return False, 'offboard failed, neither switched: ' + '; '.join(parts)

    def _restore_mode(self, link, previous):
        ap = link.cfg.autopilot
        if link.cfg.fallback_mode == 'previous':
            params, target, name = set_mode_params_raw(ap, previous), previous, \
                mode_name(ap, previous)
        else:
            params, target = set_mode_params(ap, link.cfg.fallback_mode)
            name = link.cfg.fallback_mode
        pend = link.send_command(MAV_CMD_DO_SET_MODE, params)
        pend.wait(self._ack_wait())
        back = pend.accepted and self._wait_state(
            lambda: custom_mode_matches(ap, target, link.custom_mode),
            self.cfg.mode_confirm_timeout_s)
        if back:
            return f'subplane {link.cfg.index} back in {name}'
        return (f'WARNING subplane {link.cfg.index} could NOT be put back in {name} '
                f'({pend.reason or "not confirmed"}, now {link.mode()}): check it')
