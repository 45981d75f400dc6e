"""Firmware rules of the simulated autopilot: what PX4 and ArduCopter make of a setpoint.

Pure functions and data, no I/O; used by :class:`~.sim_autopilot.SimAutopilot`. Each rule names
the firmware source it follows (``docs/mavlink_bridge.md``, "type_mask per firmware").
"""

from dataclasses import dataclass, field
import math

import numpy as np

from paduav_control.bridge import frames
from paduav_control.bridge.modes import (
    ARDUCOPTER_MODE_BY_NAME,
    mode_name,
    px4_custom_mode,
    PX4_MODE_BY_NAME,
)

KIND_ATTITUDE, KIND_RATES, KIND_ACTUATOR = 'attitude', 'rates', 'actuator'
RATE_BITS = 7
TM_THROTTLE_IGNORE = 64
TM_ATTITUDE_IGNORE = 128
WPNAV_SPEED_UP, WPNAV_SPEED_DN = 2.5, 1.5   # m/s, ArduCopter defaults (climb-rate reading)

DEFAULT_PARAMS = {
    # PX4: COM_OF_LOSS_T [s] offboard loss timeout, COM_OBL_RC_ACT (0: position mode)
    'px4': {'COM_OF_LOSS_T': 1.0, 'COM_OBL_RC_ACT': 0.0},
    # ArduCopter: GUID_OPTIONS bit 3 = thrust is thrust; GUID_TIMEOUT [s]
    'ardupilot': {'GUID_OPTIONS': 8.0, 'GUID_TIMEOUT': 3.0},
}
# Streams after boot [Hz] per message id (0 HEARTBEAT, 1 SYS_STATUS, 31 ATTITUDE_QUATERNION):
# PX4's onboard MAVLink mode streams the attitude quaternion; ArduCopter has it in no stream
# group (SRn_EXTRA1 carries ATTITUDE), so only SET_MESSAGE_INTERVAL turns it on.
DEFAULT_RATES_HZ = {
    'px4': {0: 1.0, 1: 1.0, 31: 50.0},
    'ardupilot': {0: 1.0, 1: 1.0, 31: 0.0},
}
BOOT_MODE = {'px4': 'POSCTL', 'ardupilot': 'STABILIZE'}
OFFBOARD_MODES = {'px4': ('OFFBOARD',), 'ardupilot': ('GUIDED', 'GUIDED_NOGPS')}
FAILSAFE_MODE = {'px4': 'AUTO.LOITER'}   # COM_OBL_RC_ACT as configured on the test vehicles


def custom_mode(autopilot, name):
    """HEARTBEAT.custom_mode of mode ``name``."""
    if autopilot == 'px4':
        return px4_custom_mode(*PX4_MODE_BY_NAME[name])
    return ARDUCOPTER_MODE_BY_NAME[name]


def is_offboard(autopilot, cm):
    """True when custom_mode ``cm`` is a mode in which external setpoints are flown."""
    name = mode_name(autopilot, cm)
    return name in OFFBOARD_MODES[autopilot]


@dataclass
class AcceptedSetpoint:
    """The setpoint the simulated firmware flies, after its own reading of the message.

    Attributes
    ----------
    kind : 'attitude', 'rates' or 'actuator'.
    t : receipt time [s, the autopilot's clock].
    type_mask : the message's type_mask (SET_ATTITUDE_TARGET).
    q : (4,) attitude FRD -> NED (w, x, y, z), or None (kind 'rates').
    rates : (3,) body rates [rad/s, FRD] the firmware uses (feed-forward with 'attitude'),
        NaN where ignored.
    thrust : normalised collective thrust [0, 1] (NaN when it is read as a climb rate).
    climb_rate : climb rate [m/s, up] when the thrust field is read as one (ArduCopter without
        GUID_OPTIONS bit 3, and its GUID_TIMEOUT level-off), else NaN.
    controls : (8,) actuator controls (kind 'actuator').
    failsafe : True when this is the firmware's own failsafe setpoint, not ours.
    """

    kind: str
    t: float
    type_mask: int = 0
    q: np.ndarray = None
    rates: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    thrust: float = math.nan
    climb_rate: float = math.nan
    controls: np.ndarray = None
    failsafe: bool = False


def read_attitude_target(autopilot, msg, now, params):
    """Interpret SET_ATTITUDE_TARGET as the firmware does; return (setpoint or None, why).

    PX4 (``mavlink_receiver.cpp``, ``handle_message_set_attitude_target``): attitude unless bit
    8 (128) is set, then rates when the roll and pitch bits are clear; with the attitude, the yaw
    rate (bit 3 clear) becomes a yaw feed-forward. ArduCopter (``GCS_MAVLink_Copter.cpp``,
    ``handle_message_set_attitude_target``): rates are all or none (a partial mask is rejected),
    the quaternion must be unit within 1e-3, and the thrust field is a climb rate unless
    GUID_OPTIONS bit 3 is set (``mode_guided.cpp``, ``set_attitude_target_provides_thrust``).
    """
    mask = int(msg.type_mask)
    q = np.array(msg.q, dtype=float)
    rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate], float)
    values = np.concatenate([q, rates, [msg.thrust]])
    if not np.all(np.isfinite(values)):
        return None, 'non-finite field'
    use_att = not mask & TM_ATTITUDE_IGNORE
    if mask & TM_THROTTLE_IGNORE:
        return None, 'thrust ignored: not flown by the simulated firmware'
    if autopilot == 'px4':
        used = rates.copy()
        for k in range(3):
            if mask & (1 << k):
                used[k] = math.nan
        if use_att:
            ff = np.array([math.nan, math.nan, used[2]])
            return AcceptedSetpoint(KIND_ATTITUDE, now, mask, q, ff, float(msg.thrust)), ''
        if not (mask & 1 or mask & 2):
            return AcceptedSetpoint(KIND_RATES, now, mask, None, used, float(msg.thrust)), ''
        return None, 'neither attitude nor rates'
    bits = mask & RATE_BITS
    if bits not in (0, RATE_BITS):
        return None, f'partial rate mask {bits}: ArduCopter rejects it'
    if use_att and abs(np.linalg.norm(q) - 1.0) > 1e-3:
        return None, 'quaternion not unit within 1e-3'
    used = rates if bits == 0 else np.full(3, math.nan)
    thrust_is_thrust = int(params.get('GUID_OPTIONS', 0)) & 8
    thrust = float(np.clip(msg.thrust, -1.0, 1.0)) if thrust_is_thrust else math.nan
    u = float(np.clip(msg.thrust, 0.0, 1.0))
    climb = math.nan if thrust_is_thrust else (u - 0.5) * 2.0 * (
        WPNAV_SPEED_UP if u > 0.5 else WPNAV_SPEED_DN)
    kind = KIND_ATTITUDE if use_att else KIND_RATES
    return AcceptedSetpoint(kind, now, mask, q if use_att else None, used, thrust, climb), ''


def level_setpoint(q_wxyz, now):
    """ArduCopter's GUID_TIMEOUT reaction: level at the current yaw, climb rate 0."""
    yaw = frames.yaw_of(frames.wxyz_to_xyzw(q_wxyz))
    q = np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
    return AcceptedSetpoint(KIND_ATTITUDE, now, RATE_BITS, q, np.full(3, math.nan), math.nan,
                            0.0, failsafe=True)
