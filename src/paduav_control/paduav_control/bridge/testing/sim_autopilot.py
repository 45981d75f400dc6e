"""A simulated PX4 or ArduCopter on the MAVLink side: the one stand-in autopilot of the project.

:class:`SimAutopilot` is a MAVLink 2 peer that follows each firmware's protocol rules closely
enough to test the bridge against, and that a flight model (``paduav_sim``) can fly:

* **Clock**: every time comes from ``clock`` (a callable returning seconds; ``time.monotonic``
  by default, the simulation time when flown by a model). ``time_boot_ms`` is measured from the
  (last) boot on that clock.
* **Driving it**: :meth:`step` runs one deterministic cycle (read the socket if it has one, run
  the failsafes, send the streams that are due) and returns when it next needs a step; no
  thread is needed. Bytes go out through the UDP socket (``url``) or, without one, to ``sink``
  (a callable taking bytes) or :attr:`outbox`; bytes come in through the socket or
  :meth:`feed`. :meth:`start` / :meth:`stop` run :meth:`step` in a thread (bench use).
* **Setpoints**: each SET_ATTITUDE_TARGET / SET_ACTUATOR_CONTROL_TARGET is read as the
  configured firmware reads it (``firmware.read_attitude_target``: type_mask, PX4 yaw
  feed-forward, ArduCopter all-or-none rates and GUID_OPTIONS thrust/climb-rate) into an
  :class:`~.firmware.AcceptedSetpoint` (:attr:`setpoint`); :meth:`flown_setpoint` is what the
  firmware flies now (None outside the offboard/guided mode or disarmed, the GUID_TIMEOUT
  level-off on ArduCopter).
* **State**: :attr:`armed`, :attr:`custom_mode` (PX4 ``main << 16 | sub << 24``, ArduCopter
  mode number; :attr:`mode` gives the name). Failsafes per firmware: PX4 leaves OFFBOARD for
  ``failsafe_mode`` (AUTO.LOITER, i.e. COM_OBL_RC_ACT as configured on the test vehicles) when no
  setpoint came for COM_OF_LOSS_T; ArduCopter stays in GUIDED and, after GUID_TIMEOUT without a
  setpoint, levels at its current yaw with climb rate 0. :meth:`reboot` goes silent for a while,
  then boots again: sequence number 0, ``time_boot_ms`` from 0, disarmed, boot mode, streams
  back to their defaults. :meth:`rc_mode_change` is the pilot's mode switch.
* **Streams**: HEARTBEAT 1 Hz, SYS_STATUS 1 Hz, ATTITUDE_QUATERNION 50 Hz on PX4 but off on
  ArduCopter until MAV_CMD_SET_MESSAGE_INTERVAL asks for it (any of the three can be set that
  way); PARAM_VALUE answers PARAM_REQUEST_READ / PARAM_SET for :attr:`params` (PX4
  COM_OF_LOSS_T, COM_OBL_RC_ACT; ArduCopter GUID_OPTIONS, GUID_TIMEOUT); COMMAND_ACK for
  ARM_DISARM, DO_SET_MODE (PX4 refuses OFFBOARD without a setpoint stream above 2 Hz),
  DO_FLIGHTTERMINATION and SET_MESSAGE_INTERVAL.
* **Flight-model hooks**: ``attitude_provider(now) -> (q FRD->NED (w, x, y, z), body rates
  FRD [rad/s])`` supplies what ATTITUDE_QUATERNION reports (default: :attr:`q`, :attr:`rates`);
  :attr:`heading_offset` [rad, about world up, the bridge's convention] is the estimator's
  heading error added to it; ODOMETRY from the bridge (external heading) is fused into it when
  :attr:`fuse_external_heading` is set.
* **Faults to inject**: :attr:`silent` (sends nothing), :attr:`drop_incoming` (hears nothing:
  a one-way link loss), :attr:`heartbeats_enabled`, :attr:`attitude_enabled`,
  :attr:`refuse_arm`, :attr:`refuse_mode`, :attr:`drop_acks`. Logs: :attr:`received`
  ``(t, msg)`` of every decoded frame, :attr:`sent` ``(t, type, armed, custom_mode)``.

Command line (bench check, e.g. through MAVProxy)::

    python3 -m paduav_control.bridge.testing.sim_autopilot --url udpout:127.0.0.1:14540 --sysid 1
"""

import argparse
from collections import deque
import math
import select
import socket
import threading
import time
from types import SimpleNamespace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge import frames
from paduav_control.bridge.signing import setup_signing, SigningClock
from paduav_control.bridge.testing import firmware as fw

