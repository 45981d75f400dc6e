"""Validation of input values: a malformed message raises :class:`Rejected`, never a crash.

Sizes, NaN/Inf and quaternion norms are checked before a value reaches the core; the nodes count
and log each rejection (:meth:`paduav_control.nodes.base_node.PaduavNode.reject`).
"""

import math

import numpy as np


class Rejected(ValueError):
    """An input message is malformed: ``kind`` is 'nonfinite', 'size', 'name', or 'value'."""

    def __init__(self, kind, detail):
        super().__init__(f'{kind}: {detail}')
        self.kind = kind
        self.detail = detail


def _finite_list(values, n, what):
    """``values`` (a list or tuple of numbers) as a list of ``n`` finite floats.

    The checks of :func:`finite_vector` in plain Python (a NumPy call on 3-4 floats costs more
    than the check): raises :class:`Rejected` on a wrong size or a NaN/Inf, and returns None
    when ``values`` is not a flat list or tuple of numbers, for the NumPy path to decide.
    """
    if not isinstance(values, (list, tuple)):
        return None
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        return None
    if len(out) != n:
        raise Rejected('size', f'{what}: expected {n} values, got {len(out)}')
    # NaN and +-Inf propagate into the sum; a finite sum proves every value finite (a sum that
    # overflows is rechecked value by value, so large finite values pass as with NumPy).
    total = sum(out)
    if total - total != 0.0 and not all(map(math.isfinite, out)):
        raise Rejected('nonfinite', f'{what}: NaN or Inf in {out}')
    return out


def finite_vector(values, n, what):
    """Return ``values`` as a float (n,) array or raise :class:`Rejected`."""
    out = _finite_list(values, n, what)
    if out is not None:
        return np.array(out)
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise Rejected('value', f'{what}: not numeric ({exc})') from exc
    if arr.shape != (n,):
        raise Rejected('size', f'{what}: expected {n} values, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise Rejected('nonfinite', f'{what}: NaN or Inf in {arr.tolist()}')
    return arr


def finite_scalar(value, what):
    """Return ``value`` as a finite float or raise :class:`Rejected`."""
    out = _finite_list([value], 1, what)
    return out[0] if out is not None else float(finite_vector([value], 1, what)[0])


def unit_quaternion(values, what='orientation'):
    """Validate and normalise a quaternion (x, y, z, w); reject norms far from 1."""
    q = finite_vector(values, 4, what)
    norm = math.sqrt(q.dot(q))  # np.linalg.norm's own computation, without its overhead
    if not 0.9 < norm < 1.1:
        raise Rejected('value', f'{what}: quaternion norm {norm:.3g} is not 1')
    return q / norm


def clip_symmetric(x, limit):
    """Clip ``x`` to ``[-limit, limit]`` (an actuator limit); returns (value, clipped)."""
    if x > limit:
        return limit, True
    if x < -limit:
        return -limit, True
    return x, False

