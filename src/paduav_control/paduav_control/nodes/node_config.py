"""The nodes' view of the one configuration schema (``paduav_control.core.schema``).

- :func:`spec_fields` turns the schema's descriptors of some sections into the fields of the
  nodes' typed parameter declarations (``ParamSpec``): name as written in the file (``_deg``
  for angles), default from ``config/paduav.yaml`` (the one set of defaults), description,
  unit and range from the descriptor;
- :func:`check_overrides` validates what a node received from ``--params-file`` and ``-p``
  against the same schema before it declares anything: an unknown or misspelt key is an error
  naming the nearest valid one, a value out of range or of the wrong type is an error, and an
  integer where a number is expected becomes that number (ROS would refuse it).
"""

import math

from paduav_control.core.params import default_tree
from paduav_control.core.schema import (
    BOOL,
    ConfigError,
    flatten,
    FLOAT,
    INT,
    lookup,
    PARAMS_SCHEMA,
    VEC,
)


def _in(name, sections):
    return any(name == s or name.startswith(s + '.') for s in sections)


def spec_fields(sections, read_only=None, exclude=()):
    """Keyword arguments of ``ParamSpec`` for every schema key under ``sections``.

    Parameters
    ----------
    sections : sequence of str
        Dotted prefixes (``'vehicle'``, ``'gains'``, ``'nodes.plant'``...).
    read_only : bool, optional
        Overrides the descriptors' ``read_only``.
    exclude : sequence of str
        Prefixes left out (e.g. ``'nodes.plant'`` from ``'nodes'``).
    """
    out = []
    for name, key, value in flatten(default_tree(), PARAMS_SCHEMA):
        if not _in(name, sections) or _in(name, exclude):
            continue
        if key.kind == INT:
            default = int(value)
        elif key.kind == FLOAT:
            default = float(value)
        elif key.kind == VEC:
            default = [float(v) for v in value]
        elif key.kind == BOOL:
            default = bool(value)
        else:
            default = str(value)
        low, high = key.low, key.high
        if key.deg:
            low = None if low is None else math.degrees(low)
            high = None if high is None else math.degrees(high)
        out.append(dict(name=name, default=default, description=key.doc,
                        unit='deg' if key.deg else key.unit, low=low, high=high,
                        low_open=key.low_open, choices=tuple(key.choices),
                        length=key.length,
                        read_only=key.read_only if read_only is None else read_only))
    return out


PLANT_OWNER = 'nodes.plant.scenario'   # declared by the plant node alone


def check_overrides(overrides, declared=()):
    """Validate and normalise a node's parameter overrides (file and ``-p``) in place.

    Parameters
    ----------
    overrides : dict name -> rclpy.parameter.Parameter
        ``Node._parameter_overrides``.
    declared : names the node declares itself (node-only ``nodes.*`` parameters).

    Names outside the schema's sections (``reference.*``, ``subplane``, ``use_sim_time``) are
    the node's own business; ``nodes.plant.*`` run parameters set by the stack are allowed.

    Raises
    ------
    ConfigError
        One line naming the parameter and, for an unknown one, the nearest valid name.
    """
    from rclpy.parameter import Parameter
    declared = set(declared)
    for name, param in list(overrides.items()):
        section = name.split('.')[0]
        if section not in PARAMS_SCHEMA:
            continue
        try:
            key = lookup(PARAMS_SCHEMA, name)
        except ConfigError as exc:
            # nodes.plant.* run parameters belong to the plant (the node that declares
            # nodes.plant.scenario): it refuses one it does not declare; another node in the
            # same process (the composed layouts) leaves them to it
            plant = PLANT_OWNER in declared
            if section == 'nodes' and (name in declared or (
                    name.startswith('nodes.plant.') and not plant)):
                continue
            raise ConfigError(f'parameter {name} (--params-file or -p): '
                              f'{_after(str(exc), name)}') from exc
        value = param.value
        key.check(list(value) if isinstance(value, (list, tuple)) else value,
                  f'parameter {name}')
        if key.kind == FLOAT and isinstance(value, int) and not isinstance(value, bool):
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(value))
        elif key.kind == VEC and any(isinstance(v, int) for v in value):
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                        [float(v) for v in value])


def _after(text, name):
    return text[len(name) + 2:] if text.startswith(name + ': ') else text
