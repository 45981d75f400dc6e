"""Sampled references (Problem 1): waypoint splines and CSV playback of flat outputs.

ROS-free. :class:`WaypointTrajectory`: minimum-snap (degree 7) or minimum-jerk (degree 5)
polynomials through waypoints of position, pitch and yaw, time-scaled to velocity and
acceleration limits; :class:`CsvTrajectory`: playback of a CSV of flat outputs through a
quintic spline (:class:`PolynomialSpline`). Both hand their position and angle profiles to
:class:`paduav_control.core.reference.FlatTrajectory`.
"""

import math

import numpy as np

from .reference_profiles import ReferenceError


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
