"""One subplane's autopilot session: parse, filter, track state, stream setpoints, run commands.

Thread model: the bridge's I/O thread calls :meth:`SubplaneLink.ingest` and
:meth:`SubplaneLink.tick`; ROS callbacks call :meth:`SubplaneLink.submit_command` and
:meth:`SubplaneLink.send_command`. All state is guarded by ``self.lock``.

Rules enforced here:

* only messages whose source system and component are the configured target's are used; others
  are counted (``rx_foreign``) and dropped; HEARTBEATs must also come from an autopilot
  (``autopilot != MAV_AUTOPILOT_INVALID``);
* targeted messages (setpoints, commands) are sent only while the link is up, i.e. a HEARTBEAT of
  the configured autopilot arrived within ``heartbeat_timeout_s``; on ``udpin`` links the bridge
  sends nothing at all until then, and only to the address that HEARTBEAT came from;
* a setpoint is sent only from a validated command younger than ``command_timeout_s``; otherwise
  the subplane is in its safe action (``stop_streaming`` or ``level_hover``) and says why.
"""

from collections import deque
import math
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge import frames, setpoint as sp
from paduav_control.bridge.modes import mode_name

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAX_PARSERS = 16
ATTITUDE_FRESH_S = 1.0  # s, max ATTITUDE_QUATERNION age for the level-hover heading
SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing timestamps count 10 us from it

RESULT_NAMES = {
    0: 'ACCEPTED', 1: 'TEMPORARILY_REJECTED', 2: 'DENIED', 3: 'UNSUPPORTED', 4: 'FAILED',
    5: 'IN_PROGRESS', 6: 'CANCELLED', 7: 'COMMAND_LONG_ONLY', 8: 'COMMAND_INT_ONLY',
}


def signing_timestamp():
    """Current MAVLink 2 signing timestamp (10 us units since 2015-01-01)."""
    return int(max(time.time() - SIGNING_EPOCH, 0.0) * 100000)


class _Writer:
    """File-like object for pymavlink's MAVLink.send: writes go to the transport."""

    def __init__(self, link):
        self.link = link

    def write(self, buf):
        self.link.transport.write(buf)


class PendingCommand:
    """A COMMAND_LONG waiting for its COMMAND_ACK, with retries.

    Attributes
    ----------
    command : MAV_CMD id.
    params : 7 floats.
    attempts : times sent so far.
    result : MAV_RESULT of the ACK, or None (no ACK / not sent).
    reason : human-readable outcome.
    done : threading.Event set when finished.
    """

    def __init__(self, command, params):
        self.command = int(command)
        self.params = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.attempts = 0
        self.sent_t = -math.inf
        self.result = None
        self.reason = ''
        self.done = threading.Event()

    @property
    def accepted(self):
        """True when the autopilot answered MAV_RESULT_ACCEPTED."""
        return self.result == 0

    def finish(self, result, reason):
        self.result = result
        self.reason = reason
        self.done.set()

    def wait(self, timeout):
        """Block until finished or ``timeout`` [s]; return :attr:`accepted`."""
        self.done.wait(timeout)
        return self.accepted


