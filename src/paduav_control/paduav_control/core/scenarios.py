"""Scenario files: find, read, validate, and the parameters and reference they give.

ROS-free, shared by the headless runner (:mod:`paduav_sim.scenario`), the ``stack`` and the
reference node, so that every runner accepts and refuses the same files with the same
messages. The format is in ``docs/scenarios.md``; the schema is
:data:`paduav_control.core.scenario_schema.SCENARIO_SCHEMA`.
"""

import math
import os

import numpy as np

from . import reference as refgen
from .params import (
    apply_overrides,
    check_rules,
    default_config_path,
    load_tree,
    params_from_tree,
    parse_override,
    read_parameter_file,
    read_yaml,
    validate_params,
)
from .scenario_schema import SCENARIO_SCHEMA
from .schema import ConfigError, merge, nearest, validate


def scenario_dir():
    """Directory of the scenario YAML files: $PADUAV_SCENARIOS, the share dir, or the repo."""
    env = os.environ.get('PADUAV_SCENARIOS')
    if env:
        return env
    try:
        return os.path.join(os.path.dirname(default_config_path()), 'scenarios')
    except Exception:  # noqa: BLE001 - fall back to the repository layout
        here = os.path.dirname(os.path.abspath(__file__))
        return os.path.abspath(os.path.join(here, '..', '..', '..', 'config', 'scenarios'))


def find_scenario(name_or_path, directory=None):
    """Path of a scenario: an existing file, or ``<directory>/<name>.yaml``."""
    return find_yaml(name_or_path, directory or scenario_dir(), 'scenario')


def find_yaml(name_or_path, directory, kind):
    """Path of a named YAML file: an existing file, or ``<directory>/<name>.yaml``.

    Raises ConfigError naming the ``kind`` of file and the nearest name in ``directory``.
    """
    if os.path.isfile(name_or_path):
        return name_or_path
    path = os.path.join(directory, f'{name_or_path}.yaml')
    if os.path.isfile(path):
        return path
    try:
        names = sorted(os.path.splitext(f)[0] for f in os.listdir(directory)
                       if f.endswith('.yaml'))
    except OSError:
        names = []
    near = nearest(name_or_path, names)
    raise ConfigError(f'{kind} {name_or_path!r} not found (no such file, nor {path})'
                      + (f'; did you mean {near!r}?' if near else
                         (f'; available: {", ".join(names)}' if names else '')))


class ScenarioDoc(dict):
    """A scenario mapping as written in its file; ``path`` is the file it came from."""

    path = ''


def load_scenario(name_or_path, directory=None):
    """Read a scenario YAML by name or path into a mapping as written (no check yet).

    The campaign API: edit values at dotted paths of the returned mapping (e.g.
    ``params.gains.k_p``), then call :func:`resolve` (or :func:`validate_scenario`).
    """
    path = find_scenario(name_or_path, directory)
    doc = read_yaml(path)
    if not isinstance(doc, dict):
        raise ConfigError(f'{path}: expected a mapping (name, duration, initial, reference, '
                          f'...), got {type(doc).__name__}')
    out = ScenarioDoc(doc)
    out.path = path
    return out


def validate_scenario(mapping, source=None):
    """Check a scenario mapping against the schema; returns it normalised (radians, SI).

    Raises
    ------
    ConfigError
        One line naming the file, the full key and what is wrong.
    """
    source = source or getattr(mapping, 'path', '') or 'scenario'
    spec = validate(mapping, SCENARIO_SCHEMA, source)
    if spec.get('name') is None:
        base = getattr(mapping, 'path', '') or source
        spec['name'] = os.path.splitext(os.path.basename(base))[0] or 'scenario'
    return spec


def build(mapping, params=None, config=None, overrides=(), merge_params=True, source=None,
          check_hinge=True):
    """Validate a scenario mapping; returns ``(spec, PaduavParams, FlatTrajectory)``.

    ``spec`` is the validated mapping (radians); the parameters are ``params`` (or
    ``config/paduav.yaml`` with the partial ``config`` merged over it) with the scenario's
    ``params:`` merged (unless ``merge_params`` is False) and then ``overrides``; the reference
    is checked against the controller's hinge range (:func:`check_hinge_range`).
    """
    source = source or getattr(mapping, 'path', '') or 'scenario'
    spec = validate_scenario(mapping, source)
    scen_params = spec.get('params') if merge_params else None
    if params is None:
        tree = load_tree(config, overrides, scen_params)
    else:
        tree = apply_overrides(merge(params.raw, scen_params or {}), overrides)
    try:
        model = params_from_tree(tree)
    except ConfigError as exc:
        raise ConfigError(f'{source}: params: {exc}') from exc
    base_dir = os.path.dirname(os.path.abspath(getattr(mapping, 'path', '') or source))
    try:
        traj = refgen.from_config(spec['reference'], base_dir)
    except refgen.ReferenceError as exc:
        raise ConfigError(f'{source}: {exc}') from exc
    if check_hinge:
        check_hinge_range(traj, spec['duration'], model.raw['hinge']['range'], source)
    return spec, model, traj


def check_hinge_range(traj, duration, rng, source):
    """Refuse a pitch reference the controller's hinge range cannot follow.

    With level subplanes the joints turn opposite to the body pitch (beta_i = -theta), so a
    reference whose -theta leaves ``hinge.range_deg`` needs a joint past its stop. A wide
    range (up to +-3600 deg) allows several turns.
    """
    ts = np.arange(0.0, duration + 1e-9, 0.01)
    theta = np.array([traj.pitch(t)[0] for t in ts])
    lo, hi = float(-np.max(theta)), float(-np.min(theta))
    if lo < rng[0] or hi > rng[1]:
        raise ConfigError(
            f'{source}: reference: the pitch spans [{math.degrees(-hi):.1f}, '
            f'{math.degrees(-lo):.1f}] deg, so the joints (beta = -pitch) would leave the hinge '
            f'range hinge.range_deg [{math.degrees(rng[0]):.1f}, {math.degrees(rng[1]):.1f}]; '
            'widen it in params: (e.g. [-3600, 3600] for a continuous joint)')


def parameter_layers(config, ros_overrides, source='--ros-args'):
    """The parameter tree from ``--config`` and ``--ros-args`` (``--params-file``, ``-p``).

    Files are merged in order over ``config/paduav.yaml``, then the ``-p`` values; every layer
    is validated like the parameter file (partial).
    """
    tree = load_tree(config)
    overrides = []
    for kind, text in ros_overrides:
        if kind == 'file':
            tree = check_rules(merge(tree, validate_params(read_parameter_file(text), text,
                                                           partial=True)), text)
        else:
            overrides.append(parse_override(text, f'{source} -p'))
    if overrides:
        tree = apply_overrides(tree, overrides, f'{source} -p')
    return tree
