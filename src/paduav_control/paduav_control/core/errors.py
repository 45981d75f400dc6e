"""Exception types of the control core."""


class InvalidInput(ValueError):
    """A state, reference, setpoint or time step is NaN/Inf (or otherwise unusable).

    Raised before any memory is updated, so the caller can drop the sample and keep the previous
    command (the nodes) or stop the run (the headless runner). The message names the field.
    """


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
        total = sum(values)
    except TypeError as exc:
        raise InvalidInput(f'{name}: expected numbers, got {values!r}') from exc
    # NaN and +-Inf propagate into the sum (Inf - Inf = NaN). Finite values so large that the
    # sum overflows (~1e308) are rejected too, which is intended: no physical input is near.
    if total - total != 0.0:
        raise InvalidInput(f'{name} is not finite: {list(values)!r}')


class NumericalError(FloatingPointError):
    """An internal computation produced a non-finite value (a bug; never expected)."""
