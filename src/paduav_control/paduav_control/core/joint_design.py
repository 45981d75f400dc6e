"""Design of the joint trackers (eq. 64) for a sampled loop with delay and actuator lag.

The isolated joint loop (body not rotating, docs/conventions.md "Joint loop design"):

    beta_dot = lambda,  J_iyy lambda_dot = tau_a,  tau_m tau_a_dot = u - tau_a

with ``u`` the commanded joint torque, held for one control period ``T`` (zero-order hold),
``tau_m`` the first-order rotor (torque) lag (``tau_m = 0``: no lag state) and the measured
``beta``, ``lambda`` delayed by ``d_a`` and ``d_r`` whole control periods. The tracker is
``u = -k_p beta_meas - k_d lambda_meas`` (reference zero: the loop is linear, so stability and
margins do not depend on the reference).

Everything here is exact for that model: the plant is discretised exactly (the matrix
exponential in closed form), the closed loop is a finite matrix whose spectral radius decides
stability, and the open loop ``L(z) = [k_p z^-d_a, k_d z^-d_r] (zI - A)^-1 B`` (broken at the
torque input) gives the gain and phase margins on the unit circle. :func:`design_gains` picks
``(k_p, k_d)`` that meet stated margins over a whole envelope of delays and lags.
"""

from dataclasses import dataclass
import math

import numpy as np


def delay_steps(delay, period):
    """Whole control periods a stream of ``delay`` [s] lags at ``period`` [s].

    A delay line returns the newest sample stamped at or before ``t - delay``; samples come
    every ``period``, so the age is ``ceil(delay / period)`` periods (a tolerance of 1e-9
    periods absorbs rounding of configured values such as 0.01 / 0.005).
    """
    if not (delay >= 0.0 and period > 0.0):
        raise ValueError('delay must be >= 0 and period > 0')
    return int(math.ceil(delay / period - 1e-9))


def plant_matrices(inertia, period, lag):
    """Exact ZOH discretisation ``x+ = A x + B u`` of the joint plant.

    Parameters
    ----------
    inertia : float, J_iyy [kg m^2] > 0
    period : float, control period T [s] > 0
    lag : float, rotor torque time constant tau_m [s] >= 0 (0: no lag state)

    Returns
    -------
    A : (n, n), B : (n,) with n = 2 (no lag) or 3; state (beta [rad], lambda [rad/s],
        tau_a [N m])
    """
    if not (inertia > 0.0 and period > 0.0 and lag >= 0.0):
        raise ValueError('inertia and period must be > 0, lag >= 0')
    T, J = float(period), float(inertia)
    if lag == 0.0:
        return np.array([[1.0, T], [0.0, 1.0]]), np.array([T * T / (2.0 * J), T / J])
    tm = float(lag)
    e = math.exp(-T / tm)
    g = tm * (1.0 - e)                  # integral of exp(-s / tm) over one period
    a = np.array([[1.0, T, (tm * T - tm * g) / J],
                  [0.0, 1.0, g / J],
                  [0.0, 0.0, e]])
    b = np.array([(0.5 * T * T - tm * T + tm * g) / J, (T - g) / J, 1.0 - e])
    return a, b


def closed_loop_matrix(k_p, k_d, inertia, period, lag=0.0, d_angle=0, d_rate=None):
    """Closed-loop matrix of the sampled joint loop.

    State: the plant state at step k, then the last ``max(d_angle, d_rate)`` measured
    (beta, lambda) pairs. ``d_rate`` defaults to ``d_angle``.

    Returns
    -------
    M : (n + 2 D, n + 2 D) with D = max(d_angle, d_rate)
    """
    d_rate = d_angle if d_rate is None else d_rate
    if d_angle < 0 or d_rate < 0:
        raise ValueError('delays must be >= 0 steps')
    a, b = plant_matrices(inertia, period, lag)
    n = a.shape[0]
    dmax = max(d_angle, d_rate)
    size = n + 2 * dmax
    m = np.zeros((size, size))
    m[:n, :n] = a

    def col(stream, d):
        # column of the delayed measured value of stream (0 beta, 1 lambda) in the state
        return stream if d == 0 else n + 2 * (d - 1) + stream

    m[:n, col(0, d_angle)] -= b * k_p
    m[:n, col(1, d_rate)] -= b * k_d
    if dmax:
        m[n:n + 2, 0:2] = np.eye(2)            # newest history entry: x_k's (beta, lambda)
        for i in range(1, dmax):
            m[n + 2 * i:n + 2 * i + 2, n + 2 * (i - 1):n + 2 * i] = np.eye(2)
    return m


def spectral_radius(k_p, k_d, inertia, period, lag=0.0, d_angle=0, d_rate=None):
    """Largest closed-loop eigenvalue modulus; < 1 is asymptotic stability (exact)."""
    m = closed_loop_matrix(k_p, k_d, inertia, period, lag, d_angle, d_rate)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def open_loop(k_p, k_d, inertia, period, lag, d_angle, d_rate, omega):
    """Open-loop frequency response ``L(e^{j omega T})`` broken at the torque input.

    ``u = -L u`` closes the loop. ``omega`` : (N,) [rad/s] in (0, pi / T]. Returns (N,)
    complex.
    """
    a, b = plant_matrices(inertia, period, lag)
    return _response(a, b, k_p, k_d, d_angle, d_rate, period, omega)


def _response(a, b, k_p, k_d, d_angle, d_rate, period, omega):
    z = np.exp(1j * np.atleast_1d(np.asarray(omega, float)) * period)
    n = a.shape[0]
    x = np.linalg.solve(z[:, None, None] * np.eye(n) - a,
                        np.broadcast_to(b[:, None], (z.size, n, 1)))[:, :, 0]
    return k_p * x[:, 0] * z ** -d_angle + k_d * x[:, 1] * z ** -d_rate


