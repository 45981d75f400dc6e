"""Monte Carlo campaigns: many headless runs of scenarios under drawn parameters, scored.

Usage::

    campaign SPEC [--out DIR] [--workers N | --scheduler ADDRESS] [--format csv|parquet]
             [--runs N] [--groups A,B] [--fresh] [--no-plots] [--no-progress]

``SPEC`` is a name in ``config/campaigns/`` (or a path to a YAML file). The format, every
key and the metrics are documented in ``docs/campaigns.md``; in short::

    campaign: stressed              # name (default: the file's stem)
    interval: wilson                # 95 % interval of the success rates: wilson | clopper_pearson
    runs: 100                       # per group; run i has the simulation seed `seed + i`
    parameters:                     # dotted path -> value or distribution, drawn per run
      params.delays.position: {scale: {uniform: [1.0, 2.0]}}   # controller model and plant
      plant.vehicle.mass_body: {scale: {uniform: [0.9, 1.1]}}  # plant truth only
      initial.roll_deg: {uniform: [-60, 60]}                   # the scenario mapping
    criteria:                       # metric -> bound; a run passes when it meets all of them
      diverged: false
      final_position_error: {max: 0.1}
    groups:                         # each inherits the keys above and may override them
      - {name: case1, scenario: case1}
      - {name: case2, scenario: case2}

Determinism: run ``i`` of a group is fully determined by its row: the simulation seed
``seed + i`` and the values drawn for it, each from its own generator
``SeedSequence([seed, i, crc32(path)])`` (independent of the other parameters, the worker
count and the order of completion; groups with the same seed get the same draws, a paired
design). The table is sorted by group and run index, so 1 worker, N workers or a Dask cluster
write the same bytes.

Resume: every finished run is appended to ``DIR/journal.jsonl`` under a SHA-256 key of its
full description (the scenario mapping with the drawn values set, the validated parameter
tree, controller, seed, metric settings and a fingerprint of the simulator and control-core
sources). A second invocation skips the runs whose key is in the journal; a changed spec,
parameter file or code gives new keys, so stale results are never reused. Criteria and
targets are applied when the table is written, so changing them re-scores without re-running.

A drawn run becomes a flight the one way every scenario does: :func:`apply_values` sets the
dotted paths in the scenario mapping as written, :func:`paduav_sim.scenario.resolve` validates
it over the campaign's parameter tree (:func:`resolve_run`), :func:`paduav_sim.scenario.run`
flies it (:func:`execute`).
"""

import argparse
import copy
import difflib
import hashlib
import json
import math
import os
import re
import sys
import time
import zlib

import numpy as np

from paduav_control.core.params import default_config_path, load_tree, params_from_tree, read_yaml
from paduav_control.core.scenarios import find_yaml
from paduav_control.core.schema import ConfigError, flatten, INITIAL, PARAMS_SCHEMA, PLANT_SCHEMA

from . import scenario as scenario_mod
from .world import plant_tree

INTERVALS = ('wilson', 'clopper_pearson')
CONTROLLERS = ('singularity_free', 'baseline')
FORMATS = ('csv', 'parquet')

