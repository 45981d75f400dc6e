"""Parameters of the simulated subplane flight controllers, from ``config/autopilot.yaml``.

The file is a ROS 2 parameter file read with
:func:`paduav_control.core.params.read_parameter_tree` (``*_deg`` keys already in radians).
Every section and key is checked: an unknown key, a wrong type or an out-of-range value raises
:class:`~paduav_control.core.params.ParamsError` naming the file and the key.

Gains keep PX4's names and units (``MC_ROLL_P`` ... ``MC_YR_INT_LIM``): the rate loop's output
is PX4's normalised torque in [-1, 1], so a tune copied from a PX4 parameter dump means the same
here.
"""

from dataclasses import dataclass, field, fields
import math
import os

import numpy as np

from paduav_control.core.params import default_config_path, ParamsError, read_parameter_tree


@dataclass
class AirframeParams:
    """The subplane quadrotor: quad-X rotor geometry and motors."""

    arm_length: float = 0.225           # m, rotor centre to frame centre
    rotor_thrust_max: float = 10.0      # N, one rotor at full command
    rotor_moment_ratio: float = 0.025   # m, k_m = rotor yaw moment / rotor thrust
    motor_time_constant: float = 0.03   # s, first-order rotor thrust lag (0: none)


@dataclass
class LoopRates:
    """Loop rates of the flight controller."""

    attitude_rate_hz: float = 250.0     # Hz, attitude loop
    rate_rate_hz: float = 1000.0        # Hz, rate loop and allocation


@dataclass
class SensorParams:
    """The autopilot's own gyro and attitude estimate (FRD/NED, as the firmware sees them)."""

    gyro_noise: float = 0.005           # rad/s, white noise std per sample
    #: (6,) rad/s, residual gyro bias, FRD: subplane 1 (x, y, z) then subplane 2 (x, y, z)
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(6))
    attitude_noise: float = math.radians(0.1)   # rad, white noise std per axis
    #: (2,) rad, estimator heading minus the true heading, subplane 1 and 2
    heading_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    gyro_cutoff_hz: float = 40.0        # Hz, IMU_GYRO_CUTOFF
    dgyro_cutoff_hz: float = 30.0       # Hz, IMU_DGYRO_CUTOFF


@dataclass
class OffboardParams:
    """Offboard rules."""

    com_of_loss_t: float = 1.0          # s, COM_OF_LOSS_T


@dataclass
class Tune:
    """Attitude and rate gains in PX4's parameters and units (rates in rad/s here)."""

    mc_roll_p: float = 6.5              # 1/s
    mc_pitch_p: float = 6.5             # 1/s
    mc_yaw_p: float = 2.8               # 1/s
    mc_yaw_weight: float = 0.4          # -, in [0, 1]
    mc_rollrate_max: float = math.radians(220.0)    # rad/s
    mc_pitchrate_max: float = math.radians(220.0)   # rad/s
    mc_yawrate_max: float = math.radians(200.0)     # rad/s
    rate_p: np.ndarray = field(default_factory=lambda: np.array([0.15, 0.15, 0.2]))
    rate_i: np.ndarray = field(default_factory=lambda: np.array([0.2, 0.2, 0.1]))
    rate_d: np.ndarray = field(default_factory=lambda: np.array([0.003, 0.003, 0.0]))
    rate_ff: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rate_k: np.ndarray = field(default_factory=lambda: np.ones(3))
    rate_int_lim: np.ndarray = field(default_factory=lambda: np.full(3, 0.3))
    yaw_torque_cutoff_hz: float = 2.0   # Hz, 0 disables
    airmode: int = 0                    # 0 disabled, 1 roll/pitch, 2 roll/pitch/yaw
    # companion-computer side (paduav_control.bridge.companion and .heading, the bridge's
    # rate_feedback and heading_alignment), not autopilot parameters
    companion_rate_feedback: bool = False      # rates_thrust: omega_d + K log(R_s^T R_d)
    companion_k_attitude: np.ndarray = field(
        default_factory=lambda: np.array([6.5, 6.5, 2.8]))  # 1/s, subplane FLU x, y, z
    companion_heading_alignment: bool = False  # attitude_thrust: q_d into each heading frame

    @property
    def attitude_p(self):
        """(3,) MC_ROLL_P, MC_PITCH_P, MC_YAW_P [1/s]."""
        return np.array([self.mc_roll_p, self.mc_pitch_p, self.mc_yaw_p])

    @property
    def rate_max(self):
        """(3,) MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX [rad/s]."""
        return np.array([self.mc_rollrate_max, self.mc_pitchrate_max, self.mc_yawrate_max])


