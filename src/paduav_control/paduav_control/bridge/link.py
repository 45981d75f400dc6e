"""One subplane's autopilot session: parse, filter, track and supervise state, run commands.

Thread model: the bridge's I/O thread calls :meth:`SubplaneLink.ingest` and
:meth:`SubplaneLink.tick`; ROS callbacks call :meth:`SubplaneLink.submit_command` and
:meth:`SubplaneLink.send_command`. All state is guarded by ``self.lock``. The pieces live in
their own modules: setpoint streaming (``stream``), supervision (``supervision``), heading
offset (``heading``), sequence accounting (``seqtrack``), signing (``signing``) and command
bookkeeping (``commands``).

Rules enforced here:

* only messages whose source system and component are the configured target's are used; others
  are counted (``rx_foreign``) and dropped; HEARTBEATs must also come from an autopilot
  (``autopilot != MAV_AUTOPILOT_INVALID``); duplicated and late (reordered) frames are counted
  and not applied, so an old HEARTBEAT never overwrites a newer state;
* targeted messages (setpoints, commands) are sent only while the link is up, i.e. a HEARTBEAT of
  the configured autopilot arrived within ``heartbeat_timeout_s``; on ``udpin`` links the bridge
  sends nothing at all until then, and only to the address that HEARTBEAT came from;
* when the autopilot appears (first HEARTBEAT, or after a silence) the bridge asks it for the
  streams supervision needs (SET_MESSAGE_INTERVAL: ATTITUDE_QUATERNION at ``attitude_rate_hz``,
  SYS_STATUS at ``sys_status_rate_hz``) and reads the firmware parameters the bridge depends on
  (PARAM_REQUEST_READ: PX4 COM_OF_LOSS_T; ArduPilot GUID_OPTIONS, GUID_TIMEOUT).
"""

from collections import deque
import math
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge import frames
from paduav_control.bridge.commands import (
    MAV_CMD_SET_MESSAGE_INTERVAL,
    PendingCommand,
    RESULT_NAMES,
)
from paduav_control.bridge.heading import HeadingOffset
from paduav_control.bridge.modes import mode_name, set_mode_params
from paduav_control.bridge.seqtrack import SeqTracker
from paduav_control.bridge.signing import setup_signing, SigningClock
from paduav_control.bridge.stream import SetpointStream
from paduav_control.bridge.supervision import Supervisor

MAX_PARSERS = 16
PARAMS = {'px4': ('COM_OF_LOSS_T',), 'ardupilot': ('GUID_OPTIONS', 'GUID_TIMEOUT')}
PARAM_RETRY_S = 1.0         # s, PARAM_REQUEST_READ again while unanswered
INTERVAL_RETRY_S = 2.0      # s, SET_MESSAGE_INTERVAL again while ATTITUDE_QUATERNION is missing
EXTERNAL_HEADING_HZ = 30.0  # Hz, ODOMETRY rate with heading_alignment: external_heading
MSG_SYS_STATUS, MSG_ATTITUDE_QUATERNION = 1, 31


class _Writer:
    """File-like object for pymavlink's MAVLink.send: writes go to the transport."""

    def __init__(self, link):
        self.link = link

    def write(self, buf):
        self.link.transport.write(buf)