# metric -> (unit, meaning). Final-window metrics are the maximum over the last
# `metrics.final_window` seconds; they are NaN for a diverged run (which fails every bound).
METRICS = {
    'diverged': ('-', 'the run stopped: non-finite state, or |p - p_d| above '
                      'sim.divergence_position_error'),
    'final_position_error': ('m', 'max |p - p_d| over the final window'),
    'final_x_axis_error_deg': ('deg', 'max body-x axis error against the reference pitch and '
                                      'yaw over the final window'),
    'final_attitude_error_deg': ('deg', "max geodesic error to the controller's R_0,d over "
                                        'the final window'),
    'rms_position_error': ('m', 'RMS of |p - p_d| over the run'),
    'max_position_error': ('m', 'max |p - p_d| over the run: the ball the position stays in'),
    'max_x_axis_error_deg': ('deg', 'max body-x axis error over the run'),
    'max_attitude_error_deg': ('deg', 'max geodesic error to R_0,d over the run'),
    'recovery_time': ('s', 'time after which the attitude error (metrics.recovery_attitude: '
                           "to the controller's R_0,d, or to the reference Rz(psi) Ry(theta)) "
                           'stays below metrics.recovery_attitude_bound_deg (0 if it always '
                           'did, inf if it never settles or the run diverged)'),
    'max_thrust': ('N', 'max thrust command held by the plant'),
    'joint_torque_saturation': ('-', 'fraction of steps with a joint torque tau_iy at the '
                                     "plant's limit"),
    'controller_errors': ('-', 'steps where the controller raised (last command held)'),
}
BOOL_METRICS = ('diverged',)
METRIC_DEFAULTS = {'final_window': 2.0, 'recovery_attitude_bound_deg': 5.0,
                   'recovery_attitude': 'desired'}
RECOVERY_ATTITUDES = ('desired', 'reference')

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


# ---------------------------------------------------------------------------- runs
# Bump when metrics_from_run (or a metric's definition) changes: it is part of every run key.
METRICS_VERSION = 1
# Simulator sources that decide a run (campaign.py, plots.py and the ROS node do not; the
# compiled kernel _physics.c gives the bits of dynamics.py + integrator.py, a tested identity,
# and is not installed).
SIM_SOURCES = ('__init__.py', 'dynamics.py', 'integrator.py', 'world.py', 'scenario.py')


def code_fingerprint():
    """SHA-256 of the sources a run depends on: the control core and the simulator.

    Every ``.py`` of ``paduav_control.core`` and :data:`SIM_SOURCES` of ``paduav_sim``, plus
    :data:`METRICS_VERSION`; part of every run key, so a changed controller or plant never
    reuses a journal entry.
    """
    import paduav_control.core as core
    h = hashlib.sha256(f'metrics {METRICS_VERSION}'.encode())
    for folder, names in ((os.path.dirname(core.__file__), None),
                          (os.path.dirname(scenario_mod.__file__), SIM_SOURCES)):
        for name in sorted(os.listdir(folder)):
            if name.endswith('.py') and names is None or names and name in names:
                with open(os.path.join(folder, name), 'rb') as stream:
                    h.update(name.encode() + b'\0' + stream.read() + b'\0')
    return h.hexdigest()


def _canonical(x):
    return json.dumps(x, sort_keys=True, separators=(',', ':'), allow_nan=True)


