"""Bridge configuration: a ROS 2 parameter tree (``config/bridge.yaml``) as dataclasses.

The schema is flat enough to be passed to the node as ROS 2 parameters (no nested lists):
see ``config/bridge.yaml`` for every key with its unit and default. Keys ending in ``_deg`` are
degrees and are converted to radians when the file is read (``core.params``).
"""

from dataclasses import dataclass, field
import math
import os

import numpy as np

from paduav_control.bridge.calibration import CalibrationError, ThrustCurve
from paduav_control.bridge.modes import AUTOPILOTS, ModeError, set_mode_params
from paduav_control.core import validation
from paduav_control.core.validation import BOOL, FLOAT, INT, Key, STR

PROFILES = ('actuator_controls', 'attitude_thrust', 'rates_thrust')
SAFE_ACTIONS = ('stop_streaming', 'level_hover')
FAILSAFE_POLICIES = ('failsafe_mode', 'stop_streaming')
HEADING_ALIGNMENTS = ('rotate', 'external_heading', 'off')
DEFAULT_FAILSAFE_MODES = {'px4': 'AUTO.LAND', 'ardupilot': 'LAND'}
URL_PREFIXES = ('udpin:', 'udpout:', 'udp:', 'tcp:', 'tcpin:', 'serial:', '/dev/')
MAV_COMP_ID_ONBOARD_COMPUTER = 191
MIN_STREAM_RATE_HZ = 10.0


class ConfigError(ValueError):
    """The bridge configuration is malformed; the message names the key.

    Numbers, strings and booleans are checked by the parameter file's :class:`Key` (the same
    messages: type, finite, range, choices with the nearest one).
    """


@dataclass
class Limits:
    """Plausibility limits: a command outside them is rejected (never sent), not clipped."""

    thrust_n: float = 100.0        # N, |T| above this is a bug upstream, not a saturation
    thrust_min_n: float = -1.0     # N, below this (beyond rounding) is rejected
    torque_nm: float = 10.0        # N m, any |tau_i| component above this is rejected
    rate: float = 20.0             # rad/s, any |omega_d| component above this is rejected
    quat_norm_tol: float = 0.1     # | |q| - 1 | above this is rejected (else q is normalised)


@dataclass
class SubplaneConfig:
    """One subplane's autopilot link and output profile."""

    index: int = 1
    url: str = 'udpin:127.0.0.1:14540'
    baud: int = 921600
    target_system: int = 1
    target_component: int = 1
    source_system: int = 1
    source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER
    autopilot: str = 'px4'
    profile: str = 'attitude_thrust'
    offboard_mode: str = 'OFFBOARD'
    fallback_mode: str = 'previous'
    failsafe_mode: str = 'AUTO.LAND'
    safe_action: str = 'stop_streaming'
    hover_thrust_n: float = 18.41       # N, m_L g / 2 of config/paduav.yaml's vehicle
    rate_feedforward: bool = False      # attitude_thrust: send omega_d too (type_mask 0, not 7)
    torque_max_nm: np.ndarray = field(default_factory=lambda: np.array([2.0, 2.0, 0.5]))
    thrust_curve: ThrustCurve = field(default_factory=lambda: ThrustCurve.linear(40.0))
    signing_key: bytes = b''
    signing_link_id: int = 0
    allow_unsigned: bool = False
    limits: Limits = field(default_factory=Limits)


@dataclass
class BridgeConfig:
    """Whole-bridge settings and the two subplanes."""

    stream_rate_hz: float = 50.0
    send_on_arrival: bool = True
    max_send_rate_hz: float = 500.0
    heartbeat_rate_hz: float = 1.0
    command_timeout_s: float = 0.2
    heartbeat_timeout_s: float = 3.0
    body_attitude_timeout_s: float = 0.5
    ack_timeout_s: float = 0.5
    command_retries: int = 3
    mode_confirm_timeout_s: float = 2.0
    max_off_axis: float = math.radians(15.0)
    status_rate_hz: float = 10.0
    silence_timeout_s: float = 0.3
    attitude_rate_hz: float = 50.0
    sys_status_rate_hz: float = 5.0
    failsafe_policy: str = 'failsafe_mode'
    offboard_loss_timeout_s: float = 1.0
    heading_alignment: str = 'rotate'
    max_heading_offset: float = math.radians(10.0)
    setpoint_time: str = 'clock'
    clock: str = 'steady'
    rate_feedback: bool = False         # rates_thrust: companion attitude loop (bridge.companion)
    rate_feedback_k: np.ndarray = field(default_factory=lambda: np.array([3.0, 6.5, 2.0]))
    rate_feedback_max: np.ndarray = field(    # rad/s, clip of omega_d + K log(R_s^T R_d)
        default_factory=lambda: np.radians([220.0, 220.0, 200.0]))
    subplanes: list = field(default_factory=list)


