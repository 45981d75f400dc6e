"""Exception types of the control core and the one input check every module uses."""

import numpy as np

_NDARRAY = np.ndarray
_F64 = np.dtype(np.float64)


class InvalidInput(ValueError):
    """A state, reference, setpoint or time step is NaN/Inf (or otherwise unusable).

    Raised before any memory is updated, so the caller can drop the sample and keep the previous
    command (the nodes) or stop the run (the headless runner). The message names the field.
    """


class NumericalError(FloatingPointError):
    """An internal computation produced a non-finite value (a bug; never expected)."""


def all_finite(values):
    """True when every number of the flat sequence ``values`` is finite.

    NaN and +-Inf propagate into the sum (Inf - Inf = NaN). Finite values so large that the sum
    overflows (~1e308) count as not finite, which is intended: no physical quantity is near.
    """
    total = sum(values)
    return total - total == 0.0


def check_finite(name, values):
    """Raise :class:`InvalidInput` unless every number in ``values`` is finite.

    Parameters
    ----------
    name : str
        Field name for the message.
    values : iterable of float
        Flat sequence (a numpy array is accepted).
    """
    try:
        ok = all_finite(values)
    except TypeError as exc:
        raise InvalidInput(f'{name}: expected numbers, got {values!r}') from exc
    if not ok:
        raise InvalidInput(f'{name} is not finite: {list(values)!r}')


def floats(name, x, n):
    """The ``n`` entries of the vector ``x`` as a list of Python floats (not checked finite).

    ``x`` is an array or a sequence; each entry is ``float(x[i])`` (a 1-D float64 array is read
    by one ``tolist()``, which gives the same floats).

    Raises
    ------
    InvalidInput
        Naming ``name``: not ``n`` numbers.
    """
    try:
        if type(x) is _NDARRAY and x.dtype is _F64 and x.ndim == 1:
            vals = x.tolist()
        else:
            vals = [float(c) for c in x]
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f'{name}: expected {n} numbers, got {x!r}') from exc
    if len(vals) != n:
        raise InvalidInput(f'{name}: expected {n} numbers, got {len(vals)}')
    return vals


def finite_floats(name, x, n):
    """:func:`floats` checked finite (:class:`InvalidInput` naming ``name`` otherwise)."""
    vals = floats(name, x, n)
    check_finite(name, vals)
    return vals


def finite_float(name, x):
    """``float(x)`` checked finite; :class:`InvalidInput` naming ``name`` otherwise."""
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f'{name}: expected a number, got {x!r}') from exc
    if v - v != 0.0:
        raise InvalidInput(f'{name} is not finite: {v!r}')
    return v
