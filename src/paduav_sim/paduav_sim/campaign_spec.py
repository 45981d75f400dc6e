"""Campaign specs: reading and validating a spec, its distributions, and the scenario adapter.

:func:`load_spec` validates a spec file (``docs/campaigns.md``) into groups;
:func:`parse_distribution` and :func:`draw` are the parameter distributions;
:func:`valid_paths`, :func:`apply_values` and :func:`resolve_run` turn drawn values into a
scenario the way every scenario is resolved (:func:`paduav_sim.scenario.resolve`).
"""

import copy
import difflib
import math
import os
import re

import numpy as np

from paduav_control.core.params import default_config_path, params_from_tree, read_yaml
from paduav_control.core.scenario_schema import INITIAL
from paduav_control.core.scenarios import find_yaml
from paduav_control.core.schema import ConfigError, flatten, PARAMS_SCHEMA, PLANT_SCHEMA

from . import scenario as scenario_mod
from .campaign_metrics import BOOL_METRICS, METRIC_DEFAULTS, METRICS, RECOVERY_ATTITUDES
from .world import plant_tree

INTERVALS = ('wilson', 'clopper_pearson')
CONTROLLERS = ('singularity_free', 'baseline')


GROUP_KEYS = ('scenario', 'controller', 'duration', 'runs', 'seed', 'parameters', 'criteria',
              'metrics', 'target')
TOP_KEYS = ('campaign', 'description', 'interval', 'confidence', 'groups') + GROUP_KEYS
GROUP_ONLY_KEYS = ('name',)
DIST_KINDS = ('uniform', 'normal', 'choice', 'scale')
DIST_KEYS = DIST_KINDS + ('clip',)


class SpecError(ValueError):
    """A campaign spec is malformed; the message names the file and the key."""


# ---------------------------------------------------------------------------- spec
def campaigns_dir():
    """Directory of the campaign specs: $PADUAV_CAMPAIGNS, beside paduav.yaml, or the repo."""
    env = os.environ.get('PADUAV_CAMPAIGNS')
    if env:
        return env
    return os.path.join(os.path.dirname(default_config_path()), 'campaigns')


def _unknown(path, where, key, valid):
    near = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    hint = f"; did you mean '{near[0]}'?" if near else f'; valid: {", ".join(valid)}'
    return SpecError(f'{path}: {where}{key}: unknown key{hint}')


def _check_keys(path, mapping, valid, where):
    if not isinstance(mapping, dict):
        raise SpecError(f'{path}: {where.rstrip(".") or "top level"}: expected a mapping, '
                        f'got {mapping!r}')
    for key in mapping:
        if key not in valid:
            raise _unknown(path, where, key, valid)