class SubplaneLink:
    """Session with one subplane's autopilot.

    Parameters
    ----------
    cfg : paduav_control.bridge.config.SubplaneConfig
    bridge_cfg : paduav_control.bridge.config.BridgeConfig
    transport : object with read(), write(buf), pin(addr), can_send, fileno()
    clock : callable returning monotonic seconds
    """

    def __init__(self, cfg, bridge_cfg, transport, clock=time.monotonic):
        self.cfg = cfg
        self.bcfg = bridge_cfg
        self.transport = transport
        self.clock = clock
        self.lock = threading.RLock()
        self.t0 = clock()
        self.mav = mavlink2.MAVLink(_Writer(self), srcSystem=cfg.source_system,
                                    srcComponent=cfg.source_component)
        if cfg.signing_key:
            self._setup_signing(self.mav, sign_outgoing=True)
        self.parsers = {}
        # Autopilot state
        self.last_heartbeat_t = None
        self.armed = False
        self.custom_mode = 0
        self.base_mode = 0
        self.system_status = 0
        self.mav_autopilot = 0
        self.voltage = math.nan
        self.current = math.nan
        self.remaining = math.nan
        self.attitude_q = None          # (x, y, z, w) FLU -> ENU
        self.attitude_rates = np.zeros(3)  # rad/s FLU
        self.attitude_t = None
        self.last_statustext = ''
        self.statustexts = deque(maxlen=32)   # (t, severity, text)
        # Commands and streaming
        self.command = None           # latest validated SubplaneCommand
        self.command_t = None         # receipt time of the latest command [s, monotonic]
        self.command_setpoint = None  # its encoded Setpoint
        self.rejected_reason = ''     # non-empty when the latest command was rejected
        self.commands_received = 0
        self.commands_rejected = 0
        self.setpoints_sent = 0
        self.arrival_sends = 0        # setpoints sent at a command's arrival (send_on_arrival)
        self.last_stream_t = None     # when the last setpoint left [s, monotonic]
        self.saturations = 0
        self.safe_action_active = True
        self.safe_reason = 'no command yet'
        self.streaming = False
        self.last_sent_setpoint = None
        self.next_stream_t = self.t0
        self.next_heartbeat_t = self.t0
        self.pending = {}
        self.link_up = False
        # Counters
        self.rx_counts = {}
        self.rx_foreign = 0
        self.rx_bad = 0
        self.rx_errors = 0
        self.rx_bytes = 0
        self.drops = 0
        self.last_seq = None
        self.tx_counts = {}
        self.link_down_events = 0
        self.events = deque(maxlen=64)  # (t, text): link, safety and command events

    # ------------------------------------------------------------------ parsing
    def _setup_signing(self, mav, sign_outgoing):
        mav.signing.secret_key = self.cfg.signing_key
        mav.signing.sign_outgoing = sign_outgoing
        mav.signing.link_id = self.cfg.signing_link_id
        mav.signing.timestamp = signing_timestamp()
        if self.cfg.allow_unsigned:
            mav.signing.allow_unsigned_callback = lambda _mav, _msgid: True
        else:
            mav.signing.allow_unsigned_callback = None

    def _parser(self, address):
        parser = self.parsers.get(address)
        if parser is None:
            if len(self.parsers) >= MAX_PARSERS:
                self.parsers.pop(next(iter(self.parsers)))
            parser = mavlink2.MAVLink(None, srcSystem=self.cfg.source_system,
                                      srcComponent=self.cfg.source_component)
            parser.robust_parsing = True
            if self.cfg.signing_key:
                self._setup_signing(parser, sign_outgoing=False)
            self.parsers[address] = parser
        return parser

    def ingest(self, data, address=None, now=None):
        """Parse bytes received from ``address`` and act on every complete message.

        This is the one receive path: the I/O thread feeds it what the socket returned, and the
        fuzz tests feed it directly. It never raises on malformed input.

        Returns
        -------
        int
            Number of messages accepted from the configured autopilot.
        """
        now = self.clock() if now is None else now
        accepted = 0
        with self.lock:
            self.rx_bytes += len(data)
            parser = self._parser(address)
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - pymavlink raises more than MAVError on garbage
                self.rx_errors += 1
                parser.buf = bytearray()
                parser.buf_index = 0
                parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
                return 0
            for msg in msgs:
                try:
                    if self._handle(msg, address, now):
                        accepted += 1
                except Exception:  # noqa: BLE001 - a decodable frame with absurd content
                    self.rx_errors += 1
        return accepted

    def _handle(self, msg, address, now):
        mtype = msg.get_type()
        if mtype == 'BAD_DATA':
            self.rx_bad += 1
            return False
        cfg = self.cfg
        if msg.get_srcSystem() != cfg.target_system or (
                cfg.target_component and msg.get_srcComponent() != cfg.target_component):
            self.rx_foreign += 1
            return False
        peer = getattr(self.transport, 'peer', None)
        if (getattr(self.transport, 'server', False) and self.link_up and peer is not None
                and address != peer):
            # udpin: while the link is up, the autopilot is the address it was verified at.
            self.rx_foreign += 1
            return False
        seq = msg.get_seq()
        if self.last_seq is not None:
            self.drops += (seq - self.last_seq - 1) % 256
        self.last_seq = seq
        self.rx_counts[mtype] = self.rx_counts.get(mtype, 0) + 1
        if mtype == 'HEARTBEAT':
            if msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
                return False
            if not self.link_up:
                self.events.append((now, f'link up (heartbeat from {address})'))
            self.last_heartbeat_t = now
            self.link_up = True
            self.transport.pin(address)
            self.base_mode = int(msg.base_mode)
            self.armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode = int(msg.custom_mode)
            self.system_status = int(msg.system_status)
            self.mav_autopilot = int(msg.autopilot)
        elif mtype == 'ATTITUDE_QUATERNION':
            q = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
            rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
            if (np.all(np.isfinite(q)) and np.all(np.isfinite(rates))
                    and abs(np.linalg.norm(q) - 1.0) < 0.1):
                self.attitude_q = frames.ros_q_from_mavlink(q)
                self.attitude_rates = frames.vec_frd_to_flu(rates)
                self.attitude_t = now
        elif mtype == 'SYS_STATUS':
            self.voltage = msg.voltage_battery / 1000.0 if msg.voltage_battery != 65535 \
                else math.nan
            self.current = msg.current_battery / 100.0 if msg.current_battery >= 0 else math.nan
            self.remaining = msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 \
                else math.nan
        elif mtype == 'COMMAND_ACK':
            self._on_ack(msg, now)
        elif mtype == 'STATUSTEXT':
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode(
                'utf-8', 'replace')
            text = text.rstrip('\x00')
            self.last_statustext = text
            self.statustexts.append((now, int(msg.severity), text))
        return True

    def _on_ack(self, msg, now):
        tgt = getattr(msg, 'target_system', 0)
        if tgt not in (0, self.cfg.source_system):
            return
        pend = self.pending.get(int(msg.command))
        if pend is None or pend.done.is_set():
            return
        if msg.result == 5:  # IN_PROGRESS: keep waiting
            pend.sent_t = now
            return
        name = RESULT_NAMES.get(int(msg.result), str(msg.result))
        pend.finish(int(msg.result), name)
        self.events.append((now, f'COMMAND_ACK {pend.command}: {name}'))

    # ----------------------------------------------------------------- commands in
    def submit_command(self, cmd, now=None):
        """Take the controller's latest command for this subplane.

        Parameters
        ----------
        cmd : paduav_control.core.types.SubplaneCommand
        now : float, optional
            Receipt time [s, the link's clock]; staleness is measured from it.

        Returns
        -------
        str or None
            None when accepted, else the rejection reason (the command is not sent and the
            subplane goes to its safe action until a valid command arrives).
        """
        now = self.clock() if now is None else now
        with self.lock:
            self.commands_received += 1
            reason = sp.validate(cmd, self.cfg)
            setpoint = None
            if reason is None:
                try:
                    setpoint = sp.encode(cmd, self.cfg)
                except (ValueError, FloatingPointError) as exc:
                    reason = f'cannot encode: {exc}'
            if reason is not None:
                self.commands_rejected += 1
                self.command = None
                self.command_setpoint = None
                self.command_t = None
                self.rejected_reason = reason
                self.events.append((now, f'command rejected: {reason}'))
                self._safe(now, 'rejected command: ' + reason)
                if self.cfg.safe_action == 'stop_streaming':
                    self.streaming = False
                return reason
            if setpoint.saturated or bool(cmd.saturated):
                self.saturations += 1
            self.command = cmd
            self.command_t = now
            self.command_setpoint = setpoint
            self.rejected_reason = ''
            if self.bcfg.send_on_arrival and self.link_up:
                self._send_on_arrival(now)
            return None

    def _send_on_arrival(self, now):
        """Send the new command's setpoint now, at most ``max_send_rate_hz``.

        The stream timer stays the keep-alive and the staleness guard: it is pushed back one
        stream period after this send, so with commands arriving faster than
        ``stream_rate_hz`` every setpoint leaves on arrival and the timer never fires. A command
        arriving sooner than ``1 / max_send_rate_hz`` after the last setpoint waits for the
        timer, moved to the end of that gap (the newest command then goes out).
        """
        gap = 1.0 / self.bcfg.max_send_rate_hz
        if self.last_stream_t is not None and now - self.last_stream_t < gap:
            self.next_stream_t = min(self.next_stream_t, self.last_stream_t + gap)
            return
        self._stream(now)
        if self.streaming:
            self.arrival_sends += 1
        self.next_stream_t = now + 1.0 / self.bcfg.stream_rate_hz

    # ----------------------------------------------------------------- commands out
    def send_command(self, command, params):
        """Queue COMMAND_LONG ``command`` with ``params``; return its :class:`PendingCommand`.

        It is sent at once when the link is up (else it finishes at once, result None), then
        retried every ``ack_timeout_s`` until ACKed or ``command_retries`` retries are used.
        """
        now = self.clock()
        pend = PendingCommand(command, params)
        with self.lock:
            old = self.pending.get(pend.command)
            if old is not None and not old.done.is_set():
                old.finish(None, 'superseded')
            if not self._link_ok(now):
                pend.finish(None, 'link down: nothing sent')
                return pend
            self.pending[pend.command] = pend
            self._send_pending(pend, now)
        return pend

    def _send_pending(self, pend, now):
        msg = self.mav.command_long_encode(
            self.cfg.target_system, self.cfg.target_component, pend.command,
            min(pend.attempts, 255), *pend.params)
        self._send(msg)
        pend.attempts += 1
        pend.sent_t = now

    def _send(self, msg):
        self.mav.send(msg)
        name = msg.get_type()
        self.tx_counts[name] = self.tx_counts.get(name, 0) + 1

    # ----------------------------------------------------------------- periodic
    def _link_ok(self, now):
        return (self.last_heartbeat_t is not None
                and now - self.last_heartbeat_t <= self.bcfg.heartbeat_timeout_s
                and self.transport.can_send)

    def time_boot_ms(self, now):
        """Milliseconds since the bridge started (uint32)."""
        return int((now - self.t0) * 1000.0) & 0xFFFFFFFF

    def tick(self, now=None):
        """Run the timers: link state, heartbeat, setpoint stream, command retries.

        Returns
        -------
        float
            The time [s] at which this link next needs a tick.
        """
        now = self.clock() if now is None else now
        with self.lock:
            up = self._link_ok(now)
            if self.link_up and not up:
                self.link_down_events += 1
                self.events.append((now, 'link down: heartbeat lost'))
                self._safe(now, 'link down')
                self.streaming = False
            self.link_up = up
            if now >= self.next_heartbeat_t:
                self.next_heartbeat_t = now + 1.0 / self.bcfg.heartbeat_rate_hz
                if self.transport.can_send:
                    self._send(self.mav.heartbeat_encode(
                        mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                        0, 0, mavlink2.MAV_STATE_ACTIVE))
            if now >= self.next_stream_t:
                period = 1.0 / self.bcfg.stream_rate_hz
                self.next_stream_t = max(self.next_stream_t + period, now + 0.25 * period)
                self._stream(now)
            for pend in list(self.pending.values()):
                if pend.done.is_set():
                    continue
                if now - pend.sent_t >= self.bcfg.ack_timeout_s:
                    if pend.attempts > self.bcfg.command_retries:
                        pend.finish(None, f'no COMMAND_ACK after {pend.attempts} attempts')
                        self.events.append((now, f'command {pend.command}: {pend.reason}'))
                    elif self._link_ok(now):
                        self._send_pending(pend, now)
            self.pending = {k: p for k, p in self.pending.items() if not p.done.is_set()}
            return min(self.next_stream_t, self.next_heartbeat_t, now + self.bcfg.ack_timeout_s)

    def _safe(self, now, reason):
        if not self.safe_action_active or self.safe_reason != reason:
            self.events.append((now, f'safe action {self.cfg.safe_action}: {reason}'))
        self.safe_action_active = True
        self.safe_reason = reason

    def _stream(self, now):
        if not self.link_up:
            reason = 'link down'
        elif self.rejected_reason:
            reason = 'rejected command: ' + self.rejected_reason
        elif self.command_t is None:
            reason = 'no command yet'
        elif now - self.command_t > self.bcfg.command_timeout_s:
            reason = f'stale command (older than {self.bcfg.command_timeout_s:.3g} s)'
        else:
            reason = None
        if reason is None:
            setpoint = self.command_setpoint
            if self.safe_action_active:
                self.events.append((now, 'fresh command: streaming'))
            self.safe_action_active = False
            self.safe_reason = ''
        else:
            setpoint = None
            if self.link_up and self.cfg.safe_action == 'level_hover':
                # Level at the current heading; without a fresh attitude the heading is unknown
                # and a level setpoint could command a yaw turn, so nothing is sent then.
                if self.attitude_t is not None and now - self.attitude_t <= ATTITUDE_FRESH_S:
                    yaw = frames.yaw_of(frames.quat_enu_flu_to_ned_frd(self.attitude_q))
                    setpoint = sp.level_hover(self.cfg, yaw)
                else:
                    reason += '; no fresh ATTITUDE_QUATERNION: not streaming'
            self._safe(now, reason)
        if setpoint is None:
            self.streaming = False
            return
        self._send(self._setpoint_message(setpoint, now))
        self.setpoints_sent += 1
        self.last_stream_t = now
        self.last_sent_setpoint = setpoint
        self.streaming = True

    def _setpoint_message(self, s, now):
        cfg = self.cfg
        if s.kind == sp.KIND_ACTUATOR:
            return self.mav.set_actuator_control_target_encode(
                int((now - self.t0) * 1e6), 0, cfg.target_system, cfg.target_component,
                [float(c) for c in s.controls])
        return self.mav.set_attitude_target_encode(
            self.time_boot_ms(now), cfg.target_system, cfg.target_component, s.type_mask,
            [float(c) for c in s.q], float(s.rates[0]), float(s.rates[1]), float(s.rates[2]),
            float(s.thrust))

    # ----------------------------------------------------------------- reporting
    def heartbeat_age(self, now=None):
        """Seconds since the last HEARTBEAT of the configured autopilot (inf if none)."""
        now = self.clock() if now is None else now
        with self.lock:
            return math.inf if self.last_heartbeat_t is None else now - self.last_heartbeat_t

    def mode(self):
        """Human-readable flight mode of the last HEARTBEAT."""
        return mode_name(self.cfg.autopilot, self.custom_mode) if self.last_heartbeat_t \
            is not None else 'UNKNOWN'

    def statustexts_since(self, t):
        """STATUSTEXT strings received after time ``t``."""
        with self.lock:
            return [text for (ts, _sev, text) in self.statustexts if ts >= t]
