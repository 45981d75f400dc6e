"""Node parameters: typed declarations with units and ranges, validation, the shared specs.

A :class:`ParamSpec` gives a parameter its type (from the default), ``ParameterDescriptor``
(description with unit, range, constraints) and its check; the specs of the vehicle, the gains,
the delays and every node's own ``nodes.*`` parameters are made from the one schema
(:mod:`paduav_control.core.schema`) with the defaults of ``config/paduav.yaml``.
"""

from dataclasses import dataclass
import math

import numpy as np

from paduav_control.nodes.node_config import spec_fields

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


def schema_specs(*names, read_only=None):
    """Typed parameters of the schema keys under ``names`` (dotted prefixes or exact keys).

    Name, description, unit and range from :mod:`paduav_control.core.schema`, the default
    from ``config/paduav.yaml`` (:func:`paduav_control.nodes.node_config.spec_fields`): one
    descriptor and one set of defaults for the file, the runners and every node.
    """
    return [ParamSpec(**f) for f in spec_fields(names, read_only)]


def vehicle_specs():
    """Parameters ``vehicle.*`` (paper Table 1), from the schema and ``config/paduav.yaml``."""
    return schema_specs('vehicle')


def gain_specs(names=None):
    """Parameters ``gains.*`` (paper Table 2 and the core's additions); ``names`` selects some.

    From the schema (one :class:`~paduav_control.core.schema.Key` per gain, each > 0), the
    defaults from ``config/paduav.yaml``: a gain added to the schema and the file is a
    parameter of the nodes.
    """
    return [s for s in schema_specs('gains')
            if names is None or s.name.split('.', 1)[1] in names]


def delay_spec(key, read_only=True):
    """A subscription delay parameter ``delays.<key>`` [s] (same key as the headless runner)."""
    return schema_specs(f'delays.{key}', read_only=read_only)[0]


def common_specs():
    """Parameters every PADUAV node declares."""
    return schema_specs('nodes.diagnostics_period', 'nodes.stale_timeout', 'nodes.qos_depth')
