"""Command validation and the three output profiles (pure functions, no I/O).

A :class:`~paduav_control.core.types.SubplaneCommand` (ENU/FLU, SI units) either becomes a
:class:`Setpoint` in the autopilot's conventions (NED/FRD, normalised thrust) or is rejected with a
reason. Rejected commands never reach the wire. Two kinds of limits are distinguished:

* plausibility limits (``Limits``): a NaN, an Inf or a value far beyond anything the vehicle can do
  is a fault upstream; the command is rejected and the subplane goes to its safe action;
* actuator limits (calibration range, ``torque_max_nm``): the value is clipped and the setpoint is
  marked saturated (counted and reported).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from paduav_control.bridge import frames, heading

# SET_ATTITUDE_TARGET type_mask bits (MAVLink common.xml, ATTITUDE_TARGET_TYPEMASK).
TM_ROLL_RATE_IGNORE = 1
TM_PITCH_RATE_IGNORE = 2
TM_YAW_RATE_IGNORE = 4
TM_THROTTLE_IGNORE = 64
TM_ATTITUDE_IGNORE = 128

TM_RATES_IGNORE = TM_ROLL_RATE_IGNORE | TM_PITCH_RATE_IGNORE | TM_YAW_RATE_IGNORE  # 7

# SET_ATTITUDE_TARGET type_mask per (firmware, profile, rate feed-forward); docs/mavlink_bridge.md
# gives the firmware source each entry rests on. Rates are all or none (ArduCopter rejects a
# partial rate mask); rate feed-forward is sent only where the configuration asks for it.
TYPE_MASKS = {
    ('px4', 'attitude_thrust', False): TM_RATES_IGNORE,
    ('px4', 'attitude_thrust', True): 0,
    ('px4', 'rates_thrust', False): TM_ATTITUDE_IGNORE,
    ('ardupilot', 'attitude_thrust', False): TM_RATES_IGNORE,
    ('ardupilot', 'attitude_thrust', True): 0,
    ('ardupilot', 'rates_thrust', False): TM_ATTITUDE_IGNORE,
}


def type_mask(cfg):
    """SET_ATTITUDE_TARGET type_mask of subplane ``cfg`` (:data:`TYPE_MASKS`)."""
    profile = cfg.profile
    ff = bool(cfg.rate_feedforward) and profile == 'attitude_thrust'
    return TYPE_MASKS[(cfg.autopilot, profile, ff)]


KIND_ATTITUDE = 'attitude_target'
KIND_ACTUATOR = 'actuator_controls'


@dataclass
class Setpoint:
    """One setpoint in the autopilot's conventions.

    Attributes
    ----------
    kind : 'attitude_target' (SET_ATTITUDE_TARGET) or 'actuator_controls'
        (SET_ACTUATOR_CONTROL_TARGET, group 0).
    type_mask : SET_ATTITUDE_TARGET type_mask.
    q : (4,) attitude FRD -> NED, (w, x, y, z) (MAVLink order).
    rates : (3,) body rates [rad/s; FRD].
    thrust : normalised collective thrust in [0, 1].
    controls : (8,) actuator group 0: roll, pitch, yaw torque in [-1, 1] (FRD), throttle [0, 1].
    saturated : True when thrust or torque was clipped.
    """

    kind: str = KIND_ATTITUDE
    type_mask: int = 0
    q: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    rates: np.ndarray = field(default_factory=lambda: np.zeros(3))
    thrust: float = 0.0
    controls: np.ndarray = field(default_factory=lambda: np.zeros(8))
    saturated: bool = False


def validate(cmd, cfg):
    """Check a command against the plausibility limits of subplane ``cfg``.

    Parameters
    ----------
    cmd : paduav_control.core.types.SubplaneCommand
    cfg : paduav_control.bridge.config.SubplaneConfig

    Returns
    -------
    str or None
        None when the command may be used, otherwise the reason it is rejected.
    """
    if int(cmd.subplane) != cfg.index:
        return f'command for subplane {cmd.subplane} on subplane {cfg.index} topic'
    values = {
        'thrust': np.atleast_1d(cmd.thrust), 'torque': cmd.torque, 'q_d': cmd.q_d,
        'omega_d': cmd.omega_d, 'beta_d': np.atleast_1d(cmd.beta_d),
    }
    for name, val in values.items():
        arr = np.asarray(val, dtype=float)
        if not np.all(np.isfinite(arr)):
            return f'{name} is not finite'
    lim = cfg.limits
    if cmd.thrust > lim.thrust_n or cmd.thrust < lim.thrust_min_n:
        return f'thrust {cmd.thrust:.4g} N outside [{lim.thrust_min_n}, {lim.thrust_n}] N'
    torque = np.asarray(cmd.torque, dtype=float)
    if torque.shape != (3,) or np.any(np.abs(torque) > lim.torque_nm):
        return f'torque {torque} outside +-{lim.torque_nm} N m'
    omega = np.asarray(cmd.omega_d, dtype=float)
    if omega.shape != (3,) or np.any(np.abs(omega) > lim.rate):
        return f'omega_d {omega} outside +-{lim.rate} rad/s'
    q = np.asarray(cmd.q_d, dtype=float)
    if q.shape != (4,) or abs(float(np.linalg.norm(q)) - 1.0) > lim.quat_norm_tol:
        return f'q_d {q} is not a unit quaternion'
    return None


def encode(cmd, cfg, heading_offset=0.0):
    """Convert a validated command into the :class:`Setpoint` of the subplane's profile.

    ``actuator_controls``: torque FLU -> FRD, each axis divided by ``torque_max_nm`` and clipped
    to [-1, 1]; thrust through the calibration curve into control 3.
    ``attitude_thrust``: ``q_d`` (subplane FLU -> ENU) -> FRD -> NED, type_mask 7 (rates
    ignored), or 0 with ``omega_d`` FLU -> FRD as feed-forward when ``rate_feedforward`` is set.
    ``rates_thrust``: ``omega_d`` FLU -> FRD with the attitude ignored (type_mask 128).
    ``heading_offset`` [rad]: the autopilot's heading offset (``bridge.heading``); ``q_d`` is
    rotated into that autopilot's world first.
    """
    thrust, sat = cfg.thrust_curve.normalise(float(cmd.thrust))
    if cfg.profile == 'actuator_controls':
        tau = frames.vec_flu_to_frd(cmd.torque) / cfg.torque_max_nm
        clipped = np.clip(tau, -1.0, 1.0)
        sat = sat or bool(np.any(clipped != tau))
        controls = np.zeros(8)
        controls[0:3] = clipped
        controls[3] = thrust
        return Setpoint(kind=KIND_ACTUATOR, controls=controls, thrust=thrust, saturated=sat)
    rates = frames.vec_flu_to_frd(cmd.omega_d)
    if cfg.profile == 'attitude_thrust':
        q_d = heading.to_autopilot_frame(cmd.q_d, heading_offset) if heading_offset \
            else cmd.q_d
        q = frames.mavlink_q_from_ros(q_d)
        mask = type_mask(cfg)
        if mask & TM_RATES_IGNORE:
            rates = np.zeros(3)
        return Setpoint(kind=KIND_ATTITUDE, type_mask=mask, q=q, rates=rates, thrust=thrust,
                        saturated=sat)
    if cfg.profile == 'rates_thrust':
        return Setpoint(kind=KIND_ATTITUDE, type_mask=TM_ATTITUDE_IGNORE,
                        q=np.array([1.0, 0.0, 0.0, 0.0]), rates=rates, thrust=thrust,
                        saturated=sat)
    raise ValueError(f'unknown profile {cfg.profile!r}')


def level_hover(cfg, yaw_ned):
    """Safe-action setpoint: level attitude at the current NED yaw [rad], hover thrust, no rates.

    Sent as SET_ATTITUDE_TARGET whatever the profile (the autopilot's own attitude controller then
    levels the subplane).
    """
    q = frames.xyzw_to_wxyz(frames.level_attitude_ned(yaw_ned if math.isfinite(yaw_ned) else 0.0))
    thrust, _ = cfg.thrust_curve.normalise(cfg.hover_thrust_n)
    return Setpoint(kind=KIND_ATTITUDE, type_mask=TM_RATES_IGNORE, q=q, rates=np.zeros(3),
                    thrust=thrust)
