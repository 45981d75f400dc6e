"""Vehicle constants and controller gains as data, loaded from ``config/paduav.yaml``.

The YAML is a ROS 2 parameter file (``/**: ros__parameters: {...}``) so that the nodes and the
headless tools read one file. Keys ending in ``_deg`` are degrees and are converted to radians
here, once. Sources: paper Table 1 (vehicle) and Table 2 (gains).
"""

from dataclasses import dataclass, field, fields
import math
import os

import numpy as np
import yaml


class ParamsError(ValueError):
    """A configuration file or value is malformed or out of range; the message names it."""


@dataclass
class VehicleParams:
    """PADUAV constants (Table 1). Units in the field names' comments."""

    mass_subplane: float = 1.251          # kg, m_i
    mass_body: float = 1.251              # kg, m_b
    inertia_subplane: np.ndarray = field(
        default_factory=lambda: np.array([0.0167, 0.021, 0.0167]))  # kg m^2, diag J_i
    inertia_body: np.ndarray = field(
        default_factory=lambda: np.array([0.019, 0.021, 0.039]))    # kg m^2, diag J_b
    arm_length: float = 0.4               # m, p_ix
    thrust_max: float = 40.0              # N, T_max
    torque_max: np.ndarray = field(
        default_factory=lambda: np.array([2.0, 2.0, 0.5]))          # N m, per subplane axis
    gravity: float = 9.81                 # m/s^2

    @property
    def mass_total(self):
        """m_L = m_b + m_1 + m_2 [kg] (eq. 47)."""
        return self.mass_body + 2.0 * self.mass_subplane


@dataclass
class Gains:
    """Controller gains (Table 2) and the hybrid hysteresis width."""

    k_p: float = 1.2              # 1/s^2
    k_v: float = 1.2              # 1/s
    k_xi: float = 2.0             # 1/s^2
    k_omega: float = 5.0          # 1/s
    k_p_beta: float = 2.0         # N m / rad
    k_d_beta: float = 2.0         # N m s / rad (Table 2: 5.0; see config/paduav.yaml)
    hysteresis_delta: float = 0.1  # rad
    # additions of the control core (not in Table 2; docs/conventions.md)
    force_eps: float = 0.1              # N, allocation projection / zero-force threshold
    omega_filter_tau: float = 0.02      # s, low-pass of the filtered omega_d
    omega_dot_filter_tau: float = 0.02  # s, low-pass of the filtered omega_dot_d
    omega_d_max: float = 20.0           # rad/s, norm clip of omega_d
    z3_rate_max: float = 20.0           # rad/s, rate limit of z3 (degenerate-force continuity)
    omega_dot_d_max: float = 200.0      # rad/s^2, norm clip of omega_dot_d
    beta_dot_filter_tau: float = 0.02   # s, low-pass of the filtered beta_dot_d
    thrust_reg_weight: float = 0.01     # -, Tikhonov weight of the min-dbeta split


@dataclass
class PaduavParams:
    """Everything the control core needs; ``raw`` keeps the whole parameter tree."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    gains: Gains = field(default_factory=Gains)
    raw: dict = field(default_factory=dict)


def default_config_path():
    """Path of ``config/paduav.yaml``: $PADUAV_CONFIG, the installed share dir, or the repo."""
    env = os.environ.get('PADUAV_CONFIG')
    if env:
        return env
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(
            get_package_share_directory('paduav_control'), 'config', 'paduav.yaml'))
    except Exception:  # noqa: BLE001 - not installed through colcon, or no ament index
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    for up in range(2, 7):
        root = os.path.abspath(os.path.join(here, *(['..'] * up)))
        candidates.append(os.path.join(root, 'config', 'paduav.yaml'))
    for path in candidates:
        if os.path.isfile(path):
            return path
    raise ParamsError('config/paduav.yaml not found; set PADUAV_CONFIG')


def convert_degrees(tree):
    """Return a copy of ``tree`` with every ``*_deg`` key replaced by ``*`` in radians."""
    if isinstance(tree, dict):
        out = {}
        for key, value in tree.items():
            if isinstance(key, str) and key.endswith('_deg'):
                out[key[:-4]] = _to_rad(key, value)
            else:
                out[key] = convert_degrees(value)
        return out
    if isinstance(tree, list):
        return [convert_degrees(v) for v in tree]
    return tree


def _to_rad(key, value):
    try:
        if isinstance(value, list):
            return [math.radians(float(v)) for v in value]
        return math.radians(float(value))
    except (TypeError, ValueError) as exc:
        raise ParamsError(f'{key}: expected degrees as a number, got {value!r}') from exc


def read_parameter_tree(path):
    """Read a ROS 2 parameter YAML and return the merged ``ros__parameters`` dict (radians)."""
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            doc = yaml.safe_load(stream)
    except OSError as exc:
        raise ParamsError(f'{path}: cannot read: {exc}') from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f'{path}: malformed YAML: {exc}') from exc
    if not isinstance(doc, dict):
        raise ParamsError(f'{path}: expected a mapping at the top level')
    merged = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ParamsError(f'{path}: entry {node!r} has no ros__parameters mapping')
        params = body['ros__parameters']
        if not isinstance(params, dict):
            raise ParamsError(f'{path}: {node}.ros__parameters must be a mapping')
        _deep_merge(merged, params)
    return convert_degrees(merged)


def _deep_merge(dst, src):
    for key, value in src.items():
        if isinstance(value, dict) and isinstance(dst.get(key), dict):
            _deep_merge(dst[key], value)
        else:
            dst[key] = value


def _fill(cls, section, name):
    obj = cls()
    if section is None:
        return obj
    if not isinstance(section, dict):
        raise ParamsError(f'{name}: expected a mapping')
    known = {f.name: f for f in fields(cls)}
    for key, value in section.items():
        if key not in known:
            raise ParamsError(f'{name}.{key}: unknown parameter')
        default = getattr(obj, key)
        if isinstance(default, np.ndarray):
            arr = np.asarray(value, dtype=float) if isinstance(value, list) else None
            if arr is None or arr.shape != default.shape:
                raise ParamsError(
                    f'{name}.{key}: expected a list of {default.size} numbers, got {value!r}')
            value = arr
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamsError(f'{name}.{key}: expected a number, got {value!r}')
            value = float(value)
        vals = np.atleast_1d(value)
        if not np.all(np.isfinite(vals)) or np.any(vals <= 0.0):
            raise ParamsError(f'{name}.{key}: must be finite and > 0, got {value!r}')
        setattr(obj, key, value)
    return obj


def params_from_tree(tree):
    """Build :class:`PaduavParams` from a parameter tree (dict), validating every value."""
    return PaduavParams(
        vehicle=_fill(VehicleParams, tree.get('vehicle'), 'vehicle'),
        gains=_fill(Gains, tree.get('gains'), 'gains'),
        raw=tree,
    )


def load_params(path=None):
    """Load ``config/paduav.yaml`` (or ``path``) into :class:`PaduavParams`.

    Raises
    ------
    ParamsError
        On a missing file, malformed YAML, an unknown key or a value out of range.
    """
    return params_from_tree(read_parameter_tree(path or default_config_path()))