def _checked(spec, tree, key, default, name):
    """``tree[key]`` (or ``default``) checked by the schema :class:`Key` ``spec``."""
    try:
        return spec.check(tree.get(key, default), f'{name}.{key}')
    except validation.ConfigError as exc:
        raise ConfigError(str(exc)) from None


def _num(tree, key, default, name, lo=None, hi=None, integer=False):
    return _checked(Key(INT if integer else FLOAT, low=lo, high=hi), tree, key, default, name)


def _str(tree, key, default, name, choices=None):
    return _checked(Key(STR, choices=tuple(choices or ())), tree, key, default, name)


def _bool(tree, key, default, name):
    return _checked(Key(BOOL), tree, key, default, name)


def load_signing_key(path):
    """Read a MAVLink 2 signing key: 64 hex characters or exactly 32 raw bytes.

    Parameters
    ----------
    path : str
        Key file; should be readable by the bridge's user only.

    Returns
    -------
    bytes
        The 32-byte secret key.
    """
    try:
        with open(path, 'rb') as stream:
            data = stream.read()
    except OSError as exc:
        raise ConfigError(f'signing_key_file {path!r}: cannot read: {exc}') from exc
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode('ascii'))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return data
    raise ConfigError(
        f'signing_key_file {path!r}: expected 64 hex characters or 32 raw bytes, '
        f'got {len(data)} bytes')


KNOWN_SUBPLANE_KEYS = {
    'url', 'baud', 'target_system', 'target_component', 'source_system', 'source_component',
    'autopilot', 'profile', 'offboard_mode', 'fallback_mode', 'safe_action', 'hover_thrust_n',
    'torque_max_nm', 'thrust_calibration', 'signing_key_file', 'signing_link_id',
    'allow_unsigned', 'limits', 'failsafe_mode', 'rate_feedforward',
}
# time_boot_ms of a setpoint: the bridge's clock, or the stamp of the command it encodes
# (simulation: the lockstep plant keys each setpoint on its step, paduav_sim.sitl)
SETPOINT_TIMES = ('clock', 'command_stamp')
# the bridge's clock: steady (wall), or lockstep (a simulation in lockstep: the wall clock until
# /clock starts moving, then the simulation time; nodes.bridge_runtime.LockstepClock)
CLOCKS = ('steady', 'lockstep')
KNOWN_TOP_KEYS = {
    'stream_rate_hz', 'send_on_arrival', 'max_send_rate_hz', 'heartbeat_rate_hz',
    'command_timeout_s', 'heartbeat_timeout_s', 'body_attitude_timeout_s', 'ack_timeout_s',
    'command_retries', 'mode_confirm_timeout_s', 'max_off_axis', 'status_rate_hz', 'subplane1',
    'subplane2', 'config_file', 'use_sim_time', 'silence_timeout_s', 'attitude_rate_hz',
    'sys_status_rate_hz', 'failsafe_policy', 'offboard_loss_timeout_s', 'heading_alignment',
    'max_heading_offset', 'vehicle_file', 'setpoint_time', 'clock', 'rate_feedback',
    'rate_feedback_k', 'rate_feedback_max',
}


def _vec3(tree, key, default, name, positive):
    value = tree.get(key, default)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'{name}.{key}: expected three numbers, got {value!r}') from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or (
            positive and np.any(arr == 0.0)):
        kind = 'positive' if positive else 'non-negative'
        raise ConfigError(f'{name}.{key}: expected three {kind} numbers, got {value!r}')
    return arr


