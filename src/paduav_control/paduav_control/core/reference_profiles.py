"""Analytic reference profiles (Problem 1): 1-D profiles, angles and position families.

ROS-free. Each profile is a callable of time [s] with analytic derivatives (the exact
derivatives of the value; tests compare them with finite differences): an angle profile returns
(angle, rate, acceleration), a position profile (p, v, a, j), a 1-D profile the value and its
first three derivatives. Families: constant and ramped angles, position hold, the horizontal
circle of case 2, piecewise :class:`Segments` (hold, linear ramp with quintic blends, quintic
smooth step) per axis (:class:`AxesPosition`) or as an angle (:class:`AngleProfile`).
:class:`paduav_control.core.reference.FlatTrajectory` combines them.
"""

import math

import numpy as np


def _smoothstep(x):
    """Quintic smooth step s(x) = 10x^3 - 15x^4 + 6x^5 and its first three derivatives in x."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    x2 = x * x
    return (x2 * x * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) ** 2,
            60.0 * x * (1.0 - 3.0 * x + 2.0 * x2), 60.0 * (1.0 - 6.0 * x + 6.0 * x2))


class ConstantAngle:
    """A constant angle [rad]."""

    def __init__(self, value=0.0):
        self.value = float(value)

    def __call__(self, t):
        """Return (angle [rad], rate [rad/s], acceleration [rad/s^2]) at ``t`` [s]."""
        return self.value, 0.0, 0.0


class AngleRamp:
    """Quintic smooth step of an angle from ``start`` to ``end`` [rad] over ``[t0, t0 + T]``."""

    def __init__(self, start, end, t0, duration):
        if not duration > 0.0:
            raise ValueError(f'ramp duration must be > 0 s, got {duration!r}')
        self.start, self.end = float(start), float(end)
        self.t0, self.duration = float(t0), float(duration)

    def __call__(self, t):
        """Return (angle [rad], rate [rad/s], acceleration [rad/s^2]) at ``t`` [s]."""
        s, ds, dds, _ = _smoothstep((t - self.t0) / self.duration)
        span = self.end - self.start
        return (self.start + span * s, span * ds / self.duration,
                span * dds / self.duration ** 2)


class HoldPosition:
    """Constant position ``p`` (3,) [m, world]."""

    def __init__(self, p):
        self.p = np.asarray(p, dtype=float).reshape(3)

    def __call__(self, t):
        """Return (p, v, a, j), each (3,), at ``t`` [s]."""
        z = np.zeros(3)
        return self.p.copy(), z, z.copy(), z.copy()


class Circle:
    """Horizontal circle ``c + r (cos phi, sin phi, 0)`` [m, world], counter-clockwise.

    The phase spins up smoothly: ``phi_dot = w s((t - t0) / T_b)`` with the quintic smooth step
    ``s`` over the spin-up time ``T_b`` (``w = 2 pi / period``), so the reference starts at rest
    at ``c + (r, 0, 0)`` with zero acceleration and has continuous jerk. ``T_b = 0`` starts at
    full speed.

    Derivatives with ``T = (-sin phi, cos phi, 0)``, ``N = (cos phi, sin phi, 0)``:
    ``v = r phi' T``, ``a = r phi'' T - r phi'^2 N``,
    ``j = r (phi''' - phi'^3) T - 3 r phi' phi'' N``.
    """

    def __init__(self, center, radius, period, t0=0.0, spinup=0.0):
        if not (radius > 0.0 and period > 0.0 and spinup >= 0.0):
            raise ValueError('circle: radius and period must be > 0, spinup >= 0')
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.radius = float(radius)
        self.rate = 2.0 * math.pi / float(period)
        self.t0 = float(t0)
        self.spinup = float(spinup)

    def phase(self, t):
        """Return (phi, phi', phi'', phi''') at ``t`` [rad, rad/s, rad/s^2, rad/s^3]."""
        tau = t - self.t0
        w, tb = self.rate, self.spinup
        if tau <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if tb > 0.0 and tau < tb:
            x = tau / tb
            s, ds, dds, _ = _smoothstep(x)
            integral = x ** 4 * (2.5 - 3.0 * x + x * x)
            return w * tb * integral, w * s, w * ds / tb, w * dds / tb ** 2
        return w * (tau - 0.5 * tb), w, 0.0, 0.0

    def __call__(self, t):
        """Return (p, v, a, j), each (3,), at ``t`` [s]."""
        phi, d1, d2, d3 = self.phase(t)
        r = self.radius
        c, s = math.cos(phi), math.sin(phi)
        tan = np.array([-s, c, 0.0])
        nor = np.array([c, s, 0.0])
        p = self.center + r * nor
        v = r * d1 * tan
        a = r * d2 * tan - r * d1 * d1 * nor
        j = r * (d3 - d1 ** 3) * tan - 3.0 * r * d1 * d2 * nor
        return p, v, a, j


class ReferenceError(ValueError):
    """A reference cannot be built (the message names the key)."""


# --------------------------------------------------------------------------------------------
# 1-D profiles: value and its first three derivatives
# --------------------------------------------------------------------------------------------
def _smoothstep_integral(x):
    """Integral of the quintic smooth step from 0 to ``x`` in [0, 1] (1/2 at x = 1)."""
    return x ** 4 * (2.5 - 3.0 * x + x * x)


class Segments:
    """Piecewise 1-D profile from ``start`` at t = 0 through consecutive segments.

    Each segment is ``('hold', T)``, ``('step', T, to)`` (quintic smooth step to ``to`` over
    T: zero rate and acceleration at both ends) or ``('ramp', T, to, blend)`` (constant rate
    ``V = (to - from) / (T - blend)`` with quintic blends of length ``blend <= T / 2`` at both
    ends, so the acceleration and jerk are continuous). After the last segment the value is
    held. ``__call__(t)`` returns (value, rate, acceleration, jerk).
    """

    def __init__(self, start, segments):
        self.start = float(start)
        self.pieces = []        # (t0, T, kind, from, to, blend)
        t0, value = 0.0, self.start
        for seg in segments:
            kind, dur = seg[0], float(seg[1])
            if not dur > 0.0:
                raise ReferenceError(f'segment duration must be > 0, got {dur!r}')
            to = value if kind == 'hold' else float(seg[2])
            blend = float(seg[3]) if kind == 'ramp' else 0.0
            if kind == 'ramp' and not 0.0 < blend <= 0.5 * dur:
                raise ReferenceError(f'blend must be in (0, duration / 2 = {0.5 * dur:g}] s, '
                                     f'got {blend:g}')
            self.pieces.append((t0, dur, kind, value, to, blend))
            t0, value = t0 + dur, to
        self.end_time, self.end = t0, value

    def __call__(self, t):
        """(value, rate, acceleration, jerk) at ``t`` [s]."""
        for t0, dur, kind, a, b, blend in self.pieces:
            if t < t0 + dur:
                if t < t0 or kind == 'hold':
                    return a, 0.0, 0.0, 0.0
                span = b - a
                if kind == 'step':
                    s, ds, dds, ddds = _smoothstep((t - t0) / dur)
                    return (a + span * s, span * ds / dur, span * dds / dur ** 2,
                            span * ddds / dur ** 3)
                return _ramp(t - t0, dur, blend, a, b)
        return self.end, 0.0, 0.0, 0.0


def _ramp(u, dur, blend, a, b):
    """Linear ramp from ``a`` to ``b`` over ``dur`` with quintic blends, at local time u."""
    rate = (b - a) / (dur - blend)
    if u < blend:
        x = u / blend
        s, ds, dds, _ = _smoothstep(x)
        return (a + rate * blend * _smoothstep_integral(x), rate * s, rate * ds / blend,
                rate * dds / blend ** 2)
    if u <= dur - blend:
        return a + rate * (0.5 * blend + (u - blend)), rate, 0.0, 0.0
    y = (dur - u) / blend
    s, ds, dds, _ = _smoothstep(y)
    return (b - rate * blend * _smoothstep_integral(y), rate * s, -rate * ds / blend,
            rate * dds / blend ** 2)


class Constant1D:
    """A constant 1-D profile."""

    def __init__(self, value):
        self.value = float(value)

    def __call__(self, t):
        """(value, 0, 0, 0)."""
        return self.value, 0.0, 0.0, 0.0


class AngleProfile:
    """A 1-D profile used as an angle: returns (angle, rate, acceleration)."""

    def __init__(self, profile):
        self.profile = profile

    def __call__(self, t):
        """(angle [rad], rate [rad/s], acceleration [rad/s^2]) at ``t`` [s]."""
        x, d1, d2, _ = self.profile(t)
        return x, d1, d2


class AxesPosition:
    """Position from one 1-D profile per world axis: returns (p, v, a, j), each (3,)."""

    def __init__(self, x, y, z):
        self.axes = (x, y, z)

    def __call__(self, t):
        """(p, v, a, j) at ``t`` [s]."""
        vals = np.array([axis(t) for axis in self.axes])   # (3, 4)
        return vals[:, 0].copy(), vals[:, 1].copy(), vals[:, 2].copy(), vals[:, 3].copy()
