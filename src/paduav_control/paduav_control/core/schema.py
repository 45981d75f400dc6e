"""Strict configuration schemas: the parameter file and the scenario files, one validator.

ROS-free. A schema is a nested ``dict`` of sections whose leaves are :class:`Key` descriptors
(type, unit, range, description, all in one place). :func:`validate` checks a YAML tree against
a schema and returns it normalised (radians, floats), or raises :class:`ConfigError` with one
line that names the file, the full dotted key and, for an unknown key, the nearest valid one:

- an unknown or misspelt key is an error (``did you mean ...``);
- a missing key is an error naming its full path (``partial=True`` skips this check: a partial
  ``--config`` or a scenario's ``params:`` block is merged over ``config/paduav.yaml`` and the
  merged tree is checked complete);
- an angle is given in degrees, in a key ending in ``_deg``, and converted to radians here,
  once; the same key without ``_deg`` is an error that says so;
- integers are accepted wherever a number is expected (and become floats);
- ranges and choices are checked.

The parameter-file schema is :data:`PARAMS_SCHEMA` (``config/paduav.yaml``); the scenario schema
is built by :func:`scenario_schema` (``config/scenarios/*.yaml``, ``docs/scenarios.md``).
Adding a key: add one :class:`Key` to its section here, its value (with unit and source) to
``config/paduav.yaml``; the nodes declare it from the same descriptor (``docs/configuration``
section of ``docs/scenarios.md``).
"""

from dataclasses import dataclass
import difflib
import math

FLOAT, INT, BOOL, STR, VEC, STRS, ANY = ('number', 'integer', 'boolean', 'string', 'vector',
                                         'strings', 'any')


class ConfigError(ValueError):
    """A configuration file, value or option is wrong; the message is one line naming it."""