def _calibration(tree, name):
    cal = tree.get('thrust_calibration', {'type': 'linear', 'thrust_max_n': 40.0})
    if not isinstance(cal, dict):
        raise ConfigError(f'{name}.thrust_calibration: expected a mapping')
    cal = dict(cal)
    if cal.get('type') == 'table':
        # Flat lists keep the file a valid ROS 2 parameter file (no nested lists).
        u, t = cal.get('u'), cal.get('thrust_n')
        if not isinstance(u, list) or not isinstance(t, list) or len(u) != len(t):
            raise ConfigError(
                f'{name}.thrust_calibration: table needs lists u and thrust_n of equal length')
        cal['points'] = list(zip(u, t))
    try:
        return ThrustCurve.from_config(cal)
    except CalibrationError as exc:
        raise ConfigError(f'{name}.thrust_calibration: {exc}') from exc


def _limits(tree, name):
    sec = tree.get('limits', {}) or {}
    if not isinstance(sec, dict):
        raise ConfigError(f'{name}.limits: expected a mapping')
    d = Limits()
    known = {'thrust_n', 'thrust_min_n', 'torque_nm', 'rate', 'quat_norm_tol'}
    for key in sec:
        if key not in known:
            raise ConfigError(f'{name}.limits.{key}: unknown key (known: {sorted(known)})')
    return Limits(
        thrust_n=_num(sec, 'thrust_n', d.thrust_n, name + '.limits', lo=0.0),
        thrust_min_n=_num(sec, 'thrust_min_n', d.thrust_min_n, name + '.limits', hi=0.0),
        torque_nm=_num(sec, 'torque_nm', d.torque_nm, name + '.limits', lo=0.0),
        rate=_num(sec, 'rate', d.rate, name + '.limits', lo=0.0),
        quat_norm_tol=_num(sec, 'quat_norm_tol', d.quat_norm_tol, name + '.limits', lo=0.0,
                           hi=0.5),
    )


def hover_thrust_from_vehicle(path):
    """One subplane's share of the hover thrust, m_L g / 2 [N], from a ``paduav.yaml``."""
    from paduav_control.core.params import load_params, ParamsError
    try:
        vehicle = load_params(path).vehicle
    except ParamsError as exc:
        raise ConfigError(f'vehicle_file: {exc}') from exc
    return 0.5 * vehicle.mass_total * vehicle.gravity


def _vehicle_path(tree, base_dir):
    path = _str(tree, 'vehicle_file', '', 'bridge')
    if path:
        return path if os.path.isabs(path) or not base_dir else os.path.join(base_dir, path)
    if base_dir and os.path.isfile(os.path.join(base_dir, 'paduav.yaml')):
        return os.path.join(base_dir, 'paduav.yaml')
    from paduav_control.core.params import default_config_path, ParamsError
    try:
        return default_config_path()
    except ParamsError as exc:
        raise ConfigError(f'vehicle_file: {exc}') from exc


def endpoint(url):
    """What two links must not share: ('udp', port) for udpin, the device, or the URL."""
    scheme, _, rest = url.partition(':')
    if url.startswith('/dev/'):
        return ('serial', os.path.realpath(url.split(':')[0]))
    if scheme == 'serial':
        return ('serial', os.path.realpath(rest.rsplit(':', 1)[0] if rest.rsplit(':', 1)[-1]
                                           .isdigit() else rest))
    if scheme in ('udpin', 'udp', 'tcpin'):
        port = rest.rpartition(':')[2]
        kind = {'udpin': 'udp', 'udp': 'udp', 'tcpin': 'tcp'}[scheme]
        return None if port == '0' else (kind + ' listen', port)
    return (scheme, rest)


