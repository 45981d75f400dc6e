"""A simulated autopilot that follows PX4's offboard rules, for the bridge tests and bench checks.

It is a MAVLink 2 peer on a real UDP socket. It sends HEARTBEAT (1 Hz), SYS_STATUS (1 Hz) and
ATTITUDE_QUATERNION (50 Hz), ACKs COMMAND_LONG (ARM_DISARM, DO_SET_MODE), and applies PX4's
offboard rules: OFFBOARD is refused unless setpoints (SET_ATTITUDE_TARGET,
SET_ACTUATOR_CONTROL_TARGET, SET_POSITION_TARGET_LOCAL_NED) arrived faster than 2 Hz over the last
second, and once in OFFBOARD a gap longer than COM_OF_LOSS_T switches it to AUTO.LOITER (the
failsafe) with a STATUSTEXT. ``autopilot='ardupilot'`` uses ArduCopter mode numbers instead
(GUIDED_NOGPS = 20, failsafe after GUID_TIMEOUT to LAND).

Every frame received is decoded and kept in :attr:`SimAutopilot.received` (its own frame,
NED/FRD), which is what the tests compare with the commands.

Command line (bench check, e.g. through MAVProxy)::

    python3 -m paduav_control.bridge.testing.sim_autopilot --url udpout:127.0.0.1:14540 --sysid 1
"""

import argparse
from collections import deque
import math
import socket
import threading
import time

from pymavlink.dialects.v20 import common as mavlink2

SETPOINT_TYPES = ('SET_ATTITUDE_TARGET', 'SET_ACTUATOR_CONTROL_TARGET',
                  'SET_POSITION_TARGET_LOCAL_NED')


class _Out:
    def __init__(self, sim):
        self.sim = sim

    def write(self, buf):
        self.sim._write(buf)