def _number(path, where, value, low=None, integer=False, low_open=False, high=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            (integer and not isinstance(value, int)):
        kind = 'an integer' if integer else 'a number'
        raise SpecError(f'{path}: {where}: expected {kind}, got {value!r}')
    if not math.isfinite(value) or (low is not None and (value <= low if low_open
                                                         else value < low)) or \
            (high is not None and value > high):
        rng = f'{"> " if low_open else ">= "}{low}' if low is not None else 'finite'
        if high is not None:
            rng += f' and <= {high}'
        raise SpecError(f'{path}: {where}: must be {rng}, got {value!r}')
    return value


def _vector(path, where, value):
    """A number or a flat list of numbers as a float array (shape () or (n,))."""
    if isinstance(value, list):
        for j, x in enumerate(value):
            _number(path, f'{where}[{j}]', x)
        return np.asarray(value, dtype=float)
    return np.asarray(_number(path, where, value), dtype=float)


def parse_distribution(path, where, spec):
    """Validate one parameter's value or distribution; returns a normalised dict.

    Forms: a number or list (fixed value); ``{uniform: [low, high]}``;
    ``{normal: [mean, std]}``; ``{choice: [v1, v2, ...]}``; ``{scale: F}`` with F a number or
    one of these distributions, multiplying the default value at the path. ``clip: [lo, hi]``
    may follow any of them. low/high/mean/std may be lists (per component).
    """
    if not isinstance(spec, dict):
        return {'kind': 'fixed', 'value': _vector(path, where, spec)}
    _check_keys(path, spec, DIST_KEYS, f'{where}.')
    kinds = [k for k in DIST_KINDS if k in spec]
    if len(kinds) != 1:
        raise SpecError(f'{path}: {where}: exactly one of {", ".join(DIST_KINDS)} expected, '
                        f'got {", ".join(kinds) or "none"}')
    kind = kinds[0]
    arg = spec[kind]
    out = {'kind': kind}
    if kind in ('uniform', 'normal'):
        if not isinstance(arg, list) or len(arg) != 2:
            names = '[low, high]' if kind == 'uniform' else '[mean, std]'
            raise SpecError(f'{path}: {where}.{kind}: expected {names}, got {arg!r}')
        a, b = (_vector(path, f'{where}.{kind}[{j}]', x) for j, x in enumerate(arg))
        if kind == 'uniform' and np.any(b < a):
            raise SpecError(f'{path}: {where}.uniform: high below low in {arg!r}')
        if kind == 'normal' and np.any(b < 0.0):
            raise SpecError(f'{path}: {where}.normal: negative std in {arg!r}')
        out['args'] = (a, b)
    elif kind == 'choice':
        if not isinstance(arg, list) or not arg:
            raise SpecError(f'{path}: {where}.choice: expected a non-empty list, got {arg!r}')
        out['options'] = [_vector(path, f'{where}.choice[{j}]', x) for j, x in enumerate(arg)]
    else:
        out['factor'] = parse_distribution(path, f'{where}.scale', arg)
        if out['factor']['kind'] == 'scale':
            raise SpecError(f'{path}: {where}.scale: a scale of a scale is not allowed')
    if 'clip' in spec:
        clip = spec['clip']
        if not isinstance(clip, list) or len(clip) != 2:
            raise SpecError(f'{path}: {where}.clip: expected [low, high], got {clip!r}')
        out['clip'] = tuple(_vector(path, f'{where}.clip[{j}]', x) for j, x in enumerate(clip))
    return out


def _draw_shape(rng, dist, shape):
    kind = dist['kind']
    if kind == 'fixed':
        x = np.broadcast_to(dist['value'], shape).astype(float)
    elif kind == 'uniform':
        low, high = dist['args']
        x = low + (high - low) * rng.random(shape)
    elif kind == 'normal':
        x = dist['args'][0] + dist['args'][1] * rng.standard_normal(shape)
    else:   # choice
        x = np.broadcast_to(dist['options'][int(rng.integers(len(dist['options'])))],
                            shape).astype(float)
    return np.asarray(x, dtype=float)


def draw(dist, default, rng):
    """One value of a parsed distribution (shape of ``default``), as a float or list."""
    shape = np.shape(default)
    if dist['kind'] == 'scale':
        x = np.asarray(default, dtype=float) * _draw_shape(rng, dist['factor'], shape)
    else:
        x = _draw_shape(rng, dist, shape)
    if x.shape != shape:
        raise ValueError(f'drew shape {x.shape}, the value at the path has shape {shape}')
    if 'clip' in dist:
        x = np.clip(x, *dist['clip'])
    return x.tolist() if shape else float(x)


def _leaf_paths(tree, prefix):
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_leaf_paths(value, name + '.'))
        else:
            out[name] = value
    return out