@dataclass(frozen=True)
class Key:
    """Descriptor of one configuration key.

    Parameters
    ----------
    kind : str
        ``number`` (float; integers accepted), ``integer``, ``boolean``, ``string``,
        ``vector`` (list of numbers) or ``any`` (checked by its user).
    unit : str
        SI unit ('' for none). With ``deg`` the YAML key is ``<name>_deg`` in degrees and the
        validated value is in radians (``unit`` is then the SI unit after conversion).
    doc : str
        What it is (and its source).
    low, high : float, optional
        Bounds of a number or of every element of a vector; ``low_open`` / ``high_open`` make
        them exclusive.
    length : int, optional
        Required length of a vector (None: any length >= ``min_length``).
    choices : tuple of str
        Allowed values of a string.
    deg : bool
        Written in degrees as ``<name>_deg``.
    optional : bool
        May be omitted (``default`` is then used; None means "absent").
    nullable : bool
        ``null`` is a valid value (e.g. an unlimited range).
    default : object
        Value of an omitted optional key.
    read_only : bool
        For the nodes: settable at start-up only.
    """

    kind: str = FLOAT
    unit: str = ''
    doc: str = ''
    low: float = None
    high: float = None
    low_open: bool = False
    high_open: bool = False
    length: int = None
    min_length: int = 1
    choices: tuple = ()
    deg: bool = False
    optional: bool = False
    nullable: bool = False
    default: object = None
    read_only: bool = False

    def spelling(self, name):
        """The key as written in YAML (``name_deg`` for an angle)."""
        return f'{name}_deg' if self.deg else name

    def describe(self):
        """Unit and range as text, e.g. ``[s] > 0``."""
        parts = []
        if self.unit:
            parts.append(f'[{self.unit}]')
        if self.low is not None:
            low = math.degrees(self.low) if self.deg else self.low
            parts.append(f'{">" if self.low_open else ">="} {low:g}')
        if self.high is not None:
            high = math.degrees(self.high) if self.deg else self.high
            parts.append(f'{"<" if self.high_open else "<="} {high:g}')
        if self.choices:
            parts.append('one of ' + ', '.join(self.choices))
        if self.length is not None:
            parts.append(f'{self.length} values')
        return ' '.join(parts)

    def check(self, value, where):
        """Return ``value`` normalised (floats, radians) or raise :class:`ConfigError`.

        ``where`` is the prefix of the message (``file: dotted.key``).
        """
        if value is None:
            if self.nullable:
                return None
            raise ConfigError(f'{where}: a value is required, got null')
        if self.kind == ANY:
            return value
        if self.kind == STR:
            if not isinstance(value, str):
                raise ConfigError(f'{where}: expected a string, got {value!r}')
            if self.choices and value not in self.choices:
                near = nearest(value, self.choices)
                raise ConfigError(f'{where}: {value!r} is not one of {", ".join(self.choices)}'
                                  + (f' (did you mean {near!r}?)' if near else ''))
            return value
        if self.kind == BOOL:
            if not isinstance(value, bool):
                raise ConfigError(f'{where}: expected true or false, got {value!r}')
            return value
        if self.kind == STRS:
            if not isinstance(value, list) or not value:
                raise ConfigError(f'{where}: expected a list of names, got {value!r}')
            return [Key(STR, choices=self.choices).check(v, where) for v in value]
        if self.kind == VEC:
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f'{where}: expected a list of '
                                  f'{self.length or "some"} numbers, got {value!r}')
            if self.length is not None and len(value) != self.length:
                raise ConfigError(f'{where}: expected {self.length} values, got {len(value)}')
            if len(value) < self.min_length:
                raise ConfigError(f'{where}: expected at least {self.min_length} values, got '
                                  f'{len(value)}')
            return [self._number(v, where) for v in value]
        return self._number(value, where)

    def _number(self, value, where):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{where}: expected a number, got {value!r}')
        if self.kind == INT:
            if isinstance(value, float) and not value.is_integer():
                raise ConfigError(f'{where}: expected an integer, got {value!r}')
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f'{where}: must be finite, got {value!r}')
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(f'{where}: must be finite, got {value!r}')
            if self.deg:
                value = math.radians(value)
        low, high = self.low, self.high
        unit = 'deg' if self.deg else self.unit
        shown = math.degrees(value) if self.deg else value
        if low is not None and (value <= low if self.low_open else value < low):
            bound = math.degrees(low) if self.deg else low
            raise ConfigError(f'{where}: must be {">" if self.low_open else ">="} {bound:g}'
                              f'{" " + unit if unit else ""}, got {shown:g}')
        if high is not None and (value >= high if self.high_open else value > high):
            bound = math.degrees(high) if self.deg else high
            raise ConfigError(f'{where}: must be {"<" if self.high_open else "<="} {bound:g}'
                              f'{" " + unit if unit else ""}, got {shown:g}')
        return value


def nearest(name, candidates):
    """The candidate closest to ``name`` (difflib), or None when nothing is close."""
    got = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=1, cutoff=0.5)
    return got[0] if got else None


def where(source, path):
    """Message prefix ``source: path`` (either may be empty)."""
    if source and path:
        return f'{source}: {path}'
    return source or path or 'configuration'


def _join(path, key):
    return f'{path}.{key}' if path else str(key)


