"""Supervision of one autopilot: armed state, mode, reboot and silence, against what we asked.

The bridge tells the supervisor what it expects (:meth:`Supervisor.expect`: armed after a
successful ``arm``, in the offboard mode after ``set_offboard``) and feeds it every HEARTBEAT,
every ``time_boot_ms`` and the arrival time of every frame. A departure from the expectation that
we did not request is a :class:`Fault`, detected at the frame that shows it (the HEARTBEAT with
the armed flag cleared or another mode, the first frame whose ``time_boot_ms`` went back) or, for
silence, ``silence_timeout_s`` after the last frame. A fault latches: it is cleared only by
:meth:`Supervisor.clear`, which the bridge calls when the operator re-engages (``set_offboard``),
so streaming never resumes on its own to an autopilot that rebooted or left offboard.
Pure logic, no I/O; times are the link's clock [s].
"""

from dataclasses import dataclass
import math

from paduav_control.bridge.modes import custom_mode_matches, mode_name

AUTOPILOT_IDS = {'px4': 12, 'ardupilot': 3}   # MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA


@dataclass
class Fault:
    """A latched loss of the expected armed/offboard state.

    Attributes
    ----------
    kind : 'disarmed', 'mode_left', 'reboot', 'silent', 'stale_command', 'partner',
        'emergency'.
    text : what happened, for the operator.
    t : link clock [s] when the bridge detected it.
    evidence_t : link clock [s] of the frame that showed it (receipt), or of the last frame
        before the silence.
    """

    kind: str
    text: str
    t: float
    evidence_t: float


class Supervisor:
    """State machine of one subplane's autopilot as seen by the bridge.

    Parameters
    ----------
    autopilot : 'px4' or 'ardupilot' (configured firmware).
    offboard_custom_mode : HEARTBEAT.custom_mode of the configured offboard mode.
    silence_timeout_s : float
        No frame at all for this long [s] while engaged is a fault.
    """

    def __init__(self, autopilot, offboard_custom_mode, silence_timeout_s, events=None):
        self.autopilot = autopilot
        self.offboard_cm = offboard_custom_mode
        self.silence_timeout_s = silence_timeout_s
        self.expect_armed = False
        self.expect_offboard = False
        self.fault = None
        self.last_frame_t = None
        self.time_boot_ms = None
        self.boot_check_pending = False
        self.heartbeat_autopilot = None
        self.reboots = 0
        self.events = [] if events is None else events   # (t, text), the link's event log

    # ---------------------------------------------------------------- expectations
    @property
    def engaged(self):
        """True while we expect the autopilot armed or in the offboard mode."""
        return self.expect_armed or self.expect_offboard

    def expect(self, armed=None, offboard=None):
        """Set what we requested (None: unchanged)."""
        if armed is not None:
            self.expect_armed = bool(armed)
        if offboard is not None:
            self.expect_offboard = bool(offboard)

    def clear(self):
        """Operator re-engages: forget the latched fault."""
        self.fault = None

    def raise_fault(self, kind, text, now, evidence_t=None):
        """Latch a fault (the first one stays); expectations are dropped. Returns it or None."""
        if self.fault is not None:
            return None
        self.fault = Fault(kind, text, now, now if evidence_t is None else evidence_t)
        self.expect_armed = self.expect_offboard = False
        self.events.append((now, f'FAULT {kind}: {text}'))
        return self.fault

    # ---------------------------------------------------------------- inputs
    @property
    def autopilot_matches(self):
        """True once a HEARTBEAT came from the configured firmware (None: none seen yet)."""
        if self.heartbeat_autopilot is None:
            return None
        return self.heartbeat_autopilot == AUTOPILOT_IDS[self.autopilot]

    def on_frame(self, now):
        """Any frame of the autopilot arrived at ``now``."""
        if self.last_frame_t is not None and now - self.last_frame_t > self.silence_timeout_s:
            self.boot_check_pending = True
        self.last_frame_t = now

    def on_heartbeat(self, now, armed, custom_mode, autopilot_id):
        """HEARTBEAT content; returns a new Fault or None."""
        self.heartbeat_autopilot = int(autopilot_id)
        if self.expect_armed and not armed:
            return self.raise_fault('disarmed', 'disarmed without our request', now)
        if self.expect_offboard and not custom_mode_matches(self.autopilot, self.offboard_cm,
                                                            custom_mode):
            return self.raise_fault(
                'mode_left', f'left {mode_name(self.autopilot, self.offboard_cm)} for '
                f'{mode_name(self.autopilot, custom_mode)} without our request', now)
        return None

    def on_time_boot(self, now, time_boot_ms):
        """``time_boot_ms`` of a frame; returns a new Fault or None.

        A reboot is the autopilot's time since boot having gone back across a silence: the
        first reading after frames stopped for more than ``silence_timeout_s`` (a reboot always
        silences the link for the boot time) is below the last one before it. Readings within
        a live stream are not judged (a forged or corrupted frame cannot fake a reboot there).
        """
        prev, self.time_boot_ms = self.time_boot_ms, int(time_boot_ms) & 0xFFFFFFFF
        judge, self.boot_check_pending = self.boot_check_pending, False
        if prev is None or not judge or (self.time_boot_ms - prev) & 0xFFFFFFFF < 0x80000000:
            return None
        self.reboots += 1
        text = f'rebooted (time since boot {prev / 1000:.1f} s -> {time_boot_ms / 1000:.1f} s)'
        self.events.append((now, text))
        if self.fault is not None and self.fault.kind == 'silent':
            self.fault.text += '; then ' + text
        if self.engaged:
            return self.raise_fault('reboot', text, now)
        return None

    def check_silence(self, now):
        """Returns a new Fault when engaged and nothing arrived for ``silence_timeout_s``."""
        if not self.engaged or self.last_frame_t is None:
            return None
        gap = now - self.last_frame_t
        if gap > self.silence_timeout_s:
            return self.raise_fault('silent', f'no frame for {gap:.2f} s (streams silent)', now,
                                    self.last_frame_t)
        return None

    def silent_for(self, now):
        """Seconds since the last frame (inf before the first)."""
        return math.inf if self.last_frame_t is None else now - self.last_frame_t