def load_spec(name_or_path, directory=None):
    """Read and validate a spec; returns ``(path, spec dict, list of group dicts)``.

    Raises
    ------
    SpecError
        On a missing file, malformed YAML, an unknown key (with the nearest valid one) or a
        value out of range; the message names the file and the key.
    """
    try:
        path = find_yaml(name_or_path, directory or campaigns_dir(), 'campaign spec')
        doc = read_yaml(path)
    except ConfigError as exc:
        raise SpecError(str(exc)) from exc
    _check_keys(path, doc, TOP_KEYS, '')
    spec = {'campaign': doc.get('campaign', os.path.splitext(os.path.basename(path))[0]),
            'description': doc.get('description', ''),
            'interval': doc.get('interval', 'wilson'),
            'confidence': doc.get('confidence', 0.95)}
    if not isinstance(spec['campaign'], str) or not re.fullmatch(r'[A-Za-z0-9_.-]+',
                                                                 spec['campaign']):
        raise SpecError(f'{path}: campaign: expected a name of letters, digits, _ . -, got '
                        f'{spec["campaign"]!r}')
    if spec['interval'] not in INTERVALS:
        raise SpecError(f'{path}: interval: {spec["interval"]!r} is not one of '
                        f'{", ".join(INTERVALS)}')
    _number(path, 'confidence', spec['confidence'], low=0.0, low_open=True, high=0.999999)
    groups_doc = doc.get('groups')
    if not isinstance(groups_doc, list) or not groups_doc:
        raise SpecError(f'{path}: groups: expected a non-empty list of groups')
    groups, names = [], set()
    for k, gdoc in enumerate(groups_doc):
        where = f'groups[{k}]'
        _check_keys(path, gdoc, GROUP_ONLY_KEYS + GROUP_KEYS, f'{where}.')
        name = gdoc.get('name')
        if not isinstance(name, str) or not re.fullmatch(r'[A-Za-z0-9_.-]+', name):
            raise SpecError(f'{path}: {where}.name: expected a name of letters, digits, _ . -, '
                            f'got {name!r}')
        if name in names:
            raise SpecError(f'{path}: {where}.name: {name!r} is used twice')
        names.add(name)
        groups.append(_group(path, doc, gdoc, f'{where} ({name})'))
    return path, spec, groups


def _group(path, top, gdoc, where):
    def pick(key, default):
        return gdoc.get(key, top.get(key, default))

    g = {'name': gdoc['name'], 'scenario': pick('scenario', None),
         'controller': pick('controller', 'singularity_free'),
         'duration': pick('duration', None), 'runs': pick('runs', None),
         'seed': pick('seed', 0), 'target': pick('target', None)}
    if not isinstance(g['scenario'], str):
        raise SpecError(f'{path}: {where}.scenario: expected a scenario name or path, got '
                        f'{g["scenario"]!r}')
    if g['controller'] not in CONTROLLERS:
        raise SpecError(f'{path}: {where}.controller: {g["controller"]!r} is not one of '
                        f'{", ".join(CONTROLLERS)}')
    if g['runs'] is None:
        raise SpecError(f'{path}: {where}.runs: missing (the number of runs of the group)')
    _number(path, f'{where}.runs', g['runs'], low=1, integer=True)
    _number(path, f'{where}.seed', g['seed'], low=0, integer=True)
    if g['duration'] is not None:
        _number(path, f'{where}.duration', g['duration'], low=0.0, low_open=True)
    if g['target'] is not None:
        _number(path, f'{where}.target', g['target'], low=0.0, low_open=True, high=1.0)
    metrics = {}
    for source in (top, gdoc):
        m = source.get('metrics') or {}
        _check_keys(path, m, tuple(METRIC_DEFAULTS), f'{where}.metrics.')
        metrics.update(m)
    g['metrics'] = dict(METRIC_DEFAULTS, **metrics)
    for key, value in g['metrics'].items():
        if key == 'recovery_attitude':
            if value not in RECOVERY_ATTITUDES:
                raise SpecError(f'{path}: {where}.metrics.{key}: {value!r} is not one of '
                                f'{", ".join(RECOVERY_ATTITUDES)}')
        else:
            _number(path, f'{where}.metrics.{key}', value, low=0.0, low_open=True)
    params = {}
    for source in (top, gdoc):
        p = source.get('parameters') or {}
        _check_keys(path, p, tuple(p), f'{where}.parameters.')
        params.update(p)
    g['parameters'] = {k: parse_distribution(path, f'{where}.parameters.{k}', v)
                       for k, v in params.items()}
    criteria = {}
    for source in (top, gdoc):
        c = source.get('criteria') or {}
        _check_keys(path, c, tuple(METRICS), f'{where}.criteria.')
        criteria.update(c)
    g['criteria'] = {}
    for metric, bound in criteria.items():
        w = f'{where}.criteria.{metric}'
        if metric in BOOL_METRICS:
            if not isinstance(bound, bool):
                raise SpecError(f'{path}: {w}: expected true or false, got {bound!r}')
            g['criteria'][metric] = bound
            continue
        _check_keys(path, bound, ('max', 'min'), f'{w}.')
        if not bound:
            raise SpecError(f'{path}: {w}: expected {{max: X}} and/or {{min: X}}')
        g['criteria'][metric] = {k: float(_number(path, f'{w}.{k}', v)) for k, v in
                                 bound.items()}
    return g