@dataclass
class AutopilotParams:
    """Everything one subplane flight controller needs; ``tunes`` maps names to :class:`Tune`."""

    airframe: AirframeParams = field(default_factory=AirframeParams)
    rates: LoopRates = field(default_factory=LoopRates)
    sensors: SensorParams = field(default_factory=SensorParams)
    offboard: OffboardParams = field(default_factory=OffboardParams)
    tunes: dict = field(default_factory=lambda: {'stock': Tune()})
    source: str = '<defaults>'

    def tune(self, name):
        """The :class:`Tune` called ``name``; ParamsError naming the known ones otherwise."""
        if name not in self.tunes:
            raise ParamsError(f'{self.source}: tunes.{name}: unknown tune '
                              f'(known: {", ".join(sorted(self.tunes))})')
        return self.tunes[name]


# keys whose value may be zero or negative (everything else must be > 0)
_SIGNED = {'gyro_bias', 'heading_offset', 'rate_d', 'rate_ff', 'rate_i', 'gyro_noise',
           'attitude_noise', 'motor_time_constant', 'yaw_torque_cutoff_hz', 'airmode',
           'mc_yaw_weight'}
_RANGES = {'mc_yaw_weight': (0.0, 1.0), 'airmode': (0, 2), 'heading_offset': (-math.pi, math.pi),
           'gyro_noise': (0.0, math.inf), 'attitude_noise': (0.0, math.inf),
           'motor_time_constant': (0.0, math.inf), 'yaw_torque_cutoff_hz': (0.0, math.inf),
           'rate_i': (0.0, math.inf), 'rate_d': (0.0, math.inf), 'rate_ff': (0.0, math.inf)}


def _fill(cls, section, name):
    """A ``cls`` dataclass from the mapping ``section``, each key checked (see module doc)."""
    obj = cls()
    if section is None:
        return obj
    if not isinstance(section, dict):
        raise ParamsError(f'{name}: expected a mapping')
    known = {f.name for f in fields(cls)}
    for key, value in section.items():
        if key not in known:
            raise ParamsError(f'{name}.{key}: unknown parameter (known: {sorted(known)})')
        default = getattr(obj, key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ParamsError(f'{name}.{key}: expected true or false, got {value!r}')
            setattr(obj, key, value)
            continue
        if isinstance(default, np.ndarray):
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                arr = None
            if arr is None or arr.shape != default.shape or isinstance(value, (str, bool)):
                raise ParamsError(
                    f'{name}.{key}: expected a list of {default.size} numbers, got {value!r}')
            value = arr
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParamsError(f'{name}.{key}: expected an integer, got {value!r}')
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamsError(f'{name}.{key}: expected a number, got {value!r}')
            value = float(value)
        vals = np.atleast_1d(np.asarray(value, dtype=float))
        if not np.all(np.isfinite(vals)):
            raise ParamsError(f'{name}.{key}: must be finite, got {value!r}')
        lo, hi = _RANGES.get(key, (None, None))
        if lo is not None and (np.any(vals < lo) or np.any(vals > hi)):
            raise ParamsError(f'{name}.{key}: must be in [{lo}, {hi}], got {value!r}')
        if key not in _SIGNED and np.any(vals <= 0.0):
            raise ParamsError(f'{name}.{key}: must be > 0, got {value!r}')
        setattr(obj, key, value)
    return obj


SECTIONS = {'airframe': AirframeParams, 'rates': LoopRates, 'sensors': SensorParams,
            'offboard': OffboardParams}


def params_from_tree(tree, source='<tree>'):
    """Validate a parameter tree (radians converted) into :class:`AutopilotParams`."""
    if not isinstance(tree, dict):
        raise ParamsError(f'{source}: expected a mapping')
    for key in tree:
        if key not in SECTIONS and key != 'tunes':
            raise ParamsError(f'{source}: {key}: unknown section '
                              f'(known: {sorted(SECTIONS) + ["tunes"]})')
    out = {k: _fill(cls, tree.get(k), f'{source}: {k}') for k, cls in SECTIONS.items()}
    tunes_tree = tree.get('tunes') or {'stock': {}}
    if not isinstance(tunes_tree, dict):
        raise ParamsError(f'{source}: tunes: expected a mapping of tune names')
    tunes = {name: _fill(Tune, t, f'{source}: tunes.{name}') for name, t in tunes_tree.items()}
    rates = out['rates']
    if rates.rate_rate_hz < rates.attitude_rate_hz:
        raise ParamsError(f'{source}: rates.rate_rate_hz must be >= rates.attitude_rate_hz')
    return AutopilotParams(tunes=tunes, source=source, **out)


def default_autopilot_config_path():
    """``config/autopilot.yaml`` beside the located ``config/paduav.yaml``."""
    return os.path.join(os.path.dirname(default_config_path()), 'autopilot.yaml')


def load_autopilot_params(path=None):
    """Load and validate ``config/autopilot.yaml`` (or ``path``)."""
    path = path or default_autopilot_config_path()
    return params_from_tree(read_parameter_tree(path), source=path)
