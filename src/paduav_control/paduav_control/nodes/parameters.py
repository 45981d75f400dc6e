"""Node parameters: typed declarations with units and ranges, validation, the shared specs.

A :class:`ParamSpec` gives a parameter its type (from the default), ``ParameterDescriptor``
(description with unit, range, constraints) and its check; the specs of the vehicle, the gains,
the delays and every node's own ``nodes.*`` parameters are here.
"""

from dataclasses import dataclass, fields
import math

import numpy as np

from paduav_control.core.params import Gains

try:  # ROS pieces are imported lazily so the pure helpers stay testable without rclpy.
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
except ImportError:  # pragma: no cover - exercised only without a ROS environment
    pass


@dataclass(frozen=True)
class ParamSpec:
    """A typed node parameter with its documentation and validation rule.

    Parameters
    ----------
    name : str
        Parameter name (dotted for YAML sections, e.g. ``gains.k_p``).
    default : bool, int, float, str or list of float
        Default value; its Python type fixes the ROS parameter type (write 4.0, not 4).
    description : str
        What the parameter does.
    unit : str
        SI unit ('' for none), appended to the description.
    low, high : float, optional
        Inclusive bounds (every element of a list); ``low_open`` makes ``low`` exclusive.
    choices : tuple of str
        Allowed values of a string parameter.
    length : int, optional
        Required length of a list parameter.
    read_only : bool
        Settable only at start-up (parameter file or ``-p``).
    """

    name: str
    default: object
    description: str
    unit: str = ''
    low: float = None
    high: float = None
    low_open: bool = False
    choices: tuple = ()
    length: int = None
    read_only: bool = False

    def descriptor(self):
        """``rcl_interfaces/ParameterDescriptor`` with unit, range and constraints."""
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        constraints = []
        if self.low is not None:
            constraints.append(f'{">" if self.low_open else ">="} {self.low}')
        if self.high is not None:
            constraints.append(f'<= {self.high}')
        if self.choices:
            constraints.append('one of ' + ', '.join(self.choices))
        if self.length is not None:
            constraints.append(f'{self.length} values')
        desc.additional_constraints = '; '.join(constraints)
        both = self.low is not None and self.high is not None and not self.low_open
        if both and isinstance(self.default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]
        elif both and isinstance(self.default, int) and not isinstance(self.default, bool):
            desc.integer_range = [IntegerRange(
                from_value=int(self.low), to_value=int(self.high), step=0)]
        return desc

    def check(self, value):
        """Return None when ``value`` is valid, else a message naming the parameter."""
        if isinstance(self.default, str):
            if not isinstance(value, str):
                return f'{self.name}: expected a string, got {value!r}'
            if self.choices and value not in self.choices:
                return f'{self.name}: {value!r} is not one of {", ".join(self.choices)}'
            return None
        if isinstance(self.default, bool):
            return None if isinstance(value, bool) else f'{self.name}: expected true or false'
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        if isinstance(self.default, list):
            if self.length is not None and len(values) != self.length:
                return f'{self.name}: expected {self.length} values, got {len(values)}'
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return f'{self.name}: expected a number, got {v!r}'
            if not math.isfinite(v):
                return f'{self.name}: must be finite, got {v!r}'
            if self.low is not None and (v <= self.low if self.low_open else v < self.low):
                op = '>' if self.low_open else '>='
                return f'{self.name}: must be {op} {self.low}, got {v!r}'
            if self.high is not None and v > self.high:
                return f'{self.name}: must be <= {self.high}, got {v!r}'
        return None


def validate_values(specs, items):
    """Check ``(name, value)`` pairs against ``specs``; return the first error or None."""
    by_name = {s.name: s for s in specs}
    for name, value in items:
        spec = by_name.get(name)
        if spec is not None:
            err = spec.check(value)
            if err:
                return err
    return None


def tree_from_values(values):
    """Nest a flat ``{'a.b': v}`` dict into ``{'a': {'b': v}}``."""
    tree = {}
    for name, value in values.items():
        parts = name.split('.')
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, (list, tuple, np.ndarray)) else value
    return tree


