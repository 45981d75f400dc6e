"""Thrust calibration: collective thrust in newtons <-> normalised autopilot thrust in [0, 1].

The autopilot's ``thrust`` field (SET_ATTITUDE_TARGET) and throttle (SET_ACTUATOR_CONTROL_TARGET
control 3) are normalised. A calibration curve ``T(u)`` [N] of the normalised command ``u`` comes
from a thrust-stand test of the quadrotor (all four rotors). Two forms are accepted:

``table``
    ``points: [[u0, T0], [u1, T1], ...]`` with ``u`` strictly increasing from 0 to 1 and ``T``
    strictly increasing; piecewise-linear between points.
``quadratic``
    ``coefficients: [c0, c1, c2]`` with ``T(u) = c0 + c1 u + c2 u^2``, required to be strictly
    increasing on [0, 1].
``linear``
    ``thrust_max_n: T1`` with ``T(u) = T1 u``.

The inverse ``u(T)`` is applied to each command; a thrust outside ``[T(0), T(1)]`` is clipped to
the range and reported as saturated.
"""

import math

import numpy as np


class CalibrationError(ValueError):
    """A calibration curve is malformed, not monotonic or not finite."""


class ThrustCurve:
    """Monotonic map between normalised thrust ``u`` in [0, 1] and thrust ``T`` [N].

    Parameters
    ----------
    u : array_like
        Breakpoints of the normalised command, strictly increasing, first 0, last 1.
    thrust : array_like
        Thrust [N] at each breakpoint, strictly increasing, finite.
    kind : str
        Name of the source form, for messages.
    """

    def __init__(self, u, thrust, kind='table'):
        self.u = np.asarray(u, dtype=float)
        self.thrust = np.asarray(thrust, dtype=float)
        self.kind = kind
        if self.u.ndim != 1 or self.u.shape != self.thrust.shape or self.u.size < 2:
            raise CalibrationError('calibration needs at least two (u, thrust) points')
        if not (np.all(np.isfinite(self.u)) and np.all(np.isfinite(self.thrust))):
            raise CalibrationError('calibration points must be finite')
        if abs(self.u[0]) > 1e-12 or abs(self.u[-1] - 1.0) > 1e-12:
            raise CalibrationError('calibration u must run from 0 to 1')
        if np.any(np.diff(self.u) <= 0.0):
            raise CalibrationError('calibration u must be strictly increasing')
        if np.any(np.diff(self.thrust) <= 0.0):
            raise CalibrationError('calibration thrust must be strictly increasing in u')
        if self.thrust[0] < 0.0:
            raise CalibrationError('calibration thrust at u = 0 must be >= 0 N')

    @property
    def thrust_min(self):
        """Thrust [N] at u = 0."""
        return float(self.thrust[0])

    @property
    def thrust_max(self):
        """Thrust [N] at u = 1."""
        return float(self.thrust[-1])

    def thrust_of(self, u):
        """Thrust [N] at normalised command ``u`` (clipped to [0, 1])."""
        return float(np.interp(min(max(u, 0.0), 1.0), self.u, self.thrust))

    def normalise(self, thrust_n):
        """Normalised command for ``thrust_n`` [N].

        Returns
        -------
        u : float
            In [0, 1].
        saturated : bool
            True when ``thrust_n`` was outside ``[thrust_min, thrust_max]`` and was clipped.
        """
        if not math.isfinite(thrust_n):
            raise ValueError('thrust is not finite')
        saturated = thrust_n > self.thrust_max or thrust_n < self.thrust_min
        t = min(max(thrust_n, self.thrust_min), self.thrust_max)
        return float(np.interp(t, self.thrust, self.u)), bool(saturated)

    @classmethod
    def linear(cls, thrust_max_n):
        """``T(u) = thrust_max_n u``."""
        if not (isinstance(thrust_max_n, (int, float)) and math.isfinite(thrust_max_n)
                and thrust_max_n > 0.0):
            raise CalibrationError(f'thrust_max_n must be a positive number, got {thrust_max_n!r}')
        return cls([0.0, 1.0], [0.0, float(thrust_max_n)], kind='linear')

    @classmethod
    def quadratic(cls, coefficients, samples=201):
        """``T(u) = c0 + c1 u + c2 u^2``, sampled densely and inverted piecewise-linearly."""
        try:
            c = np.asarray(coefficients, dtype=float)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f'coefficients must be numbers: {coefficients!r}') from exc
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise CalibrationError('quadratic calibration needs three finite coefficients')
        # dT/du = c1 + 2 c2 u is linear in u: positive on [0, 1] iff positive at both ends.
        if c[1] <= 0.0 or c[1] + 2.0 * c[2] <= 0.0:
            raise CalibrationError(
                'quadratic calibration must be strictly increasing on [0, 1] '
                f'(dT/du at 0 and 1: {c[1]:.4g}, {c[1] + 2.0 * c[2]:.4g})')
        u = np.linspace(0.0, 1.0, samples)
        return cls(u, c[0] + c[1] * u + c[2] * u * u, kind='quadratic')

    @classmethod
    def from_config(cls, cfg):
        """Build from a mapping ``{type: table|quadratic|linear, ...}`` (see module docstring)."""
        if not isinstance(cfg, dict):
            raise CalibrationError(f'thrust_calibration must be a mapping, got {cfg!r}')
        kind = cfg.get('type', 'linear')
        if kind == 'linear':
            return cls.linear(cfg.get('thrust_max_n'))
        if kind == 'quadratic':
            return cls.quadratic(cfg.get('coefficients'))
        if kind == 'table':
            pts = cfg.get('points')
            try:
                arr = np.asarray(pts, dtype=float)
            except (TypeError, ValueError) as exc:
                raise CalibrationError(f'points must be [[u, thrust_n], ...]: {pts!r}') from exc
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise CalibrationError(f'points must be [[u, thrust_n], ...]: {pts!r}')
            return cls(arr[:, 0], arr[:, 1], kind='table')
        raise CalibrationError(f'unknown thrust_calibration type {kind!r}')