class SimAutopilot:
    """Simulated PX4 (or ArduCopter) on UDP.

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT`` (send to the bridge's udpin port, as PX4's offboard link does) or
        ``udpin:HOST:PORT`` (listen; replies go to the last sender).
    sysid, compid : int
        Its MAVLink system and component ids.
    autopilot : 'px4' or 'ardupilot'
    com_of_loss_t : float
        Offboard loss timeout [s] (PX4 COM_OF_LOSS_T, default 1 s; ArduPilot GUID_TIMEOUT 3 s).
    attitude_rate_hz : float
        ATTITUDE_QUATERNION rate [Hz].
    signing_key : bytes, optional
        32-byte MAVLink 2 signing key; unsigned frames are then rejected.
    """

    def __init__(self, url, sysid=1, compid=1, autopilot='px4', com_of_loss_t=1.0,
                 attitude_rate_hz=50.0, signing_key=None):
        scheme, _, rest = url.partition(':')
        host, _, port = rest.rpartition(':')
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if scheme == 'udpin':
            self.sock.bind((host, int(port)))
            self.peer = None
        else:
            self.sock.bind(('127.0.0.1', 0))
            self.peer = (host, int(port))
        self.sock.setblocking(False)
        self.sysid, self.compid = sysid, compid
        self.autopilot = autopilot
        self.com_of_loss_t = com_of_loss_t
        self.attitude_period = 1.0 / attitude_rate_hz
        self.mav = mavlink2.MAVLink(_Out(self), srcSystem=sysid, srcComponent=compid)
        self.parser = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser.robust_parsing = True
        if signing_key:
            from paduav_control.bridge.link import signing_timestamp
            for m, out in ((self.mav, True), (self.parser, False)):
                m.signing.secret_key = signing_key
                m.signing.sign_outgoing = out
                m.signing.link_id = 0
                m.signing.timestamp = signing_timestamp()
        self.lock = threading.RLock()
        self.armed = False
        if autopilot == 'px4':
            self.custom_mode = 3 << 16          # POSCTL
            self.offboard_mode = 6 << 16
            self.failsafe_mode = (3 << 24) | (4 << 16)   # AUTO.LOITER
        else:
            self.custom_mode = 0                # STABILIZE
            self.offboard_mode = 20             # GUIDED_NOGPS
            self.failsafe_mode = 9              # LAND
        self.q = [1.0, 0.0, 0.0, 0.0]           # attitude FRD -> NED (w, x, y, z)
        self.rates = [0.0, 0.0, 0.0]            # rad/s FRD
        self.refuse_arm = ''                    # non-empty: deny arming with this STATUSTEXT
        self.refuse_mode = ''
        self.drop_acks = 0                      # ignore this many COMMAND_LONGs (no ACK)
        self.heartbeats_enabled = True
        self.attitude_enabled = True            # ATTITUDE_QUATERNION on/off
        self.silent = False                     # send nothing at all
        self.received = []                      # (t, msg) of every decoded frame, any source
        self.setpoint_times = deque(maxlen=1000)
        self.last_setpoint_t = None
        self.failovers = []                     # times the offboard failsafe engaged
        self.commands = []                      # (t, command, params, confirmation)
        self.bad_frames = 0
        self._stop = threading.Event()
        self._thread = None
        self.t0 = time.monotonic()

    # ---------------------------------------------------------------- plumbing
    @property
    def address(self):
        """(host, port) of its socket."""
        return self.sock.getsockname()

    def _write(self, buf):
        if self.peer is not None and not self.silent:
            try:
                self.sock.sendto(buf, self.peer)
            except OSError:
                pass

    def start(self):
        """Start its thread."""
        self._thread = threading.Thread(target=self._run, name='sim-autopilot', daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop its thread and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.sock.close()

    def _run(self):
        import select
        next_hb = next_att = next_sys = time.monotonic()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.sock], [], [], 0.005)
            except (OSError, ValueError):
                break
            if ready:
                for _ in range(256):
                    try:
                        data, addr = self.sock.recvfrom(65535)
                    except (BlockingIOError, ConnectionRefusedError):
                        break
                    except OSError:
                        break
                    with self.lock:
                        if self.peer is None:
                            self.peer = addr
                        for msg in self.parser.parse_buffer(data) or []:
                            self._on_msg(msg)
            now = time.monotonic()
            with self.lock:
                if now >= next_hb:
                    next_hb = now + 1.0
                    if self.heartbeats_enabled:
                        self.send_heartbeat()
                if now >= next_sys:
                    next_sys = now + 1.0
                    if self.heartbeats_enabled:
                        self.mav.sys_status_send(0, 0, 0, 250, 16200, 520, 80, 0, 0, 0, 0, 0, 0)
                if now >= next_att:
                    next_att = now + self.attitude_period
                    if self.heartbeats_enabled and self.attitude_enabled:
                        self.mav.attitude_quaternion_send(
                            int((now - self.t0) * 1000) & 0xFFFFFFFF, *self.q, *self.rates)
                self._check_offboard(now)

    def send_heartbeat(self):
        """Send one HEARTBEAT with the current armed state and mode."""
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        ap = mavlink2.MAV_AUTOPILOT_PX4 if self.autopilot == 'px4' else \
            mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        self.mav.heartbeat_send(
            mavlink2.MAV_TYPE_QUADROTOR, ap, base, self.custom_mode,
            mavlink2.MAV_STATE_ACTIVE if self.armed else mavlink2.MAV_STATE_STANDBY)

    def statustext(self, text, severity=mavlink2.MAV_SEVERITY_WARNING):
        """Send a STATUSTEXT."""
        self.mav.statustext_send(severity, text.encode('ascii')[:50])

    # ---------------------------------------------------------------- behaviour
    def _on_msg(self, msg):
        now = time.monotonic()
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
        elif mtype == 'COMMAND_LONG':
            self.commands.append((now, msg.command, (msg.param1, msg.param2, msg.param3),
                                  msg.confirmation))
            if self.drop_acks > 0:
                self.drop_acks -= 1
                return
            self._command(msg, now)

    def stream_rate(self, now, window=1.0):
        """Setpoints per second received over the last ``window`` seconds."""
        return sum(1 for t in self.setpoint_times if now - t <= window) / window

    def _ack(self, msg, result):
        self.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(),
                                  msg.get_srcComponent())

    def _command(self, msg, now):
        if msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = msg.param1 > 0.5
            if arm and self.refuse_arm:
                self.statustext(self.refuse_arm, mavlink2.MAV_SEVERITY_CRITICAL)
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            self.armed = arm
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        elif msg.command == mavlink2.MAV_CMD_DO_SET_MODE:
            if self.autopilot == 'px4':
                mode = (int(msg.param3) << 24) | (int(msg.param2) << 16)
                is_offboard = int(msg.param2) == 6
            else:
                mode = int(msg.param2)
                is_offboard = mode in (4, 20)
            if self.refuse_mode and is_offboard:
                self.statustext(self.refuse_mode)
                self._ack(msg, mavlink2.MAV_RESULT_DENIED)
                return
            if is_offboard and self.autopilot == 'px4' and self.stream_rate(now) <= 2.0:
                self.statustext('Switching to Offboard is currently not available')
                self._ack(msg, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
                return
            self.custom_mode = mode
            self._ack(msg, mavlink2.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        else:
            self._ack(msg, mavlink2.MAV_RESULT_UNSUPPORTED)

    def _check_offboard(self, now):
        if self.custom_mode != self.offboard_mode:
            return
        if self.last_setpoint_t is None or now - self.last_setpoint_t > self.com_of_loss_t:
            self.custom_mode = self.failsafe_mode
            self.failovers.append(now)
            self.statustext('Failsafe activated: offboard signal lost',
                            mavlink2.MAV_SEVERITY_CRITICAL)
            self.send_heartbeat()

    # ---------------------------------------------------------------- test helpers
    def messages(self, mtype, since=0.0, sysid=None):
        """Received messages of type ``mtype`` after time ``since`` (optionally from ``sysid``)."""
        with self.lock:
            return [m for (t, m) in self.received if t >= since and m.get_type() == mtype
                    and (sysid is None or m.get_srcSystem() == sysid)]

    @property
    def in_offboard(self):
        """True while in the offboard (or guided) mode."""
        return self.custom_mode == self.offboard_mode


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
            print(f'sysid {sim.sysid}: armed={sim.armed} mode={sim.custom_mode} '
                  f'setpoints/s={sim.stream_rate(time.monotonic()):.1f} '
                  f'received={len(sim.received)}', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()


if __name__ == '__main__':
    main()