@dataclass
class Margins:
    """Stability margins of the sampled joint loop.

    Attributes
    ----------
    spectral_radius : float, closed loop, < 1 stable
    gain_margin : float, factor on (k_p, k_d) at which the loop loses stability (inf: none
        found below Nyquist)
    phase_margin_deg : float [deg] at the gain crossover ``|L| = 1``
    crossover : float, gain crossover frequency [rad/s]
    delay_margin : float, extra pure delay the loop tolerates, phase margin / crossover [s]
    """

    spectral_radius: float
    gain_margin: float
    phase_margin_deg: float
    crossover: float
    delay_margin: float


def margins(k_p, k_d, inertia, period, lag=0.0, d_angle=0, d_rate=None, points=2000):
    """Gain and phase margins of the loop (frequency response on a log grid to Nyquist).

    The gain margin is the upper one: the smallest factor ``g > 1`` with ``1 + g L = 0``,
    read where ``L`` crosses the negative real axis with ``|L| < 1`` (a PD on a double
    integrator has phase -180 deg only at omega -> 0, where ``|L| -> inf``; lowering the gain
    does not destabilise it). The crossing is refined by bisection on ``Im L``.
    """
    d_rate = d_angle if d_rate is None else d_rate
    nyq = math.pi / period
    w = np.geomspace(1e-2, nyq * (1.0 - 1e-9), points)
    a, b = plant_matrices(inertia, period, lag)

    def at(x):
        return _response(a, b, k_p, k_d, d_angle, d_rate, period, x)[0]

    L = _response(a, b, k_p, k_d, d_angle, d_rate, period, w)

    def refine(lo, hi, f):
        flo = f(lo)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            fm = f(mid)
            if (fm > 0) == (flo > 0):
                lo, flo = mid, fm
            else:
                hi = mid
        return 0.5 * (lo + hi)

    gm = math.inf
    im = L.imag
    for i in np.nonzero(np.sign(im[:-1]) != np.sign(im[1:]))[0]:
        wc = refine(w[i], w[i + 1], lambda x: at(x).imag)
        lc = at(wc)
        if lc.real < 0.0 and abs(lc) < 1.0:
            gm = min(gm, 1.0 / abs(lc))
    mag = np.abs(L) - 1.0
    pm, wgc = math.inf, math.nan
    for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        wc = refine(w[i], w[i + 1], lambda x: abs(at(x)) - 1.0)
        ph = math.degrees(math.atan2(at(wc).imag, at(wc).real))   # (-180, 180]
        p = 180.0 + ph if ph <= 0.0 else ph - 180.0
        if p < pm:
            pm, wgc = p, wc
    dm = math.radians(pm) / wgc if math.isfinite(pm) and pm > 0.0 else 0.0
    rho = spectral_radius(k_p, k_d, inertia, period, lag, d_angle, d_rate)
    return Margins(rho, gm, pm, wgc, dm)


@dataclass
class Envelope:
    """Delays and lags the joint gains must hold over.

    Attributes
    ----------
    inertia : float, J_iyy [kg m^2]
    period : float, control period [s]
    max_delay : float, largest joint angle/rate delay [s] (0 .. max_delay, whole periods)
    max_lag : float, largest rotor time constant [s]
    lag_points : int, lags checked in [0, max_lag]
    """

    inertia: float
    period: float
    max_delay: float
    max_lag: float
    lag_points: int = 6

    def corners(self):
        """(delay steps, lag [s]) pairs: every whole-period delay times the lag grid."""
        dmax = delay_steps(self.max_delay, self.period)
        lags = np.linspace(0.0, self.max_lag, self.lag_points) if self.max_lag > 0 else [0.0]
        return [(d, float(lag)) for d in range(dmax + 1) for lag in lags]


def worst_margins(k_p, k_d, env):
    """Worst margins over ``env.corners()``, as a :class:`Margins`.

    Smallest gain, phase and delay margins, largest spectral radius, highest crossover.
    """
    ms = [margins(k_p, k_d, env.inertia, env.period, lag, d, d) for d, lag in env.corners()]
    return Margins(max(m.spectral_radius for m in ms), min(m.gain_margin for m in ms),
                   min(m.phase_margin_deg for m in ms), max(m.crossover for m in ms),
                   min(m.delay_margin for m in ms))


def design_gains(env, min_gain_margin=2.0, min_phase_margin_deg=45.0, damping=1.0,
                 bandwidths=None):
    """Fastest joint PD meeting the margins over the envelope.

    The gains are parametrised by a closed-loop bandwidth ``w_n`` [rad/s] and a damping ratio
    of the continuous, delay-free loop: ``k_p = J w_n^2``, ``k_d = 2 zeta J w_n``. The largest
    ``w_n`` on the grid ``bandwidths`` whose worst-case margins over ``env`` meet both limits
    is returned.

    Returns
    -------
    (k_p [N m/rad], k_d [N m s/rad], w_n [rad/s], Margins)

    Raises
    ------
    ValueError
        When no bandwidth on the grid meets the margins.
    """
    if bandwidths is None:
        bandwidths = np.arange(1.0, 40.0, 0.25)
    best = None
    for wn in bandwidths:
        k_p = env.inertia * wn * wn
        k_d = 2.0 * damping * env.inertia * wn
        m = worst_margins(k_p, k_d, env)
        if (m.spectral_radius < 1.0 and m.gain_margin >= min_gain_margin
                and m.phase_margin_deg >= min_phase_margin_deg):
            best = (k_p, k_d, float(wn), m)
    if best is None:
        raise ValueError('no joint gains meet the margins over the envelope')
    return best
