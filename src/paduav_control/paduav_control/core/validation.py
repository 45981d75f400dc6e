"""The configuration validator: the :class:`Key` descriptor and the checks of a YAML tree.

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

The schemas themselves (the key tables) are :mod:`paduav_control.core.schema` (the parameter
file) and :mod:`paduav_control.core.scenario_schema` (the scenario files).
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


def _pos(unit, doc, high=None, **kw):
    """A strictly positive number."""
    return Key(FLOAT, unit, doc, 0.0, high, low_open=True, **kw)


def _nonneg(unit, doc, high=None, **kw):
    return Key(FLOAT, unit, doc, 0.0, high, **kw)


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
