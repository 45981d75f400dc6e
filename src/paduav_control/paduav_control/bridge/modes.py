"""Flight-mode numbers of PX4 and ArduPilot Copter, and the MAV_CMD_DO_SET_MODE parameters.

PX4 packs its mode into HEARTBEAT.custom_mode as ``(sub_mode << 24) | (main_mode << 16)``; the
mode is set with MAV_CMD_DO_SET_MODE, param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1),
param2 = main mode, param3 = sub mode. OFFBOARD is main mode 6.
ArduPilot Copter uses the mode number itself as custom_mode and as param2; GUIDED is 4 and
GUIDED_NOGPS is 20.
"""

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

PX4_MAIN_MODES = {
    1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 4: 'AUTO', 5: 'ACRO', 6: 'OFFBOARD',
    7: 'STABILIZED', 8: 'RATTITUDE',
}
PX4_AUTO_SUB_MODES = {
    1: 'READY', 2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND', 8: 'FOLLOW_TARGET',
    9: 'PRECLAND',
}
PX4_MODE_BY_NAME = {
    'MANUAL': (1, 0), 'ALTCTL': (2, 0), 'POSCTL': (3, 0), 'ACRO': (5, 0), 'OFFBOARD': (6, 0),
    'STABILIZED': (7, 0), 'AUTO.LOITER': (4, 3), 'AUTO.LAND': (4, 6), 'AUTO.RTL': (4, 5),
    'AUTO.TAKEOFF': (4, 2), 'AUTO.MISSION': (4, 4),
}

ARDUCOPTER_MODES = {
    0: 'STABILIZE', 1: 'ACRO', 2: 'ALT_HOLD', 3: 'AUTO', 4: 'GUIDED', 5: 'LOITER', 6: 'RTL',
    7: 'CIRCLE', 9: 'LAND', 11: 'DRIFT', 13: 'SPORT', 14: 'FLIP', 15: 'AUTOTUNE', 16: 'POSHOLD',
    17: 'BRAKE', 18: 'THROW', 19: 'AVOID_ADSB', 20: 'GUIDED_NOGPS', 21: 'SMART_RTL',
}
ARDUCOPTER_MODE_BY_NAME = {name: num for num, name in ARDUCOPTER_MODES.items()}

AUTOPILOTS = ('px4', 'ardupilot')


class ModeError(ValueError):
    """Unknown mode name for the configured autopilot."""


def px4_custom_mode(main_mode, sub_mode=0):
    """HEARTBEAT.custom_mode of a PX4 (main, sub) mode."""
    return (int(sub_mode) << 24) | (int(main_mode) << 16)


def mode_name(autopilot, custom_mode):
    """Human-readable mode of HEARTBEAT.custom_mode for ``autopilot`` ('px4' or 'ardupilot')."""
    if autopilot == 'px4':
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        name = PX4_MAIN_MODES.get(main, f'PX4_MODE_{main}')
        if main == 4:
            name += '.' + PX4_AUTO_SUB_MODES.get(sub, str(sub))
        return name
    return ARDUCOPTER_MODES.get(custom_mode, f'MODE_{custom_mode}')


def set_mode_params(autopilot, name):
    """MAV_CMD_DO_SET_MODE params (p1, p2, p3) and the expected custom_mode for mode ``name``."""
    if autopilot == 'px4':
        if name not in PX4_MODE_BY_NAME:
            raise ModeError(f'unknown PX4 mode {name!r}; known: {sorted(PX4_MODE_BY_NAME)}')
        main, sub = PX4_MODE_BY_NAME[name]
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)), \
            px4_custom_mode(main, sub)
    if autopilot == 'ardupilot':
        if name not in ARDUCOPTER_MODE_BY_NAME:
            raise ModeError(
                f'unknown ArduCopter mode {name!r}; known: {sorted(ARDUCOPTER_MODE_BY_NAME)}')
        num = ARDUCOPTER_MODE_BY_NAME[name]
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(num), 0.0), num
    raise ModeError(f'unknown autopilot {autopilot!r}; expected one of {AUTOPILOTS}')


def set_mode_params_raw(autopilot, custom_mode):
    """MAV_CMD_DO_SET_MODE params to go back to a raw HEARTBEAT.custom_mode."""
    if autopilot == 'px4':
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))
    return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode), 0.0)


def custom_mode_matches(autopilot, expected, actual):
    """True when HEARTBEAT.custom_mode ``actual`` is the mode ``expected``.

    PX4 sub mode 0 in ``expected`` matches any sub mode of that main mode.
    """
    if autopilot == 'px4':
        if (expected >> 24) & 0xFF == 0:
            return (expected >> 16) & 0xFF == (actual >> 16) & 0xFF
    return expected == actual
