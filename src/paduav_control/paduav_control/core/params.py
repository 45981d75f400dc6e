"""Vehicle constants and controller gains as data, loaded from ``config/paduav.yaml``.

The YAML is a ROS 2 parameter file (``/**: ros__parameters: {...}``) so that the nodes and the
headless tools read one file. It is checked against :data:`paduav_control.core.schema.
PARAMS_SCHEMA` (unknown keys, missing keys, types, ranges); keys ending in ``_deg`` are degrees
and are converted to radians here, once. ``config/paduav.yaml`` is the one set of defaults: a
partial ``--config``, a scenario's ``params:`` block and ``-p NAME:=VALUE`` overrides are merged
over it (:func:`load_tree`). Sources: paper Table 1 (vehicle) and Table 2 (gains).
"""

import copy
from dataclasses import dataclass, field, fields
import math
import os
import re

import numpy as np
import yaml

from .options import taper_rule_error
from .schema import (
    ConfigError,
    flatten,
    Key,
    lookup,
    merge,
    nearest,
    PARAMS_SCHEMA,
    set_dotted,
    validate,
)


class ParamsError(ConfigError):
    """A configuration file or value is malformed or out of range; the message names it."""


def _from_file(section, name):
    """Dataclass default read from ``config/paduav.yaml`` (the one set of defaults)."""
    def make():
        value = default_tree()[section][name]
        return np.array(value, dtype=float) if isinstance(value, list) else value
    return field(default_factory=make)


@dataclass
class VehicleParams:
    """PADUAV constants (Table 1); units and ranges in :data:`schema.VEHICLE`."""

    mass_subplane: float = _from_file('vehicle', 'mass_subplane')        # kg, m_i
    mass_body: float = _from_file('vehicle', 'mass_body')                # kg, m_b
    inertia_subplane: np.ndarray = _from_file('vehicle', 'inertia_subplane')  # kg m^2, diag
    inertia_body: np.ndarray = _from_file('vehicle', 'inertia_body')     # kg m^2, diag J_b
    arm_length: float = _from_file('vehicle', 'arm_length')              # m, p_ix
    thrust_max: float = _from_file('vehicle', 'thrust_max')              # N, T_max
    torque_max: np.ndarray = _from_file('vehicle', 'torque_max')         # N m, per axis
    gravity: float = _from_file('vehicle', 'gravity')                    # m/s^2

    @property
    def mass_total(self):
        """m_L = m_b + m_1 + m_2 [kg] (eq. 47)."""
        return self.mass_body + 2.0 * self.mass_subplane


@dataclass
class Gains:
    """Controller gains (Table 2) and the core's additions; units in :data:`schema.GAINS`."""

    k_p: float = _from_file('gains', 'k_p')                      # 1/s^2
    k_v: float = _from_file('gains', 'k_v')                      # 1/s
    k_xi: float = _from_file('gains', 'k_xi')                    # 1/s^2
    k_omega: float = _from_file('gains', 'k_omega')              # 1/s
    k_xi_roll: float = _from_file('gains', 'k_xi_roll')          # 1/s^2, body x axis
    k_omega_roll: float = _from_file('gains', 'k_omega_roll')    # 1/s, body x axis
    k_p_beta: float = _from_file('gains', 'k_p_beta')            # N m / rad
    k_d_beta: float = _from_file('gains', 'k_d_beta')            # N m s / rad
    hysteresis_delta: float = _from_file('gains', 'hysteresis_delta')  # rad
    force_eps: float = _from_file('gains', 'force_eps')          # N
    omega_filter_tau: float = _from_file('gains', 'omega_filter_tau')  # s
    omega_dot_filter_tau: float = _from_file('gains', 'omega_dot_filter_tau')  # s
    omega_d_max: float = _from_file('gains', 'omega_d_max')      # rad/s
    z3_rate_max: float = _from_file('gains', 'z3_rate_max')      # rad/s
    omega_dot_d_max: float = _from_file('gains', 'omega_dot_d_max')  # rad/s^2
    beta_dot_filter_tau: float = _from_file('gains', 'beta_dot_filter_tau')  # s
    thrust_reg_weight: float = _from_file('gains', 'thrust_reg_weight')  # -