def subplane_from_tree(index, tree, base_dir=None, hover_default=18.41):
    """Validate one ``subplane{index}`` mapping into :class:`SubplaneConfig`."""
    name = f'subplane{index}'
    if not isinstance(tree, dict):
        raise ConfigError(f'{name}: expected a mapping')
    for key in tree:
        if key not in KNOWN_SUBPLANE_KEYS:
            raise ConfigError(f'{name}.{key}: unknown key')
    url = _str(tree, 'url', f'udpin:127.0.0.1:{14540 + index - 1}', name)
    if not url.startswith(URL_PREFIXES):
        raise ConfigError(f'{name}.url: expected udpin:/udpout:/tcp:/serial device, got {url!r}')
    autopilot = _str(tree, 'autopilot', 'px4', name, AUTOPILOTS)
    target_system = _num(tree, 'target_system', index, name, 1, 255, integer=True)
    default_mode = 'OFFBOARD' if autopilot == 'px4' else 'GUIDED_NOGPS'
    offboard_mode = _str(tree, 'offboard_mode', default_mode, name)
    fallback_mode = _str(tree, 'fallback_mode', 'previous', name)
    failsafe_mode = _str(tree, 'failsafe_mode', DEFAULT_FAILSAFE_MODES[autopilot], name)
    try:
        set_mode_params(autopilot, offboard_mode)
        set_mode_params(autopilot, failsafe_mode)
        if fallback_mode != 'previous':
            set_mode_params(autopilot, fallback_mode)
    except ModeError as exc:
        raise ConfigError(f'{name}: {exc}') from exc
    torque_max = tree.get('torque_max_nm', [2.0, 2.0, 0.5])
    try:
        torque_max = np.asarray(torque_max, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f'{name}.torque_max_nm: expected three numbers') from exc
    if torque_max.shape != (3,) or not np.all(np.isfinite(torque_max)) or np.any(torque_max <= 0):
        raise ConfigError(f'{name}.torque_max_nm: expected three positive numbers')
    key_file = _str(tree, 'signing_key_file', '', name)
    key = b''
    if key_file:
        if base_dir and not os.path.isabs(key_file):
            key_file = os.path.join(base_dir, key_file)
        key = load_signing_key(key_file)
    cfg = SubplaneConfig(
        index=index,
        url=url,
        baud=_num(tree, 'baud', 921600, name, 1, 10_000_000, integer=True),
        target_system=target_system,
        target_component=_num(tree, 'target_component', 1, name, 0, 255, integer=True),
        source_system=_num(tree, 'source_system', target_system, name, 1, 255, integer=True),
        source_component=_num(tree, 'source_component', MAV_COMP_ID_ONBOARD_COMPUTER, name,
                              1, 255, integer=True),
        autopilot=autopilot,
        profile=_str(tree, 'profile', 'attitude_thrust', name, PROFILES),
        offboard_mode=offboard_mode,
        fallback_mode=fallback_mode,
        failsafe_mode=failsafe_mode,
        safe_action=_str(tree, 'safe_action', 'stop_streaming', name, SAFE_ACTIONS),
        hover_thrust_n=_num(tree, 'hover_thrust_n', hover_default, name, lo=0.0),
        rate_feedforward=_bool(tree, 'rate_feedforward', False, name),
        torque_max_nm=torque_max,
        thrust_curve=_calibration(tree, name),
        signing_key=key,
        signing_link_id=_num(tree, 'signing_link_id', index, name, 0, 255, integer=True),
        allow_unsigned=_bool(tree, 'allow_unsigned', False, name),
        limits=_limits(tree, name),
    )
    if cfg.profile == 'actuator_controls' and autopilot == 'ardupilot':
        raise ConfigError(f'{name}.profile: ArduPilot has no SET_ACTUATOR_CONTROL_TARGET '
                          'handler; use attitude_thrust or rates_thrust')
    if cfg.limits.thrust_n < cfg.thrust_curve.thrust_max:
        raise ConfigError(f'{name}.limits.thrust_n must be >= the calibration maximum '
                          f'{cfg.thrust_curve.thrust_max} N')
    if cfg.safe_action == 'level_hover' and not (
            cfg.thrust_curve.thrust_min <= cfg.hover_thrust_n <= cfg.thrust_curve.thrust_max):
        raise ConfigError(f'{name}.hover_thrust_n: outside the calibration range')
    return cfg