SETPOINT_TYPES = ('SET_ATTITUDE_TARGET', 'SET_ACTUATOR_CONTROL_TARGET',
                  'SET_POSITION_TARGET_LOCAL_NED')
TIMEOUT_PARAM = {'px4': 'COM_OF_LOSS_T', 'ardupilot': 'GUID_TIMEOUT'}
MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_ATTITUDE_QUATERNION = 0, 1, 31


class SimAutopilot:
    """Simulated PX4 (or ArduCopter); see the module docstring for the whole API.

    Parameters
    ----------
    url : str or None
        ``udpout:HOST:PORT`` (send to the bridge's udpin port, as PX4's offboard link does),
        ``udpin:HOST:PORT`` (listen; replies go to the last sender) or None (no socket: use
        :meth:`feed` and ``sink`` / :attr:`outbox`).
    sysid, compid : int
        Its MAVLink system and component ids.
    autopilot : 'px4' or 'ardupilot'
    com_of_loss_t : float, optional
        Offboard loss timeout [s]: PX4 COM_OF_LOSS_T (default 1 s) or ArduCopter GUID_TIMEOUT
        (default 3 s).
    attitude_rate_hz : float, optional
        ATTITUDE_QUATERNION rate after boot [Hz] (PX4 50, ArduCopter 0).
    signing_key : bytes, optional
        32-byte MAVLink 2 signing key; unsigned frames are then rejected.
    clock : callable
        Seconds (monotonic or simulation time).
    params : dict, optional
        Firmware parameters overriding :data:`firmware.DEFAULT_PARAMS`.
    sink : callable, optional
        Receives every outgoing datagram (bytes) when there is no socket.
    wall : callable
        Unix seconds for signing timestamps.
    """

    def __init__(self, url=None, sysid=1, compid=1, autopilot='px4', com_of_loss_t=None,
                 attitude_rate_hz=None, signing_key=None, clock=time.monotonic, params=None,
                 sink=None, wall=time.time):
        self.sock = self.peer = None
        if url is not None:
            scheme, _, rest = url.partition(':')
            host, _, port = rest.rpartition(':')
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if scheme == 'udpin':
                self.sock.bind((host, int(port)))
            else:
                self.sock.bind(('127.0.0.1', 0))
                self.peer = (host, int(port))
            self.sock.setblocking(False)
        self.sink = sink
        self.outbox = deque(maxlen=10000)
        self.clock = clock
        self.sysid, self.compid = sysid, compid
        self.autopilot = autopilot
        self.params = dict(fw.DEFAULT_PARAMS[autopilot])
        if com_of_loss_t is not None:
            self.params[TIMEOUT_PARAM[autopilot]] = float(com_of_loss_t)
        self.params.update(params or {})
        self.default_rates = dict(fw.DEFAULT_RATES_HZ[autopilot])
        if attitude_rate_hz is not None:
            self.default_rates[MSG_ATTITUDE_QUATERNION] = float(attitude_rate_hz)
        self.mav = mavlink2.MAVLink(SimpleNamespace(write=self._write), srcSystem=sysid,
                                    srcComponent=compid)
        self.parser = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser.robust_parsing = True
        self.signing_clock = SigningClock(wall) if signing_key else None
        if signing_key:
            setup_signing(self.mav, signing_key, 0, True, False, wall)
            setup_signing(self.parser, signing_key, 0, False, False, wall)
        self.lock = threading.RLock()
        self.offboard_mode = fw.custom_mode(autopilot, 'OFFBOARD' if autopilot == 'px4'
                                            else 'GUIDED_NOGPS')
        self.failsafe_mode = fw.custom_mode('px4', fw.FAILSAFE_MODE['px4']) \
            if autopilot == 'px4' else None
        self.q = [1.0, 0.0, 0.0, 0.0]           # attitude FRD -> NED (w, x, y, z)
        self.rates = [0.0, 0.0, 0.0]            # rad/s FRD
        self.attitude_provider = None
        self.heading_offset = 0.0               # rad, about world up (ENU z)
        self.fuse_external_heading = False
        self.refuse_arm = ''                    # non-empty: deny arming with this STATUSTEXT
        self.refuse_mode = ''
        self.drop_acks = 0                      # ignore this many COMMAND_LONGs (no ACK)
        self.heartbeats_enabled = True          # False: no periodic stream at all
        self.attitude_enabled = True            # ATTITUDE_QUATERNION on/off
        self.silent = False                     # send nothing at all
        self.drop_incoming = False              # hear nothing (one-way link loss)
        self.received = []                      # (t, msg) of every decoded frame, any source
        self.sent = deque(maxlen=100000)        # (t, type, armed, custom_mode)
        self.setpoint_times = deque(maxlen=1000)
        self.rejected_setpoints = deque(maxlen=100)   # (t, why)
        self.failovers = []                     # times the offboard failsafe engaged
        self.commands = []                      # (t, command, params, confirmation)
        self.bad_frames = 0
        self.reboots = 0
        self.terminated = False
        self.down_until = None
        self._stop = threading.Event()
        self._thread = None
        self._boot(clock())

    # ---------------------------------------------------------------- boot and plumbing
    def _boot(self, now):
        self.boot_t = self.t0 = now
        self.mav.seq = 0
        self.armed = False
        self.custom_mode = fw.custom_mode(self.autopilot, fw.BOOT_MODE[self.autopilot])
        self.intervals = {k: (1.0 / v if v > 0 else 0.0) for k, v in self.default_rates.items()}
        self.next_due = dict.fromkeys(self.intervals, now)
        self.setpoint = None
        self.last_setpoint_t = None
        self.guided_timeout = False

    @property
    def address(self):
        """(host, port) of its socket."""
        return self.sock.getsockname()

    @property
    def mode(self):
        """Name of the current mode."""
        return fw.mode_name(self.autopilot, self.custom_mode)

    def _write(self, buf):
        if self.silent or self.down_until is not None:
            return
        if self.sock is not None:
            if self.peer is not None:
                try:
                    self.sock.sendto(buf, self.peer)
                except OSError:
                    pass
        elif self.sink is not None:
            self.sink(bytes(buf))
        else:
            self.outbox.append(bytes(buf))

    def _send(self, name, *args):
        """Send message ``name`` (pymavlink ``<name>_send``) and log it."""
        if self.signing_clock is not None:
            self.signing_clock.before_send(self.mav)
        getattr(self.mav, name + '_send')(*args)
        self.sent.append((self.clock(), name.upper(), self.armed, self.custom_mode))

    def time_boot_ms(self, now):
        """Milliseconds since the last boot (uint32)."""
        return int((now - self.boot_t) * 1000.0) & 0xFFFFFFFF

    def start(self):
        """Run :meth:`step` in a thread (wall-clock use: bench checks, UDP tests)."""
        self._thread = threading.Thread(target=self._run, name='sim-autopilot', daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop its thread and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self.sock is not None:
            self.sock.close()

    def _run(self):
        while not self._stop.is_set():
            try:
                select.select([self.sock] if self.sock else [], [], [], 0.002)
            except (OSError, ValueError):
                break
            self.step()

    def step(self, now=None):
        """One deterministic cycle at ``now``: input, failsafes, due streams.

        Returns
        -------
        float
            The time at which it next needs a step.
        """
        now = self.clock() if now is None else now
        while self.sock is not None:
            try:
                data, addr = self.sock.recvfrom(65535)
            except ConnectionRefusedError:
                continue
            except OSError:
                break
            if self.peer is None:
                self.peer = addr
            self.feed(data, now)
        with self.lock:
            if self.down_until is not None:
                if now < self.down_until:
                    return self.down_until
                self.down_until = None
                self._boot(now)
            self._failsafes(now)
            return self._streams(now)

    def feed(self, data, now=None):
        """Bytes received from the bridge."""
        now = self.clock() if now is None else now
        with self.lock:
            if self.drop_incoming or self.down_until is not None:
                return
            for msg in self.parser.parse_buffer(data) or []:
                self._on_msg(msg, now)

    # ---------------------------------------------------------------- streams
    def _streams(self, now):
        due_next = now + 0.1
        for msg_id, period in self.intervals.items():
            if period <= 0.0:
                continue
            if now >= self.next_due[msg_id]:
                self.next_due[msg_id] = max(self.next_due[msg_id] + period, now + 0.5 * period)
                if self.heartbeats_enabled:
                    self._send_stream(msg_id, now)
            due_next = min(due_next, self.next_due[msg_id])
        return due_next

    def _send_stream(self, msg_id, now):
        if msg_id == MSG_HEARTBEAT:
            self.send_heartbeat()
        elif msg_id == MSG_SYS_STATUS:
            self._send('sys_status', 0, 0, 0, 250, 16200, 520, 80, 0, 0, 0, 0, 0, 0)
        elif msg_id == MSG_ATTITUDE_QUATERNION and self.attitude_enabled:
            q, rates = self.reported_attitude(now)
            self._send('attitude_quaternion', self.time_boot_ms(now), *q, *rates)

    def reported_attitude(self, now):
        """(q FRD->NED wxyz, rates FRD) as ATTITUDE_QUATERNION reports them, heading error in."""
        got = self.attitude_provider(now) if self.attitude_provider is not None else None
        q, rates = (self.q, self.rates) if got is None else got
        h = -self.heading_offset   # about NED z (down) = minus about world up
        q = frames.quat_multiply([0.0, 0.0, math.sin(0.5 * h), math.cos(0.5 * h)],
                                 frames.wxyz_to_xyzw(q))
        return [float(c) for c in frames.xyzw_to_wxyz(q)], [float(r) for r in rates]

    def send_heartbeat(self):
        """Send one HEARTBEAT with the current armed state and mode."""
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        ap = mavlink2.MAV_AUTOPILOT_PX4 if self.autopilot == 'px4' else \
            mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        self._send('heartbeat', mavlink2.MAV_TYPE_QUADROTOR, ap, base, self.custom_mode,
                   mavlink2.MAV_STATE_ACTIVE if self.armed else mavlink2.MAV_STATE_STANDBY)

    def statustext(self, text, severity=mavlink2.MAV_SEVERITY_WARNING):
        """Send a STATUSTEXT."""
        self._send('statustext', severity, text.encode('ascii')[:50])

    # ---------------------------------------------------------------- faults to inject
    def reboot(self, downtime_s=2.0, now=None):
        """Go silent for ``downtime_s`` [s], then boot again (see the module docstring)."""
        now = self.clock() if now is None else now
        with self.lock:
            self.reboots += 1
            self.down_until = now + downtime_s

    def rc_mode_change(self, name, now=None):
        """The pilot switches to mode ``name``; the next HEARTBEAT (sent at once) shows it."""
        with self.lock:
            self.custom_mode = fw.custom_mode(self.autopilot, name)
            self.send_heartbeat()

    # ---------------------------------------------------------------- behaviour
    def _on_msg(self, msg, now):
        mtype = msg.get_type()
        if mtype == 'BAD_DATA':
            self.bad_frames += 1
            return
        self.received.append((now, msg))
        target = getattr(msg, 'target_system', None)
        if target is not None and target not in (0, self.sysid):
            return
        if mtype in SETPOINT_TYPES:
            self.setpoint_times.append(now)
            self.last_setpoint_t = now
            self._take_setpoint(msg, now)
        elif mtype == 'COMMAND_LONG':
            self.commands.append((now, msg.command, (msg.param1, msg.param2, msg.param3),
                                  msg.confirmation))
            if self.drop_acks > 0:
                self.drop_acks -= 1
                return
            self._command(msg, now)
        elif mtype in ('PARAM_REQUEST_READ', 'PARAM_SET'):
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            name = name.rstrip('\x00')
            if name in self.params:
                if mtype == 'PARAM_SET':
                    self.params[name] = float(msg.param_value)
                self._send('param_value', name.encode(), self.params[name],
                           mavlink2.MAV_PARAM_TYPE_REAL32, len(self.params),
                           sorted(self.params).index(name))
        elif mtype == 'ODOMETRY' and self.fuse_external_heading:
            q_rep, _ = self.reported_attitude(now)
            err = (frames.yaw_of(frames.wxyz_to_xyzw(list(msg.q)))
                   - frames.yaw_of(frames.wxyz_to_xyzw(q_rep)))
            err = math.atan2(math.sin(err), math.cos(err))
            self.heading_offset -= 0.5 * err   # NED yaw error = our ENU yaw excess

    def _take_setpoint(self, msg, now):
        if msg.get_type() == 'SET_ATTITUDE_TARGET':
            sp, why = fw.read_attitude_target(self.autopilot, msg, now, self.params)
        elif msg.get_type() == 'SET_ACTUATOR_CONTROL_TARGET' and self.autopilot == 'px4':
            sp, why = fw.AcceptedSetpoint(fw.KIND_ACTUATOR, now, controls=np.array(
                msg.controls, float), thrust=float(msg.controls[3])), ''
        else:
            sp, why = None, f'{msg.get_type()} not handled by {self.autopilot}'
        if sp is None:
            self.rejected_setpoints.append((now, why))
            return
        self.setpoint = sp
        self.guided_timeout = False

    def flown_setpoint(self):
        """The setpoint the firmware flies now, or None (not armed / not in offboard)."""
        with self.lock:
            if not self.armed or not fw.is_offboard(self.autopilot, self.custom_mode):
                return None
            return self.setpoint

    def stream_rate(self, now, window=1.0):
        """Setpoints per second received over the last ``window`` seconds."""
        return sum(1 for t in self.setpoint_times if now - t <= window) / window

    def _ack(self, msg, result):
        self._send('command_ack', msg.command, result, 0, 0, msg.get_srcSystem(),
                   msg.get_srcComponent())

    def _command(self, msg, now):
        cmd = msg.command
        if cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = msg.param1 > 0.5
            if arm and self.refuse_arm:
                self.statustext(self.refuse_arm, mavlink2.MAV_SEVERITY_CRITICAL)
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            self.armed = arm
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            if self.autopilot == 'px4':
                mode = (int(msg.param3) << 24) | (int(msg.param2) << 16)
            else:
                mode = int(msg.param2)
            offboard = fw.is_offboard(self.autopilot, mode)
            if self.refuse_mode and offboard:
                self.statustext(self.refuse_mode)
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            if offboard and self.autopilot == 'px4' and self.stream_rate(now) <= 2.0:
                self.statustext('Switching to Offboard is currently not available')
                self._ack(msg, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
                return
            self.custom_mode = mode
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        elif cmd == mavlink2.MAV_CMD_DO_FLIGHTTERMINATION and msg.param1 > 0.5:
            self.terminated = True
            self.armed = False
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) in self.intervals:
            mid, us = int(msg.param1), msg.param2
            rate = self.default_rates[mid] if us == 0 else (0.0 if us < 0 else 1e6 / us)
            self.intervals[mid] = 1.0 / rate if rate > 0 else 0.0
            self.next_due[mid] = now
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
        else:
            self._ack(msg, mavlink2.MAV_RESULT_UNSUPPORTED)

    def _failsafes(self, now):
        timeout = self.params[TIMEOUT_PARAM[self.autopilot]]
        lost = self.last_setpoint_t is None or now - self.last_setpoint_t > timeout
        if self.autopilot == 'px4':
            if self.custom_mode == self.offboard_mode and lost:
                self.custom_mode = self.failsafe_mode
                self.failovers.append(now)
                self.statustext('Failsafe activated: offboard signal lost',
                                mavlink2.MAV_SEVERITY_CRITICAL)
                self.send_heartbeat()
        elif (fw.is_offboard(self.autopilot, self.custom_mode) and lost and self.setpoint
              is not None and not self.guided_timeout):
            # mode_guided.cpp angle_control_run: level, climb rate 0, stay in GUIDED.
            self.guided_timeout = True
            self.setpoint = fw.level_setpoint(self.reported_attitude(now)[0], now)
            self.failovers.append(now)

    # ---------------------------------------------------------------- test helpers
    def messages(self, mtype, since=0.0, sysid=None):
        """Received messages of type ``mtype`` after time ``since`` (optionally from ``sysid``)."""
        with self.lock:
            return [m for (t, m) in self.received if t >= since and m.get_type() == mtype
                    and (sysid is None or m.get_srcSystem() == sysid)]

    def first_sent(self, mtype, since, predicate=lambda armed, mode: True):
        """Time of the first frame of ``mtype`` sent after ``since`` that matches, or None."""
        with self.lock:
            for t, name, armed, mode in self.sent:
                if t >= since and name == mtype and predicate(armed, mode):
                    return t
        return None

    @property
    def in_offboard(self):
        """True while in the offboard (or guided) mode."""
        return fw.is_offboard(self.autopilot, self.custom_mode)


def main(argv=None):
    """Run a simulated autopilot until Ctrl-C (bench checks)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--url', default='udpout:127.0.0.1:14540')
    ap.add_argument('--sysid', type=int, default=1)
    ap.add_argument('--compid', type=int, default=1)
    ap.add_argument('--autopilot', choices=('px4', 'ardupilot'), default='px4')
    ap.add_argument('--duration', type=float, default=math.inf, help='s, then exit')
    args = ap.parse_args(argv)
    sim = SimAutopilot(args.url, args.sysid, args.compid, args.autopilot).start()
    t_end = time.monotonic() + args.duration
    try:
        while time.monotonic() < t_end:
            time.sleep(1.0)
            print(f'sysid {sim.sysid}: armed={sim.armed} mode={sim.mode} '
                  f'setpoints/s={sim.stream_rate(time.monotonic()):.1f} '
                  f'received={len(sim.received)}', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()


if __name__ == '__main__':
    main()
