"""Flat-output reference generators (Problem 1): y_1,d = (p_d, theta_d, psi_d) with derivatives.

ROS-free. A :class:`FlatTrajectory` combines a position profile with pitch and yaw profiles and
samples a :class:`FlatReference` with analytic derivatives: position up to jerk, angles up to
the second derivative. Every derivative is the exact derivative of the value (tests compare
them with finite differences). Profiles:

- position: hold, horizontal circle, or one 1-D profile per axis (:class:`AxesPosition`);
- 1-D profiles (an axis, pitch or yaw): constant, or piecewise :class:`Segments` of hold,
  linear ramp with quintic blends, and quintic smooth step;
- :class:`WaypointTrajectory`: minimum-snap (degree 7) or minimum-jerk (degree 5) polynomials
  through waypoints of position, pitch and yaw, time-scaled to velocity and acceleration
  limits;
- :class:`CsvTrajectory`: playback of a CSV of flat outputs through a quintic spline.

Angles are not wrapped: a pitch or yaw profile may turn several times.

Profiles used by the paper's Section 5:

- case 1: position held, pitch from 0 to pi/2 by a quintic smooth step (zero rate and
  acceleration at both ends), then held;
- case 2: the same pitch and yaw while the position follows a horizontal circle.
"""

import math
import os

import numpy as np

from .types import FlatReference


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


class FlatTrajectory:
    """Flat-output reference: position profile plus pitch and yaw profiles.

    Parameters
    ----------
    position : callable t -> (p, v, a, j)
    pitch, yaw : callable t -> (angle, rate, acceleration)
    """

    def __init__(self, position, pitch=None, yaw=None):
        self.position = position
        self.pitch = pitch or ConstantAngle(0.0)
        self.yaw = yaw or ConstantAngle(0.0)

    def sample(self, t):
        """:class:`FlatReference` at time ``t`` [s]."""
        p, v, a, j = self.position(t)
        th, thd, thdd = self.pitch(t)
        ps, psd, psdd = self.yaw(t)
        return FlatReference(p=p, v=v, a=a, j=j, theta=th, theta_dot=thd, theta_ddot=thdd,
                             psi=ps, psi_dot=psd, psi_ddot=psdd, t=float(t))

    __call__ = sample


def hold(p, theta=0.0, psi=0.0):
    """Hover reference: constant position ``p`` [m], pitch ``theta`` and yaw ``psi`` [rad]."""
    return FlatTrajectory(HoldPosition(p), ConstantAngle(theta), ConstantAngle(psi))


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


# --------------------------------------------------------------------------------------------
# Waypoints: minimum-snap / minimum-jerk polynomial splines, time-scaled to the limits
# --------------------------------------------------------------------------------------------
def _deriv_row(n, m, tau, T):
    """Row of the m-th time derivative at normalised time ``tau`` of a degree n-1 polynomial."""
    out = np.zeros(n)
    for k in range(m, n):
        out[k] = math.factorial(k) / math.factorial(k - m) * tau ** (k - m) / T ** m
    return out