def expand_runs(spec_path, groups, config_path=None, scenario_dir=None, runs_limit=None):
    """Every run of the spec, in table order: dicts with the drawn values and the inputs.

    Each run: ``group``, ``index``, ``seed`` (simulation), ``controller``, ``values``
    (path -> float or list), ``scenario`` (the mapping as written with the values set),
    ``source`` (its file), ``params`` (the parameter tree: ``config/paduav.yaml`` with the
    partial ``config_path`` merged, validated), ``metrics`` (settings), ``key`` (SHA-256 of all
    of it and the code). Every run is resolved here as a worker will resolve it.

    Raises
    ------
    SpecError
        For a scenario or parameter file that does not load, a path that does not exist, or
        a drawn value the scenario schema refuses (naming the run and its values).
    """
    try:
        tree = load_tree(config_path)
        params = params_from_tree(tree)
    except ConfigError as exc:
        raise SpecError(f'{spec_path}: --config: {exc}') from exc
    code = code_fingerprint()
    out = []
    for g in groups:
        where = f'{spec_path}: groups ({g["name"]})'
        try:
            doc = scenario_mod.load_scenario(g['scenario'], scenario_dir)
            if g['duration'] is not None:
                doc['duration'] = g['duration']
            base = scenario_mod.resolve(doc, params=params)
        except ConfigError as exc:
            raise SpecError(f'{where}.scenario: {exc}') from exc
        defaults = valid_paths(base, doc)
        for p in g['parameters']:
            if p not in defaults or defaults[p] is None:
                raise _unknown(spec_path, f'groups ({g["name"]}).parameters.', p,
                               sorted(k for k, v in defaults.items() if v is not None))
        if base.duration < g['metrics']['final_window']:
            raise SpecError(f'{where}.metrics.final_window: longer than the duration '
                            f'{base.duration:g} s')
        # plant paths last: their default (scale) is the controller's model of this run
        order = sorted(g['parameters'], key=lambda p: p.startswith('plant.'))
        n = g['runs'] if runs_limit is None else min(g['runs'], runs_limit)
        for i in range(n):
            values, run_defaults = {}, defaults
            run = {'group': g['name'], 'index': i, 'seed': g['seed'] + i,
                   'scenario_name': g['scenario'], 'controller': g['controller'],
                   'source': doc.path, 'params': tree, 'metrics': g['metrics']}
            try:
                for p in order:
                    if p.startswith('plant.') and run_defaults is defaults and values:
                        run_defaults = valid_paths(resolve_run(
                            dict(run, scenario=apply_values(doc, values))), doc)
                    rng = np.random.default_rng(np.random.SeedSequence(
                        [g['seed'], i, zlib.crc32(p.encode())]))
                    try:
                        values[p] = draw(g['parameters'][p], run_defaults[p], rng)
                    except ValueError as exc:
                        raise SpecError(f'{where}.parameters.{p}: {exc}') from exc
                run['values'] = {p: values[p] for p in g['parameters']}
                run['scenario'] = apply_values(doc, values)
                resolve_run(run)
            except ConfigError as exc:
                raise SpecError(f'{where}, run {i}: the drawn values {values} are '
                                f'refused: {exc}') from exc
            run['key'] = hashlib.sha256(_canonical(
                [run['scenario'], tree, run['controller'], run['seed'], run['metrics'],
                 code]).encode()).hexdigest()
            out.append(run)
    return out


def reference_attitude_error(table):
    """Geodesic angle (N,) [rad] between the body attitude and ``Rz(psi) Ry(theta)``."""
    q = np.stack([table['q' + c] for c in 'xyzw'], axis=1)
    x, y, z, w = q.T
    # R(q) entries needed for trace(R_ref^T R), R_ref = Rz(psi) Ry(theta)
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r20, r22 = 2 * (x * z - y * w), 1 - 2 * (x * x + y * y)
    th, ps = table['theta_ref'], table['psi_ref']
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    # columns of R_ref: e1' = (cp ct, sp ct, -st), e2' = (-sp, cp, 0), e3' = (cp st, sp st, ct)
    tr = (cp * ct * r00 + sp * ct * r10 - st * r20) + (-sp * r01 + cp * r11) + \
        (cp * st * r02 + sp * st * r12 + ct * r22)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def recovery_time(t, err, bound):
    """First time after which ``err`` stays <= ``bound`` to the end (0, or inf if never)."""
    above = ~(np.asarray(err) <= bound)        # NaN counts as above
    if not above.any():
        return 0.0
    last = int(np.flatnonzero(above)[-1])
    return math.inf if last == len(t) - 1 else float(t[last + 1])