def config_from_tree(tree, base_dir=None):
    """Validate a whole parameter tree (radians already converted) into :class:`BridgeConfig`."""
    if not isinstance(tree, dict):
        raise ConfigError('bridge configuration: expected a mapping')
    for key in tree:
        if key not in KNOWN_TOP_KEYS:
            raise ConfigError(f'{key}: unknown key')
    name = 'bridge'
    cfg = BridgeConfig(
        stream_rate_hz=_num(tree, 'stream_rate_hz', 50.0, name, MIN_STREAM_RATE_HZ, 500.0),
        send_on_arrival=_bool(tree, 'send_on_arrival', True, name),
        max_send_rate_hz=_num(tree, 'max_send_rate_hz', 500.0, name, MIN_STREAM_RATE_HZ,
                              1000.0),
        heartbeat_rate_hz=_num(tree, 'heartbeat_rate_hz', 1.0, name, 0.2, 10.0),
        command_timeout_s=_num(tree, 'command_timeout_s', 0.2, name, 0.01, 0.9),
        heartbeat_timeout_s=_num(tree, 'heartbeat_timeout_s', 3.0, name, 0.2, 30.0),
        body_attitude_timeout_s=_num(tree, 'body_attitude_timeout_s', 0.5, name, 0.01, 10.0),
        ack_timeout_s=_num(tree, 'ack_timeout_s', 0.5, name, 0.01, 10.0),
        command_retries=_num(tree, 'command_retries', 3, name, 0, 20, integer=True),
        mode_confirm_timeout_s=_num(tree, 'mode_confirm_timeout_s', 2.0, name, 0.0, 30.0),
        max_off_axis=_num(tree, 'max_off_axis', math.radians(15.0), name, 0.0, math.pi),
        status_rate_hz=_num(tree, 'status_rate_hz', 10.0, name, 0.1, 100.0),
        silence_timeout_s=_num(tree, 'silence_timeout_s', 0.3, name, 0.05, 5.0),
        attitude_rate_hz=_num(tree, 'attitude_rate_hz', 50.0, name, 5.0, 500.0),
        sys_status_rate_hz=_num(tree, 'sys_status_rate_hz', 5.0, name, 0.5, 50.0),
        failsafe_policy=_str(tree, 'failsafe_policy', 'failsafe_mode', name, FAILSAFE_POLICIES),
        offboard_loss_timeout_s=_num(tree, 'offboard_loss_timeout_s', 1.0, name, 0.1, 30.0),
        heading_alignment=_str(tree, 'heading_alignment', 'rotate', name, HEADING_ALIGNMENTS),
        max_heading_offset=_num(tree, 'max_heading_offset', math.radians(10.0), name, 0.0,
                                math.pi),
        setpoint_time=_str(tree, 'setpoint_time', 'clock', name, SETPOINT_TIMES),
        clock=_str(tree, 'clock', 'steady', name, CLOCKS),
        rate_feedback=_bool(tree, 'rate_feedback', False, name),
        rate_feedback_k=_vec3(tree, 'rate_feedback_k', [3.0, 6.5, 2.0], name, False),
        rate_feedback_max=_vec3(tree, 'rate_feedback_max', np.radians([220.0, 220.0, 200.0]),
                                name, True),
    )
    if cfg.silence_timeout_s < 3.0 / cfg.attitude_rate_hz:
        raise ConfigError(f'{name}.silence_timeout_s: must cover three ATTITUDE_QUATERNION '
                          f'periods (>= {3.0 / cfg.attitude_rate_hz:.3g} s)')
    subs = [tree.get(f'subplane{i}', {}) for i in (1, 2)]
    hover = None
    if any(isinstance(t, dict) and 'hover_thrust_n' not in t for t in subs):
        hover = hover_thrust_from_vehicle(_vehicle_path(tree, base_dir))
    for i in (1, 2):
        cfg.subplanes.append(subplane_from_tree(i, subs[i - 1], base_dir, hover))
    a, b = cfg.subplanes
    if endpoint(a.url) is not None and endpoint(a.url) == endpoint(b.url):
        raise ConfigError(f'subplane2.url: {b.url!r} is the same endpoint as subplane1.url '
                          f'{a.url!r}; each autopilot needs its own port or device')
    if a.safe_action != b.safe_action:
        raise ConfigError(f'subplane2.safe_action: {b.safe_action!r} differs from subplane1 '
                          f'({a.safe_action!r}); one policy for both subplanes')
    return cfg


def load_config(path):
    """Read and validate ``config/bridge.yaml`` (a ROS 2 parameter file)."""
    from paduav_control.core.params import ParamsError, read_parameter_tree
    try:
        tree = read_parameter_tree(path)
    except ParamsError as exc:
        raise ConfigError(str(exc)) from exc
    return config_from_tree(tree, base_dir=os.path.dirname(os.path.abspath(path)))