def vehicle_specs():
    """Parameters ``vehicle.*`` (paper Table 1), defaults from ``core.params.VehicleParams``."""
    return [
        ParamSpec('vehicle.mass_subplane', 1.251, 'mass of each sub-quadrotor m_i', 'kg',
                  0.0, 100.0, low_open=True),
        ParamSpec('vehicle.mass_body', 1.251, 'mass of the central body m_b', 'kg',
                  0.0, 100.0, low_open=True),
        ParamSpec('vehicle.inertia_subplane', [0.0167, 0.021, 0.0167],
                  'diagonal inertia J_i of each sub-quadrotor', 'kg m^2', 0.0, 10.0,
                  low_open=True, length=3),
        ParamSpec('vehicle.inertia_body', [0.019, 0.021, 0.039],
                  'diagonal inertia J_b of the central body', 'kg m^2', 0.0, 10.0,
                  low_open=True, length=3),
        ParamSpec('vehicle.arm_length', 0.4, 'distance p_ix of each quadrotor centre to the '
                  'body centre', 'm', 0.0, 10.0, low_open=True),
        ParamSpec('vehicle.thrust_max', 40.0, 'maximum thrust T_max per quadrotor', 'N',
                  0.0, 1000.0, low_open=True),
        ParamSpec('vehicle.torque_max', [2.0, 2.0, 0.5], 'torque limit per subplane axis',
                  'N m', 0.0, 100.0, low_open=True, length=3),
        ParamSpec('vehicle.gravity', 9.81, 'gravitational acceleration', 'm/s^2',
                  0.0, 100.0, low_open=True),
    ]


GAIN_DOCS = {
    'k_p': ('position gain (scaled by m_L, eq. 55)', '1/s^2'),
    'k_v': ('velocity gain (eq. 55)', '1/s'),
    'k_xi': ('attitude gain (scaled by M_res, eq. 55)', '1/s^2'),
    'k_omega': ('angular-rate gain (eq. 55)', '1/s'),
    'k_p_beta': ('joint angle gain (eq. 64)', 'N m/rad'),
    'k_d_beta': ('joint rate gain (eq. 64)', 'N m s/rad'),
    'hysteresis_delta': ('hysteresis width delta of the hybrid jump set (eqs. 27-28)', 'rad'),
    'force_eps': ('allocation projection / zero-force threshold', 'N'),
    'omega_filter_tau': ('low-pass time constant of the filtered omega_d', 's'),
    'omega_dot_filter_tau': ('low-pass time constant of the filtered omega_dot_d', 's'),
    'omega_d_max': ('norm clip of the feed-forward omega_d', 'rad/s'),
    'omega_dot_d_max': ('norm clip of the feed-forward omega_dot_d', 'rad/s^2'),
    'beta_dot_filter_tau': ('low-pass time constant of the filtered beta_dot_d', 's'),
    'thrust_reg_weight': ('Tikhonov weight of the min-dbeta thrust split', ''),
}


def gain_specs(names=None):
    """Parameters ``gains.*`` (paper Table 2 and the core's additions); ``names`` selects some.

    Generated from the fields of :class:`paduav_control.core.params.Gains`, so a gain added to
    the core is a parameter of the nodes with the same default; every gain must be > 0.
    """
    specs = []
    for f in fields(Gains):
        if names is not None and f.name not in names:
            continue
        doc, unit = GAIN_DOCS.get(f.name, ('control-core gain (config/paduav.yaml)', ''))
        high = math.pi if f.name == 'hysteresis_delta' else None
        specs.append(ParamSpec(f'gains.{f.name}', float(getattr(Gains(), f.name)), doc, unit,
                               0.0, high, low_open=True))
    return specs


def delay_spec(key, default, what, read_only=True):
    """A subscription delay parameter ``delays.<key>`` [s] (same key as the headless runner)."""
    return ParamSpec(f'delays.{key}', default, f'transport delay applied to {what}', 's',
                     0.0, 10.0, read_only=read_only)


def common_specs():
    """Parameters every PADUAV node declares."""
    return [
        ParamSpec('nodes.diagnostics_period', 1.0, 'period of the /diagnostics status (wall '
                  'clock)', 's', 0.0, 60.0, low_open=True, read_only=True),
        ParamSpec('nodes.stale_timeout', 2.0, 'an input silent for this long (wall clock) is '
                  'reported stale', 's', 0.0, 3600.0, low_open=True),
        ParamSpec('nodes.qos_depth', 10, 'history depth of every data topic', '', 1, 1000,
                  read_only=True),
    ]