def metrics_from_run(summary, table, settings, torque_limit_y, dt):
    """The :data:`METRICS` of one run from ``scenario.run``'s summary and table."""
    t = table['t']
    e = table['pos_err']
    n_win = max(1, int(round(settings['final_window'] / dt)))
    diverged = bool(summary.get('diverged'))
    deg = math.degrees

    def wmax(x):
        return math.nan if diverged else float(np.max(x[-n_win:]))

    att = (table['att_err'] if settings['recovery_attitude'] == 'desired'
           else reference_attitude_error(table))
    bound = math.radians(settings['recovery_attitude_bound_deg'])
    tau_y = np.maximum(np.abs(table['tau1_y']), np.abs(table['tau2_y']))
    return {
        'diverged': diverged,
        'final_position_error': wmax(e),
        'final_x_axis_error_deg': deg(wmax(table['x_axis_err'])),
        'final_attitude_error_deg': deg(wmax(table['att_err'])),
        'rms_position_error': float(np.sqrt(np.nanmean(e ** 2))),
        'max_position_error': float(np.nanmax(e)),
        'max_x_axis_error_deg': deg(float(np.nanmax(table['x_axis_err']))),
        'max_attitude_error_deg': deg(float(np.nanmax(table['att_err']))),
        'recovery_time': math.inf if diverged else recovery_time(t, att, bound),
        'max_thrust': float(np.nanmax(np.maximum(table['T1'], table['T2']))),
        'joint_torque_saturation': float(np.mean(tau_y >= torque_limit_y * (1 - 1e-9))),
        'controller_errors': int(summary.get('controller_errors', 0)),
    }


def execute(run):
    """Run one campaign run in this process; returns ``{'key', 'metrics', 'error'}``.

    The worker function of every backend (in-process, process pool, Dask): the run dict holds
    every input (no file is read), so a worker on another machine needs only the packages.
    """
    try:
        scn = resolve_run(run)
        summary, table = scenario_mod.run(scn, run['controller'], seed=run['seed'])
        dt = 1.0 / float(scn.params.raw['sim']['control_rate_hz'])
        metrics = metrics_from_run(summary, table, run['metrics'],
                                   float(scn.plant.vehicle.torque_max[1]), dt)
        return {'key': run['key'], 'metrics': metrics, 'error': ''}
    except Exception as exc:  # noqa: BLE001 - recorded in the row, retried on resume
        return {'key': run['key'], 'metrics': {}, 'error': f'{type(exc).__name__}: {exc}'}