class PolynomialSpline:
    """Minimum-derivative spline through ``points`` (N+1, d) at knot times (N+1,).

    Degree ``2 r - 1`` per segment (r = 4: minimum snap, r = 3: minimum jerk), at rest at both
    ends (derivatives 1 .. r-1 zero) and continuous up to the derivative ``2 r - 2`` at the
    interior waypoints: the Euler-Lagrange conditions of min integral |d^r p / dt^r|^2, so the
    square linear system below gives the optimum. Each segment uses the normalised time
    ``tau = (t - t_i) / T_i`` in [0, 1].
    """

    def __init__(self, points, times, order):
        pts = np.asarray(points, dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.r = int(order)
        n = 2 * self.r
        nseg = len(self.times) - 1
        durs = np.diff(self.times)
        A = np.zeros((n * nseg, n * nseg))
        B = np.zeros((n * nseg, pts.shape[1]))
        row = 0
        for i in range(nseg):
            A[row, i * n:(i + 1) * n] = _deriv_row(n, 0, 0.0, durs[i])
            B[row] = pts[i]
            A[row + 1, i * n:(i + 1) * n] = _deriv_row(n, 0, 1.0, durs[i])
            B[row + 1] = pts[i + 1]
            row += 2
        for m in range(1, self.r):
            A[row, 0:n] = _deriv_row(n, m, 0.0, durs[0])
            A[row + 1, (nseg - 1) * n:] = _deriv_row(n, m, 1.0, durs[-1])
            row += 2
        for i in range(nseg - 1):
            for m in range(1, 2 * self.r - 1):
                A[row, i * n:(i + 1) * n] = _deriv_row(n, m, 1.0, durs[i])
                A[row, (i + 1) * n:(i + 2) * n] = -_deriv_row(n, m, 0.0, durs[i + 1])
                row += 1
        self.coef = np.linalg.solve(A, B).reshape(nseg, n, pts.shape[1])
        self.durs = durs
        self.n = n
        self._first, self._last = pts[0], pts[-1]

    def derivatives(self, t, upto=3):
        """Array (upto + 1, d): value and time derivatives at ``t`` (ends held outside)."""
        d = self.coef.shape[2]
        out = np.zeros((upto + 1, d))
        if t <= self.times[0]:
            out[0] = self._first
            return out
        if t >= self.times[-1]:
            out[0] = self._last
            return out
        i = min(int(np.searchsorted(self.times, t, side='right')) - 1, len(self.durs) - 1)
        T = self.durs[i]
        tau = (t - self.times[i]) / T
        c = self.coef[i]
        for m in range(upto + 1):
            acc = np.zeros(d)
            for k in range(self.n - 1, m - 1, -1):
                acc = acc * tau + math.factorial(k) / math.factorial(k - m) * c[k]
            out[m] = acc / T ** m
        return out


class WaypointTrajectory:
    """Flat outputs through waypoints ``(p (3), pitch, yaw)``, limited in rate and acceleration.

    Segment times start from the distances (each segment long enough for its position and
    angle changes at the limits), then all of them are scaled by one factor so that the
    largest sampled |v|, |a| (position norm) and pitch / yaw rate and acceleration meet their
    limits: uniform time scaling keeps the minimum-derivative solution and divides the m-th
    derivative by the factor^m (0.01 % margin for the sampling).

    Parameters
    ----------
    points : (N+1, 5) array of x, y, z [m], pitch, yaw [rad]
    method : 'minimum_snap' or 'minimum_jerk'
    t0 : time of the first waypoint [s]
    v_max, a_max : position limits [m/s, m/s^2]
    w_max, alpha_max : angle rate and acceleration limits [rad/s, rad/s^2]
    """

    SAMPLES = 200   # per segment, for the limits

    def __init__(self, points, method, t0, v_max, a_max, w_max, alpha_max):
        pts = np.asarray(points, dtype=float)
        order = {'minimum_snap': 4, 'minimum_jerk': 3}[method]
        dist = np.linalg.norm(np.diff(pts[:, :3], axis=0), axis=1)
        ang = np.max(np.abs(np.diff(pts[:, 3:], axis=0)), axis=1)
        same = (dist == 0.0) & (ang == 0.0)
        if np.any(same):
            i = int(np.argmax(same))
            raise ReferenceError(f'points[{i}] and points[{i + 1}] are the same waypoint')
        durs = np.maximum.reduce([dist / v_max, np.sqrt(dist / a_max), ang / w_max,
                                  np.sqrt(ang / alpha_max)])
        spline = PolynomialSpline(pts, np.concatenate([[0.0], np.cumsum(durs)]), order)
        ratio = self._worst_ratio(spline, v_max, a_max, w_max, alpha_max)
        times = t0 + np.concatenate([[0.0], np.cumsum(durs * ratio * 1.0001)])
        self.spline = PolynomialSpline(pts, times, order)
        self.t0, self.t_end = float(times[0]), float(times[-1])

    def _worst_ratio(self, spline, v_max, a_max, w_max, alpha_max):
        """The time-scaling factor that brings the largest derivative to its limit."""
        ts = np.concatenate([np.linspace(a, b, self.SAMPLES, endpoint=False)
                             for a, b in zip(spline.times[:-1], spline.times[1:])])
        worst = 0.0
        for t in ts:
            d = spline.derivatives(t, upto=2)
            worst = max(worst, np.linalg.norm(d[1, :3]) / v_max,
                        math.sqrt(np.linalg.norm(d[2, :3]) / a_max),
                        np.max(np.abs(d[1, 3:])) / w_max,
                        math.sqrt(np.max(np.abs(d[2, 3:])) / alpha_max))
        return worst

    def position(self, t):
        """(p, v, a, j), each (3,), at ``t`` [s]."""
        d = self.spline.derivatives(t)
        return d[0, :3], d[1, :3], d[2, :3], d[3, :3]

    def angle(self, index):
        """The pitch (0) or yaw (1) profile: callable t -> (angle, rate, acceleration)."""
        def profile(t):
            d = self.spline.derivatives(t, upto=2)
            return float(d[0, 3 + index]), float(d[1, 3 + index]), float(d[2, 3 + index])
        return profile


class CsvTrajectory:
    """Playback of flat outputs from a CSV: columns ``t, x, y, z, pitch_deg, yaw_deg``.

    The samples are interpolated by a quintic B-spline (``scipy.interpolate``), whose
    derivatives are the reference's velocity, acceleration and jerk (continuous up to the
    fourth derivative); before the first and after the last sample the end values are held
    with zero derivatives.
    """

    COLUMNS = ('t', 'x', 'y', 'z', 'pitch_deg', 'yaw_deg')

    def __init__(self, path):
        from scipy.interpolate import make_interp_spline
        t, y = read_flat_csv(path)
        self._spline = make_interp_spline(t, y, k=5)
        self._ders = [self._spline.derivative(m) for m in (1, 2, 3)]
        self.t0, self.t_end = float(t[0]), float(t[-1])
        self._first, self._last = y[0], y[-1]

    def derivatives(self, t):
        """Array (4, 5): value and derivatives of x, y, z, pitch, yaw at ``t``."""
        out = np.zeros((4, 5))
        if t <= self.t0 or t >= self.t_end:
            out[0] = self._first if t <= self.t0 else self._last
            return out
        out[0] = self._spline(t)
        for m, der in enumerate(self._ders, start=1):
            out[m] = der(t)
        return out

    def position(self, t):
        """(p, v, a, j), each (3,), at ``t`` [s]."""
        d = self.derivatives(t)
        return d[0, :3], d[1, :3], d[2, :3], d[3, :3]

    def angle(self, index):
        """The pitch (0) or yaw (1) profile: callable t -> (angle, rate, acceleration)."""
        def profile(t):
            d = self.derivatives(t)
            return float(d[0, 3 + index]), float(d[1, 3 + index]), float(d[2, 3 + index])
        return profile


def read_flat_csv(path):
    """Read a flat-output CSV; returns t (n,) [s] and (n, 5) x, y, z [m], pitch, yaw [rad]."""
    import csv
    try:
        with open(path, 'r', encoding='utf-8', newline='') as stream:
            rows = [r for r in csv.reader(stream) if r and not r[0].lstrip().startswith('#')]
    except OSError as exc:
        raise ReferenceError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    if not rows:
        raise ReferenceError(f'{path}: empty CSV')
    header = [h.strip() for h in rows[0]]
    for bare in ('pitch', 'yaw'):
        if bare in header:
            raise ReferenceError(f'{path}: column {bare}: angles are given in degrees: name '
                                 f'the column {bare}_deg')
    missing = [c for c in CsvTrajectory.COLUMNS if c not in header]
    if missing:
        raise ReferenceError(f'{path}: missing column {missing[0]} (header: '
                             f'{", ".join(CsvTrajectory.COLUMNS)})')
    idx = [header.index(c) for c in CsvTrajectory.COLUMNS]
    data = []
    for n, row in enumerate(rows[1:], start=2):
        try:
            vals = [float(row[i]) for i in idx]
        except (ValueError, IndexError):
            raise ReferenceError(f'{path}: line {n}: expected numbers in '
                                 f'{", ".join(CsvTrajectory.COLUMNS)}') from None
        if not all(map(math.isfinite, vals)):
            raise ReferenceError(f'{path}: line {n}: NaN or Inf')
        data.append(vals)
    arr = np.array(data, dtype=float).reshape(-1, 6)
    if arr.shape[0] < 6:
        raise ReferenceError(f'{path}: at least 6 samples are needed, got {arr.shape[0]}')
    if np.any(np.diff(arr[:, 0]) <= 0.0):
        n = int(np.argmax(np.diff(arr[:, 0]) <= 0.0)) + 3
        raise ReferenceError(f'{path}: line {n}: t must increase')
    arr[:, 4:] = np.radians(arr[:, 4:])
    return arr[:, 0], arr[:, 1:]


# --------------------------------------------------------------------------------------------
# From a validated scenario ``reference:`` mapping (paduav_control.core.schema)
# --------------------------------------------------------------------------------------------
def _profile(cfg, path):
    if cfg['type'] == 'constant':
        return Constant1D(cfg['value'])
    segs = []
    for i, seg in enumerate(cfg['segments']):
        kind = seg['type']
        if kind == 'hold':
            segs.append(('hold', seg['duration']))
        elif kind == 'step':
            segs.append(('step', seg['duration'], seg['to']))
        else:
            blend = seg.get('blend')
            segs.append(('ramp', seg['duration'], seg['to'],
                         0.25 * seg['duration'] if blend is None else blend))
        try:
            Segments(cfg['start'], segs)
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.segments[{i}]: {exc}') from None
    return Segments(cfg['start'], segs)


def _angle_profile(cfg, path):
    if cfg['type'] == 'constant':
        return ConstantAngle(cfg['value'])
    return AngleProfile(_profile(cfg, path))


def from_config(cfg, base_dir=None, path='reference'):
    """Build a :class:`FlatTrajectory` from a validated ``reference:`` mapping (radians).

    ``cfg`` is the output of :func:`paduav_control.core.schema.validate` with
    :data:`~paduav_control.core.scenario_schema.SCENARIO_SCHEMA` (docs/scenarios.md); ``base_dir``
    resolves a relative CSV path. Raises :class:`ReferenceError` naming the key.
    """
    if 'waypoints' in cfg:
        w = cfg['waypoints']
        pts = [list(p['p']) + [p['pitch'], p['yaw']] for p in w['points']]
        try:
            traj = WaypointTrajectory(pts, w['method'], w['t0'], w['max_velocity'],
                                      w['max_acceleration'], w['max_angular_rate'],
                                      w['max_angular_acceleration'])
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.waypoints: {exc}') from None
        return FlatTrajectory(traj.position, traj.angle(0), traj.angle(1))
    if 'csv' in cfg:
        file = cfg['csv']['file']
        if base_dir and not os.path.isabs(file):
            file = os.path.join(base_dir, file)
        try:
            traj = CsvTrajectory(file)
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.csv.file: {exc}') from None
        return FlatTrajectory(traj.position, traj.angle(0), traj.angle(1))
    pos = cfg['position']
    if pos['type'] == 'hold':
        position = HoldPosition(pos['p'])
    elif pos['type'] == 'circle':
        position = Circle(pos['center'], pos['radius'], pos['period'], pos['t0'],
                          pos['spinup'])
    else:
        position = AxesPosition(*(_profile(pos[a], f'{path}.position.{a}') for a in 'xyz'))
    return FlatTrajectory(position, _angle_profile(cfg['pitch'], f'{path}.pitch'),
                          _angle_profile(cfg['yaw'], f'{path}.yaw'))