@dataclass
class PaduavParams:
    """Everything the control core needs; ``raw`` is the whole validated tree (radians)."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    gains: Gains = field(default_factory=Gains)
    raw: dict = field(default_factory=lambda: copy.deepcopy(default_tree()))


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


def read_parameter_file(path):
    """The ``ros__parameters`` trees of a ROS 2 parameter YAML, merged, as written (no check).

    Raises
    ------
    ParamsError
        On a missing file, malformed YAML or a file that is not a parameter file.
    """
    doc = read_yaml(path)
    if not isinstance(doc, dict):
        raise ParamsError(f'{path}: expected a ROS 2 parameter file (/**: ros__parameters: '
                          '{...}), got no mapping')
    merged = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or set(body) != {'ros__parameters'}:
            near = nearest(node, ('/**',)) if isinstance(body, dict) else None
            raise ParamsError(f'{path}: {node}: expected a node entry with only '
                              'ros__parameters (/**: ros__parameters: {...})'
                              + (f', e.g. {near}' if near else ''))
        params = body['ros__parameters']
        if not isinstance(params, dict):
            raise ParamsError(f'{path}: {node}.ros__parameters must be a mapping')
        merged = merge(merged, params)
    return merged


def read_yaml(path):
    """The YAML document of ``path``; a missing file or malformed YAML is one-line ParamsError."""
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as exc:
        raise ParamsError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f'{path}: malformed YAML: {_yaml_reason(exc)}') from exc


def _yaml_reason(exc):
    """One line of a YAML error: the problem and its line."""
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
    return f'{problem} (line {mark.line + 1})' if mark is not None else problem


def read_parameter_tree(path):
    """Read a ROS 2 parameter YAML and return the merged ``ros__parameters`` dict (radians).

    No schema check (the MAVLink bridge's files have their own); see :func:`load_tree`.
    """
    return convert_degrees(read_parameter_file(path))


def validate_params(tree, source, partial=False):
    """Validate a ``ros__parameters`` tree as written against :data:`schema.PARAMS_SCHEMA`."""
    return validate(tree, PARAMS_SCHEMA, source, partial=partial)


_DEFAULT = {}


def default_tree():
    """The validated tree of ``config/paduav.yaml`` (radians); read once per path."""
    path = default_config_path()
    if path not in _DEFAULT:
        _DEFAULT[path] = validate_params(read_parameter_file(path), path)
    return _DEFAULT[path]


_EXPONENT_FLOAT = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$')


def parse_override(text, source='--ros-args -p'):
    """``NAME:=VALUE`` (the ROS habit) -> (name as written, value parsed as YAML)."""
    if ':=' not in text:
        raise ParamsError(f'{source} {text}: expected NAME:=VALUE')
    name, raw = text.split(':=', 1)
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as exc:
        raise ParamsError(f'{source} {text}: malformed value: {_yaml_reason(exc)}') from exc
    if isinstance(value, str) and _EXPONENT_FLOAT.match(value.strip()):
        value = float(value)   # YAML 1.1 reads 1e-06 as a string; ROS reads it as a double
    return name.strip(), value


def apply_overrides(tree, overrides, source='--ros-args -p'):
    """Set validated ``(dotted name as written, value)`` pairs in a copy of ``tree``."""
    out = copy.deepcopy(tree)
    for name, value in overrides:
        try:
            key = lookup(PARAMS_SCHEMA, name)
        except ConfigError as exc:
            raise ParamsError(f'{source} {name}: {_strip(exc, name)}') from exc
        checked = key.check(value, f'{source} {name}')
        set_dotted(out, name[:-4] if key.deg else name, checked)
    return check_rules(out, source) if overrides else out


def check_rules(tree, source=''):
    """The schema's cross-key rule on a validated tree (radians); returns ``tree``.

    ``control.force_taper_start_deg`` must be below ``control.force_taper_end_deg``
    (:class:`~paduav_control.core.options.ControlOptions`). Checked after each layer, so the
    :class:`ParamsError` names the layer (file, scenario, ``-p``) that broke it.
    """
    c = tree.get('control') or {}
    start, end = c.get('force_taper_start'), c.get('force_taper_end')
    reason = None if start is None or end is None else taper_rule_error(start, end)
    if reason is not None:
        raise ParamsError(f'{source}: {reason}' if source else reason)
    return tree


def _strip(exc, name):
    text = str(exc)
    return text[len(name) + 2:] if text.startswith(name + ': ') else text


def load_tree(path=None, overrides=(), scenario_params=None, scenario_source=''):
    """The validated parameter tree: ``config/paduav.yaml`` with the partial layers merged.

    Layers, each validated as a partial tree naming its source: ``path`` (a ``--config`` file:
    every key optional, merged over ``config/paduav.yaml``), ``scenario_params`` (a scenario's
    ``params:`` block, already validated), then ``overrides`` (``-p NAME:=VALUE`` pairs).
    """
    tree = copy.deepcopy(default_tree())
    if path is not None and os.path.abspath(path) != os.path.abspath(default_config_path()):
        tree = check_rules(merge(tree, validate_params(read_parameter_file(path), path,
                                                       partial=True)), path)
    if scenario_params:
        tree = check_rules(merge(tree, scenario_params), scenario_source or 'scenario params')
    return apply_overrides(tree, overrides)


def _values(cls, section):
    out = {}
    for f in fields(cls):
        value = section[f.name]
        out[f.name] = np.array(value, dtype=float) if isinstance(value, list) else value
    return out


def params_from_tree(tree):
    """Build :class:`PaduavParams` from a validated tree (radians, floats).

    Sections or keys missing from ``tree`` are taken from ``config/paduav.yaml``; values are
    checked against the schema (an error names the key).
    """
    full = check_rules(merge(default_tree(), tree))
    for name in ('vehicle', 'gains'):
        validate(_as_written(full[name], PARAMS_SCHEMA[name]), PARAMS_SCHEMA[name], '', name)
    return PaduavParams(vehicle=VehicleParams(**_values(VehicleParams, full['vehicle'])),
                        gains=Gains(**_values(Gains, full['gains'])), raw=full)


def _as_written(section, schema):
    """A validated section back in its written form (``_deg`` names, degrees)."""
    out = {}
    for name, value in section.items():
        key = schema.get(name)
        if isinstance(key, Key) and key.deg and value is not None:
            value = ([math.degrees(v) for v in value] if isinstance(value, list)
                     else math.degrees(value))
            out[f'{name}_deg'] = value
        else:
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return out


def load_params(path=None, overrides=()):
    """Load ``config/paduav.yaml`` (with a partial ``path`` merged over it) into PaduavParams.

    Raises
    ------
    ParamsError
        On a missing file, malformed YAML, an unknown key or a value out of range.
    """
    return params_from_tree(load_tree(path, overrides))


def write_parameter_file(tree, path, header=''):
    """Write a validated tree as a ROS 2 parameter file (``/**: ros__parameters:``).

    Degrees in ``_deg`` keys: the form every node reads with ``--params-file``.
    """
    written = {}
    for name, _key, value in flatten(tree, PARAMS_SCHEMA):
        set_dotted(written, name, value)
    with open(path, 'w', encoding='utf-8') as stream:
        if header:
            stream.write(''.join(f'# {line}\n' for line in header.splitlines()))
        yaml.safe_dump({'/**': {'ros__parameters': written}}, stream, sort_keys=False)