# ---------------------------------------------------------------------------- the adapter
def valid_paths(scn, mapping):
    """Dotted paths a campaign may set -> their default value (before any draw).

    From the resolved :class:`paduav_sim.scenario.Scenario` ``scn`` of ``mapping`` (the
    scenario as written), keys as written (``_deg`` in degrees): ``params.<section>.<key>``,
    every key of the controller's model (the parameter tree with the scenario's ``params:``);
    ``plant.<key>``, every key of the plant's truth (:data:`PLANT_SCHEMA`: ``plant.vehicle.*``,
    ``plant.rotor_time_constant``, ``plant.clip_torque``, ``plant.hinge.*``; default: the
    scenario's ``plant:`` over that model); ``initial.*`` (the schema's keys with their
    defaults), ``duration`` and every leaf under ``reference`` of the mapping.
    """
    out = {'duration': scn.duration}
    for prefix, tree, schema in (
            ('initial.', scn.spec['initial'], INITIAL),
            ('params.', scn.params.raw, PARAMS_SCHEMA),
            ('plant.', plant_tree(scn.params, scn.spec.get('plant')), PLANT_SCHEMA)):
        out.update({prefix + name: value for name, _, value in flatten(tree, schema)})
    out.update(_leaf_paths(mapping.get('reference') or {}, 'reference.'))
    return out


def _set(tree, dotted, value):
    parts = dotted.split('.')
    node = tree
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value


def apply_values(raw_scenario, values):
    """The scenario mapping with each ``{dotted path: value}`` set (a new plain dict).

    This is the contract with the scenario format (``docs/scenarios.md``): ``params.*`` go
    into the scenario's ``params:`` block (a partial parameter tree over the campaign's
    parameters: the controller's model, and the delays, noise and disturbance of the world),
    ``plant.*`` into ``plant:`` (the plant's truth over that model), the rest at their place
    in the scenario mapping (``initial.roll_deg``, ``duration``). It happens before
    validation: keys keep their ``_deg`` suffix.
    """
    scn = copy.deepcopy(dict(raw_scenario))
    for path, value in values.items():
        _set(scn, path, copy.deepcopy(value))
    return scn


def resolve_run(run):
    """The validated :class:`paduav_sim.scenario.Scenario` of a run (what a worker flies).

    ``run['scenario']`` (the mapping with the drawn values) resolved over ``run['params']``
    (the campaign's validated parameter tree); messages name ``run['source']``.

    Raises
    ------
    ConfigError
        One line naming the scenario file and the key a drawn value breaks.
    """
    return scenario_mod.resolve(run['scenario'], source=run['source'],
                                params=params_from_tree(run['params']))