def validate(tree, schema, source='', path='', partial=False):
    """Validate ``tree`` (a YAML mapping) against ``schema``; return it normalised.

    Parameters
    ----------
    tree : dict
        The mapping read from YAML (keys as written: ``*_deg`` for angles).
    schema : dict
        Section: name -> :class:`Key` or a nested section (dict), or a callable
        ``(value, source, path, partial) -> normalised`` for a polymorphic entry.
    source : str
        The file (or option) the tree came from, named in every message.
    path : str
        Dotted path of ``tree`` inside the file.
    partial : bool
        Missing keys are allowed (a partial tree to merge over the defaults).

    Returns
    -------
    dict
        Angles in radians under their names without ``_deg``; numbers as floats.
    """
    if not isinstance(tree, dict):
        raise ConfigError(f'{where(source, path)}: expected a mapping, got {_show(tree)}')
    spellings = {}
    for name, entry in schema.items():
        spellings[entry.spelling(name) if isinstance(entry, Key) else name] = name
    out = {}
    for key, value in tree.items():
        name = spellings.get(key)
        if name is None:
            raise ConfigError(_unknown(source, path, key, schema, spellings))
        entry = schema[name]
        full = _join(path, key)
        if isinstance(entry, Key):
            out[name] = entry.check(value, where(source, full))
        elif isinstance(entry, dict):
            out[name] = validate(value, entry, source, full, partial)
        else:
            out[name] = entry(value, source, full, partial)
    if not partial:
        for name, entry in schema.items():
            if name in out:
                continue
            if isinstance(entry, Key) and entry.optional:
                out[name] = entry.default
                continue
            if not isinstance(entry, Key) and getattr(entry, 'optional', False):
                continue
            spelt = entry.spelling(name) if isinstance(entry, Key) else name
            raise ConfigError(f'{where(source, "")}: missing key {_join(path, spelt)}'
                              + (f' ({entry.doc})' if isinstance(entry, Key) and entry.doc
                                 else ''))
    return out


def _show(value):
    text = repr(value)
    return text if len(text) < 60 else text[:57] + '...'


def _unknown(source, path, key, schema, spellings):
    """The message of an unknown key: a bare angle, or the nearest valid key."""
    full = _join(path, key)
    if isinstance(key, str):
        entry = schema.get(key)
        if isinstance(entry, Key) and entry.deg:
            return (f'{where(source, full)}: angles are given in degrees: write '
                    f'{_join(path, key + "_deg")} (a bare angle is not accepted)')
        if key.endswith('_deg') and isinstance(schema.get(key[:-4]), Key):
            return (f'{where(source, full)}: {key[:-4]} is not an angle: write '
                    f'{_join(path, key[:-4])} [{schema[key[:-4]].unit}]')
    near = nearest(key, spellings)
    valid = ', '.join(sorted(spellings))
    return (f'{where(source, full)}: unknown key'
            + (f' (did you mean {_join(path, near)}?)' if near else f' (valid: {valid})'))