class SubplaneLink(SetpointStream):
    """Session with one subplane's autopilot.

    Parameters
    ----------
    cfg : paduav_control.bridge.config.SubplaneConfig
    bridge_cfg : paduav_control.bridge.config.BridgeConfig
    transport : object with read(), write(buf), pin(addr), can_send, fileno()
    clock : callable returning monotonic seconds
    wall : callable returning Unix seconds (signing timestamps)
    body : callable returning (q_body FLU->ENU xyzw or None, its time [s]) for the heading
        offset estimate
    """

    def __init__(self, cfg, bridge_cfg, transport, clock=time.monotonic, wall=time.time,
                 body=None):
        self.cfg = cfg
        self.bcfg = bridge_cfg
        self.transport = transport
        self.clock = clock
        self.body = body or (lambda: (None, None))
        self.lock = threading.RLock()
        self.t0 = clock()
        self.mav = mavlink2.MAVLink(_Writer(self), srcSystem=cfg.source_system,
                                    srcComponent=cfg.source_component)
        self.signing_clock = SigningClock(wall)
        if cfg.signing_key:
            setup_signing(self.mav, cfg.signing_key, cfg.signing_link_id, True,
                          cfg.allow_unsigned, wall)
        self.parsers = {}
        self.events = deque(maxlen=64)  # (t, text): link, safety and command events
        _, offboard_cm = set_mode_params(cfg.autopilot, cfg.offboard_mode)
        self.sup = Supervisor(cfg.autopilot, offboard_cm, bridge_cfg.silence_timeout_s,
                              self.events)
        self.new_faults = deque()       # faults not yet acted on by the bridge (pair policy)
        self.heading = HeadingOffset()
        self.seq = SeqTracker()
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
        self.params = {}                # firmware parameters read (PARAM_VALUE)
        self.param_request_t = -math.inf
        self.interval_request_t = -math.inf
        # Commands and streaming
        self.command = None           # latest validated SubplaneCommand
        self.command_t = None         # receipt time of the latest command [s, monotonic]
        self.command_setpoint = None  # its encoded Setpoint
        self.rejected_reason = ''     # non-empty when the latest command was rejected
        self.commands_received = 0
        self.commands_rejected = 0
        self.setpoints_sent = 0
        self.arrival_sends = 0        # setpoints sent at a command's arrival (send_on_arrival)
        self.external_heading_sent = 0
        self.last_stream_t = None     # when the last setpoint left [s, monotonic]
        self.saturations = 0
        self.safe_action_active = True
        self.safe_reason = 'no command yet'
        self.streaming = False
        self.last_sent_setpoint = None
        self.next_stream_t = self.t0
        self.next_heartbeat_t = self.t0
        self.next_external_heading_t = self.t0
        self.pending = {}
        self.link_up = False
        # Counters
        self.rx_counts = {}
        self.rx_foreign = 0
        self.rx_bad = 0
        self.rx_bad_signature = 0
        self.rx_errors = 0
        self.rx_bytes = 0
        self.tx_counts = {}
        self.link_down_events = 0

    @property
    def drops(self):
        """Frames of the autopilot lost so far (duplicates and late frames accounted)."""
        return self.seq.lost

    @property
    def fault(self):
        """The latched supervision :class:`~paduav_control.bridge.supervision.Fault` or None."""
        return self.sup.fault

    # ------------------------------------------------------------------ parsing
    def _parser(self, address):
        parser = self.parsers.get(address)
        if parser is None:
            if len(self.parsers) >= MAX_PARSERS:
                self.parsers.pop(next(iter(self.parsers)))
            parser = mavlink2.MAVLink(None, srcSystem=self.cfg.source_system,
                                      srcComponent=self.cfg.source_component)
            parser.robust_parsing = True
            if self.cfg.signing_key:
                setup_signing(parser, self.cfg.signing_key, self.cfg.signing_link_id, False,
                              self.cfg.allow_unsigned, self.signing_clock.wall)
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
            if self.cfg.signing_key and parser.signing.stream_timestamps:
                self.signing_clock.observe_peer(max(parser.signing.stream_timestamps.values()))
        return accepted

    def _handle(self, msg, address, now):
        mtype = msg.get_type()
        if mtype == 'BAD_DATA':
            self.rx_bad += 1
            if 'signature' in str(getattr(msg, 'reason', '')).lower():
                self.rx_bad_signature += 1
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
        appeared = self.sup.silent_for(now) > self.bcfg.silence_timeout_s
        if appeared:
            self.seq.reset()   # after a silence (a reboot restarts at 0) the sequence is new
        kind = self.seq.update(msg.get_seq())
        self.rx_counts[mtype] = self.rx_counts.get(mtype, 0) + 1
        if kind in ('duplicate', 'late') and mtype != 'COMMAND_ACK':
            return False
        self.sup.on_frame(now)
        if mtype == 'HEARTBEAT':
            return self._on_heartbeat(msg, address, now, appeared)
        if hasattr(msg, 'time_boot_ms') and mtype in ('ATTITUDE_QUATERNION', 'SYSTEM_TIME',
                                                      'ATTITUDE'):
            self._fault(self.sup.on_time_boot(now, msg.time_boot_ms))
        if mtype == 'ATTITUDE_QUATERNION':
            self._on_attitude(msg, now)
        elif mtype == 'SYS_STATUS':
            self.voltage = msg.voltage_battery / 1000.0 if msg.voltage_battery != 65535 \
                else math.nan
            self.current = msg.current_battery / 100.0 if msg.current_battery >= 0 else math.nan
            self.remaining = msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 \
                else math.nan
        elif mtype == 'COMMAND_ACK':
            self._on_ack(msg, now)
        elif mtype == 'PARAM_VALUE':
            name = msg.param_id if isinstance(msg.param_id, str) else bytes(
                msg.param_id).decode('ascii', 'replace')
            name = name.rstrip('\x00')
            if name in PARAMS[cfg.autopilot] and math.isfinite(msg.param_value):
                self.params[name] = float(msg.param_value)
        elif mtype == 'STATUSTEXT':
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode(
                'utf-8', 'replace')
            text = text.rstrip('\x00')
            self.last_statustext = text
            self.statustexts.append((now, int(msg.severity), text))
        return True

    def _on_heartbeat(self, msg, address, now, appeared):
        if msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
            return False
        if not self.link_up:
            self.events.append((now, f'link up (heartbeat from {address})'))
        self.last_heartbeat_t = now
        first = not self.link_up or appeared
        self.link_up = True
        self.transport.pin(address)
        self.base_mode = int(msg.base_mode)
        self.armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        self.custom_mode = int(msg.custom_mode)
        self.system_status = int(msg.system_status)
        was = self.sup.autopilot_matches
        self.mav_autopilot = int(msg.autopilot)
        self._fault(self.sup.on_heartbeat(now, self.armed, self.custom_mode, msg.autopilot))
        if self.sup.autopilot_matches is False and was is not False:
            self.events.append((now, f'HEARTBEAT.autopilot {msg.autopilot} is not the '
                                f'configured {self.cfg.autopilot}: no mode commands'))
        if first:
            self.interval_request_t = self.param_request_t = -math.inf
        return True

    def _on_attitude(self, msg, now):
        q = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
        rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(rates))
                and abs(np.linalg.norm(q) - 1.0) < 0.1):
            return
        self.attitude_q = frames.ros_q_from_mavlink(q)
        self.attitude_rates = frames.vec_frd_to_flu(rates)
        self.attitude_t = now
        qb, tb = self.body()
        if qb is not None and now - tb <= self.bcfg.body_attitude_timeout_s:
            self.heading.update(qb, self.attitude_q, now)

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

    # ----------------------------------------------------------------- supervision
    def _fault(self, fault):
        """Act on a new supervision fault: stop streaming at once, queue it for the bridge."""
        if fault is None:
            return
        self.streaming = False
        self._safe(fault.t, f'ERROR {fault.kind}: {fault.text}; re-engage with set_offboard')
        self.new_faults.append(fault)

    def raise_fault(self, kind, text, now=None):
        """Latch a fault from outside (the bridge's pair policy, the emergency service)."""
        now = self.clock() if now is None else now
        with self.lock:
            fault = self.sup.raise_fault(kind, text, now)
            if fault is not None:
                self.streaming = False
                self._safe(now, f'ERROR {kind}: {text}; re-engage with set_offboard')
            return fault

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
        if self.cfg.signing_key:
            self.signing_clock.before_send(self.mav)
        self.mav.send(msg)
        name = msg.get_type()
        self.tx_counts[name] = self.tx_counts.get(name, 0) + 1

    def _request_streams(self, now):
        """SET_MESSAGE_INTERVAL for the streams supervision needs; PARAM_REQUEST_READ."""
        cfg = self.cfg
        if now - self.interval_request_t >= INTERVAL_RETRY_S and (
                self.attitude_t is None or now - self.attitude_t > self.bcfg.silence_timeout_s):
            self.interval_request_t = now
            for msg_id, rate in ((MSG_ATTITUDE_QUATERNION, self.bcfg.attitude_rate_hz),
                                 (MSG_SYS_STATUS, self.bcfg.sys_status_rate_hz)):
                self._send(self.mav.command_long_encode(
                    cfg.target_system, cfg.target_component, MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                    float(msg_id), 1e6 / rate, 0, 0, 0, 0, 0))
        missing = [p for p in PARAMS[cfg.autopilot] if p not in self.params]
        if missing and now - self.param_request_t >= PARAM_RETRY_S:
            self.param_request_t = now
            for name in missing:
                self._send(self.mav.param_request_read_encode(
                    cfg.target_system, cfg.target_component, name.encode('ascii'), -1))

    # ----------------------------------------------------------------- periodic
    def _link_ok(self, now):
        return (self.last_heartbeat_t is not None
                and now - self.last_heartbeat_t <= self.bcfg.heartbeat_timeout_s
                and self.transport.can_send)

    def time_boot_ms(self, now):
        """Milliseconds since the bridge started (uint32)."""
        return int((now - self.t0) * 1000.0) & 0xFFFFFFFF

    def tick(self, now=None):
        """Run the timers: supervision, link state, heartbeat, setpoints, requests, retries.

        Returns
        -------
        float
            The time [s] at which this link next needs a tick.
        """
        now = self.clock() if now is None else now
        with self.lock:
            self._fault(self.sup.check_silence(now))
            if (self.sup.expect_offboard and self.command_t is not None
                    and now - self.command_t > self.bcfg.command_timeout_s):
                self._fault(self.sup.raise_fault(
                    'stale_command', f'no fresh command for {now - self.command_t:.2f} s',
                    now, self.command_t))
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
            if up:
                self._request_streams(now)
            if now >= self.next_stream_t:
                period = 1.0 / self.bcfg.stream_rate_hz
                self.next_stream_t = max(self.next_stream_t + period, now + 0.25 * period)
                self._stream(now)
            if (self.bcfg.heading_alignment == 'external_heading' and up
                    and now >= self.next_external_heading_t):
                self.next_external_heading_t = now + 1.0 / EXTERNAL_HEADING_HZ
                self._send_external_heading(now)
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
            due = min(self.next_stream_t, self.next_heartbeat_t, now + self.bcfg.ack_timeout_s)
            if self.sup.engaged:
                due = min(due, now + 0.25 * self.bcfg.silence_timeout_s)
            return due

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