def _run_local(pending, workers, on_result):
    if workers == 1:
        for run in pending:
            on_result(execute(run))
        return
    import concurrent.futures as cf
    import multiprocessing
    ctx = multiprocessing.get_context('forkserver')
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(execute, run) for run in pending]
        try:
            for fut in cf.as_completed(futures):
                on_result(fut.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_dask(pending, address, on_result):
    try:
        from dask.distributed import as_completed, Client
    except ImportError as exc:
        raise SpecError('--scheduler needs dask.distributed (pip install distributed; pinned in '
                        'requirements/python.txt)') from exc
    with Client(address, timeout='30s') as client:
        futures = [client.submit(execute, run, key=f'campaign-{run["key"]}', pure=False)
                   for run in pending]
        for fut in as_completed(futures):
            on_result(fut.result())


def run_all(runs, out_dir, workers=1, scheduler=None, progress=True):
    """Execute the runs not yet in ``out_dir/journal.jsonl``; returns ``(results, stats)``.

    ``results``: key -> journal entry for every run of ``runs`` that has finished (now or in
    an earlier invocation). Each finished run is appended to the journal at once, so an
    interrupted campaign resumes where it stopped.
    """
    from tqdm import tqdm
    os.makedirs(out_dir, exist_ok=True)
    journal = os.path.join(out_dir, 'journal.jsonl')
    done = read_journal(journal)
    wanted = {r['key'] for r in runs}
    results = {k: v for k, v in done.items() if k in wanted}
    pending = [r for r in runs if r['key'] not in results]
    errors = []
    first = []      # wall time of each result [s from the start]
    t0 = time.perf_counter()
    bar = tqdm(total=len(runs), initial=len(runs) - len(pending), unit='run',
               disable=not progress, dynamic_ncols=True, desc='campaign')
    torn = False
    if os.path.isfile(journal) and os.path.getsize(journal):
        with open(journal, 'rb') as stream:
            stream.seek(-1, os.SEEK_END)
            torn = stream.read(1) != b'\n'
    with open(journal, 'a', encoding='utf-8') as stream:
        if torn:        # an interrupted write: end that line so the next entry parses
            stream.write('\n')

        def on_result(res):
            first.append(time.perf_counter() - t0)
            if res['error']:
                errors.append(res)
            else:
                stream.write(_canonical(res) + '\n')
                stream.flush()
                results[res['key']] = res
            bar.update(1)

        try:
            if pending and scheduler:
                _run_dask(pending, scheduler, on_result)
            elif pending:
                _run_local(pending, workers, on_result)
        finally:
            bar.close()
    elapsed = time.perf_counter() - t0
    stats = {'executed': len(pending), 'skipped': len(runs) - len(pending),
             'failed_to_run': len(errors), 'errors': [e['error'] for e in errors[:5]],
             'elapsed_s': elapsed, 'result_times_s': first,
             'workers': workers if not scheduler else None,
             'scheduler': scheduler,
             'runs_per_minute': 60.0 * len(pending) / elapsed if pending and elapsed > 0
             else None}
    error_keys = {e['key']: e['error'] for e in errors}
    return results, error_keys, stats


def read_journal(path):
    """Entries of a journal (key -> entry); a torn last line is ignored."""
    out = {}
    if not os.path.isfile(path):
        return out
    with open(path, 'r', encoding='utf-8') as stream:
        for line in stream:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(entry, dict) and 'key' in entry and not entry.get('error'):
                out[entry['key']] = entry
    return out


# ---------------------------------------------------------------------------- scoring
def proportion_ci(k, n, confidence=0.95, method='wilson'):
    """Two-sided interval of a binomial proportion ``k / n``: Wilson score or Clopper-Pearson.

    ``wilson``: the score interval without continuity correction; ``clopper_pearson``: the
    exact interval from the beta quantiles. Both from :func:`scipy.stats.binomtest`.
    """
    from scipy.stats import binomtest
    if n == 0:
        return (math.nan, math.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(
        confidence_level=confidence, method='wilson' if method == 'wilson' else 'exact')
    return (float(ci.low), float(ci.high))


def evaluate(metrics, criteria):
    """``{metric: passed}`` for each criterion; NaN never passes a bound."""
    out = {}
    for metric, bound in criteria.items():
        value = metrics.get(metric, math.nan)
        if metric in BOOL_METRICS:
            out[metric] = bool(value) == bound
            continue
        v = float(value)
        ok = not math.isnan(v)
        if 'max' in bound:
            ok = ok and v <= bound['max']
        if 'min' in bound:
            ok = ok and v >= bound['min']
        out[metric] = ok
    return out


def build_table(runs, results, errors, groups):
    """Pandas DataFrame, one row per run in spec order (unfinished runs left out)."""
    import pandas as pd
    crit = {g['name']: g['criteria'] for g in groups}
    rows = []
    for run in runs:
        if run['key'] not in results:
            continue
        m = results[run['key']]['metrics']
        row = {'group': run['group'], 'run': run['index'], 'scenario': run['scenario_name'],
               'controller': run['controller'], 'seed': run['seed']}
        for path, value in run['values'].items():
            if isinstance(value, list):
                row.update({f'{path}[{j}]': float(v) for j, v in enumerate(value)})
            else:
                row[path] = float(value)
        row.update({k: m.get(k) for k in METRICS})
        ok = evaluate(m, crit[run['group']])
        row.update({f'ok.{k}': v for k, v in ok.items()})
        row['pass'] = all(ok.values())
        row['run_key'] = run['key']
        rows.append(row)
    return pd.DataFrame(rows)


def value_columns(df):
    """Columns of drawn parameters (dotted paths) in table order."""
    fixed = {'group', 'run', 'scenario', 'controller', 'seed', 'pass', 'run_key'}
    return [c for c in df.columns if c not in fixed and c not in METRICS
            and not c.startswith('ok.')]


def summarize(spec, groups, df, runs, errors, stats):
    """Per-group success rates with intervals, criteria counts and metric quantiles."""
    out = {'campaign': spec['campaign'], 'description': spec['description'],
           'interval': spec['interval'], 'confidence': spec['confidence'], 'groups': [],
           'run_stats': stats}
    for g in groups:
        sub = df[df['group'] == g['name']] if len(df) else df
        n, k = int(len(sub)), int(sub['pass'].sum()) if len(sub) else 0
        lo, hi = proportion_ci(k, n, spec['confidence'], spec['interval'])
        entry = {'name': g['name'], 'scenario': g['scenario'], 'controller': g['controller'],
                 'runs_planned': sum(1 for r in runs if r['group'] == g['name']),
                 'runs': n, 'passed': k, 'success_rate': k / n if n else None,
                 'interval': [lo, hi], 'target': g['target'],
                 'failed_to_run': sum(1 for r in runs if r['group'] == g['name']
                                      and r['key'] in errors),
                 'criteria': {}, 'metrics': {}}
        if g['target'] is not None and n:
            entry['target_met'] = k / n >= g['target']
            entry['target_met_at_lower_bound'] = lo >= g['target']
        for metric, bound in g['criteria'].items():
            col = sub[f'ok.{metric}'] if n else []
            entry['criteria'][metric] = {'bound': bound, 'passed': int(sum(col))}
        for metric in METRICS:
            if metric in BOOL_METRICS or not n:
                continue
            x = sub[metric].to_numpy(dtype=float)
            x = x[np.isfinite(x)]
            entry['metrics'][metric] = ({'median': float(np.median(x)),
                                         'p95': float(np.percentile(x, 95)),
                                         'max': float(np.max(x)),
                                         'non_finite': int(n - x.size)} if x.size else
                                        {'non_finite': n})
        if n:
            entry['diverged'] = int(sub['diverged'].sum())
        out['groups'].append(entry)
    return out


def markdown(summary):
    """The summary as a Markdown table (what the README shows)."""
    name = 'Wilson' if summary['interval'] == 'wilson' else 'Clopper-Pearson'
    conf = f'{100 * summary["confidence"]:g} %'
    lines = [f'| group | scenario | controller | passed / runs | success [{conf} {name}] | '
             'target | diverged | median / max final pos. err. [m] | median / max final '
             'body-x err. [deg] |', '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']

    def mm(g, metric, fmt):
        m = g['metrics'].get(metric) or {}
        if 'median' not in m:
            return '-'
        return f'{m["median"]:{fmt}} / {m["max"]:{fmt}}'

    for g in summary['groups']:
        if g['runs']:
            lo, hi = g['interval']
            rate = f'{100 * g["success_rate"]:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]'
        else:
            rate = '-'
        target = '-' if g['target'] is None else f'{100 * g["target"]:g} %' + (
            (' met' if g.get('target_met') else ' not met') if g['runs'] else '')
        lines.append(f'| {g["name"]} | {g["scenario"]} | {g["controller"]} | '
                     f'{g["passed"]} / {g["runs"]} | {rate} | {target} | '
                     f'{g.get("diverged", "-")} | {mm(g, "final_position_error", ".3f")} | '
                     f'{mm(g, "final_x_axis_error_deg", ".2f")} |')
    return '\n'.join(lines) + '\n'


def plot(df, groups, out_dir):
    """``success_vs_<parameter>.png`` and ``hist_<metric>.png`` in ``out_dir/plots``.

    ``success_vs_``: the success rate in quantile bins of the parameter with 95 % Wilson
    intervals (top) and every run's final position error (bottom), one colour per group.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder = os.path.join(out_dir, 'plots')
    os.makedirs(folder, exist_ok=True)
    for old in os.listdir(folder):
        if old.endswith('.png'):
            os.remove(os.path.join(folder, old))
    files = []
    if not len(df):
        return files
    names = [g['name'] for g in groups]
    for col in value_columns(df):
        if df[col].nunique() < 2:
            continue
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
        for c, name in enumerate(names):
            color = f'C{c % 10}'
            sub = df[df['group'] == name][[col, 'pass', 'final_position_error']].dropna(
                subset=[col, 'pass'])
            ax2.scatter(sub[col], sub['final_position_error'], s=10, color=color,
                        marker='o', alpha=0.7, label=name)
            if sub[col].nunique() < 2:
                continue
            nbins = int(min(8, max(2, len(sub) // 10), sub[col].nunique()))
            edges = np.unique(np.quantile(sub[col], np.linspace(0, 1, nbins + 1)))
            idx = np.clip(np.searchsorted(edges, sub[col], side='right') - 1, 0,
                          len(edges) - 2)
            xs, ys, err = [], [], [[], []]
            for b in range(len(edges) - 1):
                sel = sub['pass'].to_numpy()[idx == b]
                if not sel.size:
                    continue
                k, n = int(sel.sum()), int(sel.size)
                lo, hi = proportion_ci(k, n)
                xs.append(0.5 * (edges[b] + edges[b + 1]))
                ys.append(k / n)
                err[0].append(k / n - lo)
                err[1].append(hi - k / n)
            ax.errorbar(xs, ys, yerr=err, marker='o', capsize=3, color=color, label=name)
        ax.set_ylabel('success rate (95 % Wilson)')
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        for bound in {g['criteria'].get('final_position_error', {}).get('max')
                      for g in groups} - {None}:
            ax2.axhline(bound, color='k', linestyle='--', linewidth=1)
        ax2.set_xlabel(col)
        ax2.set_ylabel('final position error [m]')
        ax2.set_yscale('log')
        ax2.grid(alpha=0.3)
        files.append(_savefig(fig, folder, f'success_vs_{_safe(col)}.png'))
    hist_metrics = ['final_position_error', 'final_x_axis_error_deg', 'max_position_error']
    for g in groups:
        hist_metrics += [m for m in g['criteria'] if m not in hist_metrics
                         and m not in BOOL_METRICS]
    for metric in hist_metrics:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for name in names:
            x = df[df['group'] == name][metric].to_numpy(dtype=float)
            fin = x[np.isfinite(x)]
            if fin.size:
                ax.hist(fin, bins=30, histtype='step', linewidth=1.5,
                        label=f'{name} ({x.size - fin.size} non-finite)')
        for g in groups:
            bound = g['criteria'].get(metric) or {}
            for side in ('max', 'min'):
                if side in bound:
                    ax.axvline(bound[side], color='k', linestyle='--', linewidth=1)
        unit = METRICS[metric][0]
        ax.set_xlabel(f'{metric} [{unit}]')
        ax.set_ylabel('runs')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        files.append(_savefig(fig, folder, f'hist_{metric}.png'))
    return files


def _safe(name):
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name).strip('_')


def _savefig(fig, folder, name):
    import matplotlib.pyplot as plt
    path = os.path.join(folder, name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_table(df, out_dir, fmt):
    """``runs.csv`` or ``runs.parquet`` (pyarrow) in ``out_dir``; returns the path."""
    path = os.path.join(out_dir, f'runs.{fmt}')
    for other in FORMATS:      # no stale table of the other format beside the new one
        stale = os.path.join(out_dir, f'runs.{other}')
        if other != fmt and os.path.exists(stale):
            os.remove(stale)
    if fmt == 'parquet':
        try:
            import pyarrow  # noqa: F401 - pandas' Parquet engine
        except ImportError as exc:
            raise SpecError('--format parquet needs pyarrow (requirements/python.txt)') from exc
        df.to_parquet(path, index=False, engine='pyarrow')
    else:
        df.to_csv(path, index=False)
    return path


def main(argv=None):
    """Entry point of the ``campaign`` executable.

    Exit status: 0 when every run finished (whatever the success rates), 1 when some runs
    raised (recorded in the summary, retried on the next invocation), 2 for a bad spec or
    command line (one line on stderr), 130 when interrupted (finished runs are kept).
    """
    parser = argparse.ArgumentParser(
        prog='campaign', description='Run a Monte Carlo campaign of headless PADUAV scenarios '
        '(spec format: docs/campaigns.md).')
    parser.add_argument('spec', help='name in config/campaigns or a path to a spec YAML')
    parser.add_argument('--out', default=None, help='output directory '
                        '(default: out/campaigns/<campaign>)')
    parser.add_argument('--workers', type=int, default=1, help='local worker processes')
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='run on a Dask cluster (tcp://host:8786) instead of local workers')
    parser.add_argument('--format', choices=FORMATS, default='csv', help='table format')
    parser.add_argument('--runs', type=int, default=None,
                        help='at most this many runs per group (the first ones)')
    parser.add_argument('--groups', default=None, help='comma-separated group names to run')
    parser.add_argument('--config', default=None, help='a partial parameter file merged over '
                        'config/paduav.yaml, as for the scenario runner')
    parser.add_argument('--scenario-dir', default=None)
    parser.add_argument('--fresh', action='store_true', help='discard the journal first')
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    try:
        if args.workers < 1:
            raise SpecError(f'--workers: must be >= 1, got {args.workers}')
        if args.runs is not None and args.runs < 1:
            raise SpecError(f'--runs: must be >= 1, got {args.runs}')
        spec_path, spec, groups = load_spec(args.spec)
        if args.groups:
            wanted = args.groups.split(',')
            known = [g['name'] for g in groups]
            for name in wanted:
                if name not in known:
                    raise _unknown(spec_path, '--groups ', name, known)
            groups = [g for g in groups if g['name'] in wanted]
        runs = expand_runs(spec_path, groups, args.config, args.scenario_dir, args.runs)
    except (SpecError, ConfigError, OSError) as exc:
        print(f'campaign: error: {exc}', file=sys.stderr)
        return 2
    out_dir = args.out or os.path.join('out', 'campaigns', spec['campaign'])
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        print(f'campaign: error: --out {out_dir}: exists and is not a directory',
              file=sys.stderr)
        return 2
    if args.fresh and os.path.exists(os.path.join(out_dir, 'journal.jsonl')):
        os.remove(os.path.join(out_dir, 'journal.jsonl'))
    interrupted = False
    try:
        results, errors, stats = run_all(runs, out_dir, args.workers, args.scheduler,
                                         progress=not args.no_progress)
    except SpecError as exc:
        print(f'campaign: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        interrupted = True
        results = read_journal(os.path.join(out_dir, 'journal.jsonl'))
        errors, stats = {}, {'interrupted': True}
    df = build_table(runs, results, errors, groups)
    table = write_table(df, out_dir, args.format)
    summary = summarize(spec, groups, df, runs, errors, stats)
    summary.update(spec=spec_path, table=os.path.basename(table))
    if not args.no_plots:
        summary['plots'] = [os.path.relpath(p, out_dir) for p in plot(df, groups, out_dir)]
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, default=str)
    text = markdown(summary)
    with open(os.path.join(out_dir, 'summary.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(text, end='')
    rate = stats.get('runs_per_minute')
    print(f'campaign: {stats.get("executed", 0)} runs executed, {stats.get("skipped", 0)} '
          f'already done' + (f', {rate:.1f} runs/min' if rate else '') +
          f'; wrote {out_dir}/{{{os.path.basename(table)}, summary.json, summary.md}}')
    if interrupted:
        return 130
    if errors:
        first = next(iter(errors.values()))
        print(f'campaign: {len(errors)} runs raised (retried on the next invocation); first: '
              f'{first}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