def merge(base, override):
    """Deep merge: a copy of ``base`` with the mappings of ``override`` merged in."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def flatten(tree, schema, prefix=''):
    """``[(dotted name as written, Key, value as written)]`` of a validated tree.

    Angles are converted back to degrees under their ``_deg`` names (the form of the file).
    """
    items = []
    for name, entry in schema.items():
        if name not in tree:
            continue
        value = tree[name]
        if isinstance(entry, Key):
            if entry.deg and value is not None:
                value = ([math.degrees(v) for v in value] if isinstance(value, list)
                         else math.degrees(value))
            items.append((_join(prefix, entry.spelling(name)), entry, value))
        elif isinstance(entry, dict):
            items.extend(flatten(value, entry, _join(prefix, name)))
    return items


def lookup(schema, dotted):
    """The :class:`Key` of a dotted name as written (``gains.k_p``), or raise ConfigError."""
    parts = dotted.split('.')
    node = schema
    path = ''
    for i, part in enumerate(parts):
        spellings = {(e.spelling(n) if isinstance(e, Key) else n): n for n, e in node.items()}
        name = spellings.get(part)
        if name is None:
            raise ConfigError(_unknown('', path, part, node, spellings))
        entry = node[name]
        path = _join(path, part)
        if isinstance(entry, Key):
            if i != len(parts) - 1:
                raise ConfigError(f'{path}: is a value, not a section')
            return entry
        if not isinstance(entry, dict):
            raise ConfigError(f'{path}: cannot be set from the command line')
        node = entry
    raise ConfigError(f'{dotted}: is a section, not a value')


def set_dotted(tree, dotted, value):
    """Set ``tree[a][b][c] = value`` for ``dotted = 'a.b.c'`` (creating sections)."""
    parts = dotted.split('.')
    node = tree
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f'{dotted}: {part} is not a section')
    node[parts[-1]] = value


# --------------------------------------------------------------------------------------------
# The parameter file: config/paduav.yaml (one section per table; values and sources there)
# --------------------------------------------------------------------------------------------
def _pos(unit, doc, high=None, **kw):
    """A strictly positive number."""
    return Key(FLOAT, unit, doc, 0.0, high, low_open=True, **kw)


def _nonneg(unit, doc, high=None, **kw):
    return Key(FLOAT, unit, doc, 0.0, high, **kw)


VEHICLE = {
    'mass_subplane': _pos('kg', 'mass m_i of each sub-quadrotor (Table 1)', 100.0),
    'mass_body': _pos('kg', 'mass m_b of the central body (Table 1)', 100.0),
    'inertia_subplane': Key(VEC, 'kg m^2', 'diagonal inertia J_i of each sub-quadrotor',
                            0.0, 10.0, low_open=True, length=3),
    'inertia_body': Key(VEC, 'kg m^2', 'diagonal inertia J_b of the central body', 0.0, 10.0,
                        low_open=True, length=3),
    'arm_length': _pos('m', 'distance p_ix of each quadrotor centre to the body centre', 10.0),
    'thrust_max': _pos('N', 'maximum thrust T_max per quadrotor', 1000.0),
    'torque_max': Key(VEC, 'N m', 'torque limit per subplane axis', 0.0, 100.0, low_open=True,
                      length=3),
    'gravity': _pos('m/s^2', 'gravitational acceleration', 100.0),
}

GAINS = {
    'k_p': _pos('1/s^2', 'position gain (scaled by m_L, eq. 55)'),
    'k_v': _pos('1/s', 'velocity gain (eq. 55)'),
    'k_xi': _pos('1/s^2', 'attitude gain (scaled by M_res, eq. 55)'),
    'k_omega': _pos('1/s', 'angular-rate gain (eq. 55)'),
    'k_p_beta': _pos('N m/rad', 'joint angle gain (eq. 64)'),
    'k_d_beta': _pos('N m s/rad', 'joint rate gain (eq. 64)'),
    'hysteresis_delta': _pos('rad', 'hysteresis width delta of the hybrid jump set '
                             '(eqs. 27-28)', math.pi),
    'force_eps': _pos('N', 'allocation projection / zero-force threshold'),
    'omega_filter_tau': _pos('s', 'low-pass time constant of the filtered omega_d'),
    'omega_dot_filter_tau': _pos('s', 'low-pass time constant of the filtered omega_dot_d'),
    'omega_d_max': _pos('rad/s', 'norm clip of the feed-forward omega_d'),
    'z3_rate_max': _pos('rad/s', 'rate limit of z3 (degenerate-force continuity)'),
    'omega_dot_d_max': _pos('rad/s^2', 'norm clip of the feed-forward omega_dot_d'),
    'beta_dot_filter_tau': _pos('s', 'low-pass time constant of the filtered beta_dot_d'),
    'thrust_reg_weight': _pos('', 'Tikhonov weight of the min-dbeta thrust split'),
}

HINGE = {
    'range': Key(VEC, 'rad', 'mechanical range [beta_min, beta_max] of each passive joint '
                 '(up to 10 turns each way: a wide range is a continuous joint)',
                 -20.0 * math.pi, 20.0 * math.pi, length=2, deg=True),
    'stop_stiffness': _nonneg('N m/rad', 'stiffness of the end stop (penalty spring beyond '
                              'the range)'),
    'stop_damping': _nonneg('N m s/rad', 'damping of the end stop while in contact'),
    'friction_viscous': _nonneg('N m s/rad', 'viscous friction of each hinge'),
    'friction_coulomb': _nonneg('N m', 'Coulomb friction of each hinge (smoothed)'),
    'friction_smoothing': _pos('rad/s', 'joint rate over which the Coulomb friction '
                               'reaches its value (tanh)'),
}

CONTROL = {   # extensions beyond the paper (core.options, docs/conventions.md "Beyond the paper")
    'integral_gain': _nonneg('1/s^3', 'gain k_i of the position integral (0: the paper, '
                             'eq. 55)', 10.0),
    'integral_force_max': _pos('N', 'bound of the integral force per world axis', 1000.0),
    'integral_error_clip': _pos('m', 'clip of the integrated position error per axis', 100.0),
    'integral_hold_error': Key(FLOAT, 'rad', 'attitude error above which the integral is '
                               'frozen', 0.0, math.pi, low_open=True, deg=True),
    'force_management': Key(BOOL, '', 'project the desired force onto the measured body x-z '
                            'plane and taper it with the attitude error'),
    'force_taper_start': Key(FLOAT, 'rad', 'attitude error up to which the full force is '
                             'commanded', 0.0, math.pi, deg=True),
    'force_taper_end': Key(FLOAT, 'rad', 'attitude error from which force_taper_min applies',
                           0.0, math.pi, low_open=True, deg=True),
    'force_taper_min': Key(FLOAT, '', 'force scale at large attitude errors', 0.0, 1.0),
    'thrust_projection': Key(BOOL, '', 'each thrust times max(0, cos(beta - beta_d))'),
}

SIM = {
    'physics_rate_hz': _pos('Hz', 'fixed-step RKMK4 rate of the multibody dynamics', 1e6),
    'control_rate_hz': _pos('Hz', 'controller rate (headless runner and plant node)', 1e5),
    'rotor_time_constant': _nonneg('s', 'first-order lag of thrust and torque; 0 disables', 10.0),
    'clip_torque': Key(BOOL, '', 'clip tau_i to +-vehicle.torque_max at the plant'),
    'divergence_position_error': _pos('m', 'the run stops when |p - p_d| exceeds this'),
    'physics_backend': Key(STR, '', 'RKMK4 substeps in the C kernel or the Python reference',
                           choices=('auto', 'compiled', 'python')),
}

STREAMS = ('position', 'velocity', 'attitude', 'angular_velocity', 'joint_angle', 'joint_rate')

DELAYS = {name: _nonneg('s', f'transport delay of the {name} feedback', 10.0)
          for name in STREAMS}

NOISE = {
    'position': _nonneg('m', 'noise std of the position (world)'),
    'velocity': _nonneg('m/s', 'noise std of the velocity (world)'),
    'attitude': _nonneg('rad', 'noise std of the attitude (rotation vector, body)', deg=True),
    'angular_velocity': _nonneg('rad/s', 'noise std of the angular velocity (body)'),
    'joint_angle': _nonneg('rad', 'noise std of the joint angles', deg=True),
    'joint_rate': _nonneg('rad/s', 'noise std of the joint rates'),
}

DISTURBANCE = {
    'force': Key(VEC, 'N', 'constant world force at the body centre', length=3),
    'torque': Key(VEC, 'N m', 'constant body torque (body FLU)', length=3),
    'force_std': _nonneg('N', 'Gaussian part of the force per world axis'),
    'torque_std': _nonneg('N m', 'Gaussian part of the torque per body axis'),
    'resample_period': _pos('s', 'the Gaussian part is held this long'),
}

NODES = {
    'controller': Key(STR, '', 'position-control allocation', choices=('singularity_free',
                                                                        'baseline')),
    'thrust_method': Key(STR, '', 'thrust split of Algorithm 1',
                         choices=('min_dbeta', 'equal_split')),
    'diagnostics_period': _pos('s', 'period of the /diagnostics status (wall clock)', 60.0,
                               read_only=True),
    'stale_timeout': _pos('s', 'an input silent for this long (wall clock) is reported stale',
                          3600.0),
    'qos_depth': Key(INT, '', 'history depth of every data topic', 1, 1000, read_only=True),
    'plant': {
        'mode': Key(STR, '', 'lockstep (deterministic) or realtime (wall-clock pacing)',
                    choices=('lockstep', 'realtime'), read_only=True),
        'command_timeout': _pos('s', 'lockstep: wall time to wait for the commands of a step',
                                3600.0),
        'resend_after': _nonneg('s', 'lockstep: publish a step once more when its commands '
                                'are late; 0 never', 3600.0),
        'timeout_action': Key(STR, '', 'command after a timeout or for a stale command',
                              choices=('hold_last', 'zero')),
        'max_consecutive_timeouts': Key(INT, '', 'abort the run after this many timeouts in '
                                        'a row; 0 never', 0, 1000000),
        'max_command_age': _pos('s', 'realtime: an older command (sim time) is stale', 10.0),
        'wait_for_graph': Key(BOOL, '', 'lockstep: start when every node is connected',
                              read_only=True),
        'startup_timeout': _nonneg('s', 'wall time to wait for the graph', 3600.0,
                                   read_only=True),
        'startup_settle': _nonneg('s', 'wall time between a complete graph and the first step',
                                  60.0, read_only=True),
        'visualization_rate': _nonneg('Hz', 'rate (sim time) of /paduav/visualization and /tf '
                                      'while they have subscribers; 0 disables both', 1000.0,
                                      read_only=True),
        'tf_joints': Key(BOOL, '', 'also publish base_link -> subplane1/2 on /tf (false: '
                         'robot_state_publisher does, from the ground-truth joint states)',
                         read_only=True),
        'heartbeat_period': _pos('s', 'wall-clock period of the heartbeat on '
                                 '/paduav/sim/heartbeat (the nodes tell a waiting plant from '
                                 'a dead one)', 10.0, read_only=True),
        'realtime_grace_periods': Key(INT, '', 'realtime: timer ticks a step waits past its due '
                                      'tick for its own commands before it is taken with the '
                                      'held ones (missed)', 0, 100, read_only=True),
        'latency_budget': _pos('s', 'realtime: WARN when the p99 of the end-to-end latency '
                               '(odometry published -> both commands back) exceeds this', 10.0),
    },
}

STACK = {
    'executor': Key(STR, '', 'executor of every node process', choices=('single', 'events')),
    'layout': Key(STR, '', 'lockstep default layout: processes (one per node), composed (one '
                  'process) or direct (one process, loop topics in-process)',
                  choices=('processes', 'composed', 'direct')),
    'realtime_layout': Key(STR, '', '--mode realtime default layout',
                           choices=('processes', 'composed', 'direct')),
    'realtime_executor': Key(STR, '', '--mode realtime default executor',
                             choices=('single', 'events')),
    'stop_grace': _pos('s', 'SIGINT -> SIGTERM -> SIGKILL grace when stopping', 3600.0),
}

RECORDING = {
    'storage': Key(STR, '', 'rosbag2 storage of stack --record', choices=('mcap', 'sqlite3')),
}

#: The schema of ``config/paduav.yaml`` (the ``ros__parameters`` tree).
PARAMS_SCHEMA = {
    'vehicle': VEHICLE, 'gains': GAINS, 'control': CONTROL, 'hinge': HINGE, 'sim': SIM,
    'delays': DELAYS, 'noise': NOISE, 'disturbance': DISTURBANCE, 'nodes': NODES,
    'stack': STACK, 'recording': RECORDING,
}

#: The plant's true vehicle in a scenario (``plant:``), merged over the controller's model.
PLANT_SCHEMA = {
    'vehicle': VEHICLE,
    'rotor_time_constant': SIM['rotor_time_constant'],
    'clip_torque': SIM['clip_torque'],
    'hinge': HINGE,
}


# --------------------------------------------------------------------------------------------
# Polymorphic entries: a mapping chosen by its ``type``, and lists
# --------------------------------------------------------------------------------------------
class Variant:
    """A mapping whose ``type`` key selects its schema (``{type: hold, p: [...]}``)."""

    def __init__(self, variants, optional=False):
        self.variants = variants
        self.optional = optional

    def __call__(self, value, source, path, partial=False):
        """Validate ``value``; the result keeps its ``type``."""
        if not isinstance(value, dict):
            raise ConfigError(f'{where(source, path)}: expected a mapping with a type '
                              f'({", ".join(self.variants)}), got {_show(value)}')
        kind = value.get('type')
        if kind not in self.variants:
            near = nearest(kind, self.variants) if isinstance(kind, str) else None
            what = 'missing key type' if kind is None else f'unknown type {kind!r}'
            raise ConfigError(f'{where(source, _join(path, "type"))}: {what}; one of '
                              f'{", ".join(self.variants)}'
                              + (f' (did you mean {near!r}?)' if near else ''))
        body = {k: v for k, v in value.items() if k != 'type'}
        out = validate(body, self.variants[kind], source, path, partial)
        out['type'] = kind
        return out


class ListOf:
    """A list whose items all follow one schema (a section or a :class:`Variant`)."""

    def __init__(self, item, min_length=1, optional=False):
        self.item = item
        self.min_length = min_length
        self.optional = optional

    def __call__(self, value, source, path, partial=False):
        """Validate every item; messages name the item as ``path[i]``."""
        if not isinstance(value, list):
            raise ConfigError(f'{where(source, path)}: expected a list, got {_show(value)}')
        if len(value) < self.min_length:
            raise ConfigError(f'{where(source, path)}: expected at least {self.min_length} '
                              f'items, got {len(value)}')
        out = []
        for i, item in enumerate(value):
            sub = f'{path}[{i}]'
            if isinstance(self.item, dict):
                out.append(validate(item, self.item, source, sub, partial))
            else:
                out.append(self.item(item, source, sub, partial))
        return out


class Section:
    """A nested section that may be omitted as a whole (``optional``) or be partial."""

    def __init__(self, schema, optional=False, partial=None):
        self.schema = schema
        self.optional = optional
        self.partial = partial

    def __call__(self, value, source, path, partial=False):
        """Validate ``value`` against the section (``partial`` if the section says so)."""
        return validate(value, self.schema, source, path,
                        partial if self.partial is None else self.partial)


# --------------------------------------------------------------------------------------------
# The scenario files: config/scenarios/*.yaml (docs/scenarios.md)
# --------------------------------------------------------------------------------------------
def _time(doc, optional=False):
    return Key(FLOAT, 's', doc, 0.0, optional=optional, default=0.0 if optional else None)


def _profile(angle):
    """A 1-D profile of one axis: constant or piecewise segments (angles in degrees)."""
    unit = 'rad' if angle else 'm'
    value = Key(FLOAT, unit, 'value', deg=angle)
    segment = Variant({
        'hold': {'duration': _pos('s', 'time the value is held')},
        'ramp': {'duration': _pos('s', 'time of the ramp, blends included'),
                 'to': Key(FLOAT, unit, 'value at the end', deg=angle),
                 'blend': _pos('s', 'quintic blend at each end (default: duration / 4)',
                               optional=True)},
        'step': {'duration': _pos('s', 'rise time of the smooth (quintic) step'),
                 'to': Key(FLOAT, unit, 'value at the end', deg=angle)},
    })
    return Variant({
        'constant': {'value': value},
        'segments': {'start': Key(FLOAT, unit, 'value at t = 0', deg=angle),
                     'segments': ListOf(segment)},
    })


_VEC3 = Key(VEC, 'm', 'position [x, y, z] (world ENU)', length=3)

POSITION = Variant({
    'hold': {'p': _VEC3},
    'circle': {'center': _VEC3, 'radius': _pos('m', 'radius'), 'period': _pos('s', 'period'),
               't0': _time('start time', optional=True),
               'spinup': _nonneg('s', 'smooth spin-up time', optional=True, default=0.0)},
    'axes': {'x': _profile(False), 'y': _profile(False), 'z': _profile(False)},
})

WAYPOINTS = {
    'method': Key(STR, '', 'polynomial order', choices=('minimum_snap', 'minimum_jerk')),
    't0': _time('time of the first waypoint', optional=True),
    'max_velocity': _pos('m/s', 'limit of |v|'),
    'max_acceleration': _pos('m/s^2', 'limit of |a|'),
    'max_angular_rate': _pos('rad/s', 'limit of |pitch rate| and |yaw rate|', deg=True),
    'max_angular_acceleration': _pos('rad/s^2', 'limit of the pitch and yaw accelerations',
                                     deg=True),
    'points': ListOf({'p': _VEC3, 'pitch': Key(FLOAT, 'rad', 'pitch', deg=True),
                      'yaw': Key(FLOAT, 'rad', 'yaw', deg=True)}, min_length=2),
}

def _reference(value, source, path, partial=False):
    """``reference:``: position + pitch + yaw profiles, or ``waypoints``, or ``csv``."""
    if not isinstance(value, dict):
        raise ConfigError(f'{where(source, path)}: expected a mapping, got {_show(value)}')
    if 'waypoints' in value or 'csv' in value:
        forms = [k for k in ('waypoints', 'csv', 'position', 'pitch', 'yaw') if k in value]
        if len(forms) > 1:
            raise ConfigError(f'{where(source, path)}: give one of waypoints, csv or '
                              f'position/pitch/yaw, not {" and ".join(forms)}')
        if 'waypoints' in value:
            return validate(value, {'waypoints': WAYPOINTS}, source, path)
        return validate(value, {'csv': {'file': Key(STR, '', 'CSV of t, x, y, z, pitch_deg, '
                                                    'yaw_deg (relative to the scenario)')}},
                        source, path)
    return validate(value, {'position': POSITION, 'pitch': _profile(True),
                            'yaw': _profile(True)}, source, path)


REFERENCE = _reference

EVENT = Variant({
    'gust': {'shape': Key(STR, '', 'step or 1-cosine', choices=('step', 'one_cosine')),
             't0': _time('start'), 'duration': _pos('s', 'length of the gust'),
             'force': Key(VEC, 'N', 'peak force (world) at the body centre', length=3),
             'torque': Key(VEC, 'N m', 'peak torque (body)', length=3, optional=True,
                           default=[0.0, 0.0, 0.0])},
    'thrust_loss': {'t0': _time('start'),
                    'subplane': Key(INT, '', 'subplane whose rotor group loses thrust', 1, 2),
                    'factor': Key(FLOAT, '', 'remaining fraction of its thrust and torque',
                                  0.0, 1.0),
                    'duration': _pos('s', 'length (default: until the end)', optional=True)},
    'sensor_dropout': {'t0': _time('start'), 'duration': _pos('s', 'length'),
                       'streams': Key(STRS, '', 'streams that hold their last sample',
                                      choices=STREAMS)},
})

INITIAL = {
    'p': _VEC3,
    'v': Key(VEC, 'm/s', 'velocity (world)', length=3, optional=True, default=[0.0] * 3),
    'roll': Key(FLOAT, 'rad', 'ZYX roll', deg=True, optional=True, default=0.0),
    'pitch': Key(FLOAT, 'rad', 'ZYX pitch', deg=True, optional=True, default=0.0),
    'yaw': Key(FLOAT, 'rad', 'ZYX yaw', deg=True, optional=True, default=0.0),
    'omega': Key(VEC, 'rad/s', 'angular velocity (body)', length=3, optional=True,
                 default=[0.0] * 3),
    'beta': Key(VEC, 'rad', 'joint angles beta_1, beta_2', length=2, deg=True, optional=True,
                default=[0.0, 0.0]),
    'beta_dot': Key(VEC, 'rad/s', 'joint rates', length=2, optional=True, default=[0.0, 0.0]),
}

#: The schema of a scenario file.
SCENARIO_SCHEMA = {
    'name': Key(STR, '', 'name of the run (default: the file name)', optional=True),
    'duration': _pos('s', 'simulated time'),
    'initial': INITIAL,
    'reference': REFERENCE,
    'params': Section(PARAMS_SCHEMA, optional=True, partial=True),
    'plant': Section(PLANT_SCHEMA, optional=True, partial=True),
    'events': ListOf(EVENT, min_length=0, optional=True),
}
