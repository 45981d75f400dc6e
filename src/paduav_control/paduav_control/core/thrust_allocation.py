"""Singularity-free thrust allocation for two subplanes, Algorithm 1 (eqs. 56-63).

Inputs: desired body force ``(F_b,x, 0, F_b,z)`` and torque ``tau_b`` [body FLU]. Re-derived
from the forward map of eq. 45 (``core.actuation.body_wrench``; docs/conventions.md):

1. eq. 58: ``T_1z = (d F_b,z - tau_b,y) / (2 d)``, ``T_2z = (d F_b,z + tau_b,y) / (2 d)``
   (from ``T_1z + T_2z = F_b,z`` and ``d (T_2z - T_1z) = tau_b,y``).
2. eqs. 61-62: ``T_1x = t``, ``T_2x = F_b,x - t`` with ``t`` minimising
   ``J(t) = sum_i (beta_i(t) - beta_i,prev)^2 + rho ((t - F_b,x/2) / T_max)^2`` where
   ``beta_i = atan2(T_ix, T_iz)`` unwrapped to the branch nearest ``beta_i,prev`` (eq. 60's
   quadrant rule made continuous). The small Tikhonov term (``rho = reg_weight``, default
   1e-2) is an addition: where ``T_iz -> 0`` (the vertical configuration) ``beta_i`` barely
   depends on ``t`` and the pure objective lets ``T_1x`` run off to +-infinity (unbounded
   thrusts); the term keeps the split near the equal split of eq. 59 there and changes the
   regular solution by a negligible amount (its curvature is ~1e-5 of the angle term's).
   Solver: a scalar problem. Each term is non-increasing towards its own minimiser
   (``t1* = T_1z tan(beta_1,prev)`` when ``T_1z cos(beta_1,prev) > 0``, likewise ``t2*``, and
   ``F_b,x / 2``), so the minimiser lies in their hull, where J is smooth; Newton on J' with
   bisection safeguarding (typically 1-5 iterations). When a ``t_i*`` does not exist (the
   subplane cannot reach its previous angle: ``T_iz ~ 0``, the vertical configuration, or a
   crossing of +-pi/2) that term is monotone and the regulariser bounds the minimiser to
   ``|t - c| <= sqrt(J(c) / rho')``; the same Newton search runs downhill from the best
   candidate ``c`` in that bracket. The result is never worse than the best candidate.
   SciPy ``minimize_scalar`` costs ~100 us per call, too slow for the 50 us control step.
3. eq. 57: ``T_i = hypot(T_ix, T_iz)``; when ``T_i < thrust_eps`` the previous angle is held.
4. eq. 63: ``(tau_1x, tau_2x, tau_1z, tau_2z) = A^+ (tau_b,x, tau_b,z)``, ``A^+ = A^T / 2``
   (exact, ``A A^T = 2 I``), evaluated at the commanded ``beta_d``.
5. Saturation: ``T_i > T_max`` is scaled down to ``T_max`` keeping ``beta_i,d``; reported in
   ``saturated`` / ``saturated_each`` / ``thrust_unclipped``, never silent.

``beta_dot_d`` is a first-order filtered derivative of the unwrapped ``beta_d`` (time constant
``beta_dot_filter_tau``; 0 on the first call).
"""

from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np

from .errors import check_finite, InvalidInput

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def _z2():
    return field(default_factory=lambda: np.zeros(2))


@dataclass
class ThrustAllocation:
    """Result of Algorithm 1.

    Attributes
    ----------
    thrust : (2,) T_1, T_2 [N], within [0, T_max]
    beta_d : (2,) desired joint angles [rad], unwrapped (continuous against the previous)
    beta_dot_d : (2,) desired joint rates [rad/s] (filtered derivative)
    tau_x, tau_z : (2,) subplane torques tau_ix, tau_iz [N m, subplane FLU]
    saturated : bool, any thrust clipped to T_max
    saturated_each : (2,) bool
    thrust_unclipped : (2,) thrust before clipping [N]
    T_x, T_z : (2,) components T_ix, T_iz [N, body] before clipping
    """

    thrust: np.ndarray = _z2()
    beta_d: np.ndarray = _z2()
    beta_dot_d: np.ndarray = _z2()
    tau_x: np.ndarray = _z2()
    tau_z: np.ndarray = _z2()
    saturated: bool = False
    saturated_each: tuple = (False, False)
    thrust_unclipped: np.ndarray = _z2()
    T_x: np.ndarray = _z2()
    T_z: np.ndarray = _z2()


class ThrustMemory(NamedTuple):
    """Previous joint-angle commands of the allocation.

    Attributes
    ----------
    beta : (2,) tuple, previous beta_d [rad] (unwrapped)
    beta_dot : (2,) tuple, previous filtered beta_dot_d [rad/s]
    initialized : False until the first update (beta_dot_d = 0 then)
    iterations : solver iterations of the last update (diagnostics)
    """

    beta: tuple = (0.0, 0.0)
    beta_dot: tuple = (0.0, 0.0)
    initialized: bool = False
    iterations: int = 0


def _cost(t, F, a, b, p1, p2, w):
    """J(t) and the angle errors (wrapped to [-pi, pi))."""
    e1 = (math.atan2(t, a) - p1 + _PI) % _TWO_PI - _PI
    e2 = (math.atan2(F - t, b) - p2 + _PI) % _TWO_PI - _PI
    h = t - 0.5 * F
    return e1 * e1 + e2 * e2 + w * h * h, e1, e2


def _grad(t, F, a, b, p1, p2, reg, half):
    """J'(t)/2 and J''(t)/2 of the regular (smooth) case."""
    s = F - t
    e1 = (math.atan2(t, a) - p1 + _PI) % _TWO_PI - _PI
    e2 = (math.atan2(s, b) - p2 + _PI) % _TWO_PI - _PI
    return _grad_e(t, s, e1, e2, a, b, reg, half)


def _grad_e(t, s, e1, e2, a, b, reg, half):
    """:func:`_grad` from the angle errors ``e1``, ``e2`` of ``_cost`` at t (s = F - t)."""
    r1 = t * t + a * a + 1e-18     # [N^2]; guards T_i = 0 exactly
    r2 = s * s + b * b + 1e-18
    g = e1 * a / r1 - e2 * b / r2 + reg * (t - half)
    h = a * (a - 2.0 * e1 * t) / (r1 * r1) + b * (b - 2.0 * e2 * s) / (r2 * r2) + reg
    return g, h


def _newton_bracket(lo, hi, t, g, h, F, a, b, p1, p2, reg, half):
    """Safeguarded Newton on J' in [lo, hi]; keeps J'(lo) < 0 < J'(hi) (a local minimum).

    ``g, h`` are :func:`_grad` at the start ``t`` (the caller has the angle errors there).
    Returns (t, iterations), one iteration per evaluation of J' (the start's included).
    """
    it = 0
    for it in range(1, 60):
        if g > 0.0 or (g == 0.0 and h <= 0.0):    # a stationary maximum counts as 'right'
            hi = t
        elif g < 0.0:
            lo = t
        else:
            break
        tol = 1e-10 * (1.0 + abs(t))
        if h > 0.0:
            tn = t - g / h
            # converged: a Newton step below the tolerance ends the search even when it does
            # not move t (g / h below one ulp of t, t then being a bracket end); bisecting
            # from there would only shrink the bracket onto the same root (up to ~35 steps)
            if abs(tn - t) <= tol and lo <= tn <= hi:
                t = tn
                break
            if not lo < tn < hi:
                tn = 0.5 * (lo + hi)
        else:
            tn = 0.5 * (lo + hi)
        if abs(tn - t) <= tol or hi - lo <= tol:
            t = tn
            break
        t = tn
        # _grad(t, ...) inlined (hot path)
        s = F - t
        e1 = (math.atan2(t, a) - p1 + _PI) % _TWO_PI - _PI
        e2 = (math.atan2(s, b) - p2 + _PI) % _TWO_PI - _PI
        r1 = t * t + a * a + 1e-18
        r2 = s * s + b * b + 1e-18
        g = e1 * a / r1 - e2 * b / r2 + reg * (t - half)
        h = a * (a - 2.0 * e1 * t) / (r1 * r1) + b * (b - 2.0 * e2 * s) / (r2 * r2) + reg
    return t, it


def min_dbeta_split(F, a, b, p1, p2, reg):
    """Minimise J(t) (module docstring) for T_1x = t; returns (t, iterations).

    Parameters
    ----------
    F : float, F_b,x [N]
    a, b : float, T_1z, T_2z [N]
    p1, p2 : float, previous beta_1, beta_2 [rad]
    reg : float, rho / T_max^2 [1/N^2]

    Notes
    -----
    Regular case (both term minimisers exist): J is smooth; start from the best of the three
    term minimisers ``c`` and search downhill between ``c`` and the hull end (J' has the right
    signs at the hull ends). J need not be unimodal: if that local minimum is worse than the
    best candidate, each interval between candidates is searched too. The result is never
    worse than any of the three candidates (hence than eq. 59's equal split) and is a local
    minimum unless a candidate itself is returned; not always the global minimum.
    """
    return _min_dbeta(F, a, b, p1, p2, reg)[:2]


def _min_dbeta(F, a, b, p1, p2, reg):
    """:func:`min_dbeta_split` returning (t, iterations, e1, e2).

    ``e1``, ``e2`` are the angle errors of :func:`_cost` at t, so the caller's new
    ``beta_i = beta_i,prev + e_i`` needs no further atan2. Every cost, derivative and angle
    error is evaluated once per point: the candidates' and the result's costs inline, the
    derivatives at the start of the search from the start's angle errors (the arithmetic of
    ``_cost`` / ``_grad``, in the same order, so the same floats).
    """
    half = 0.5 * F
    tiny = 1e-9   # [N]: below, beta_i barely depends on t (treated by the fallback)
    atan2 = math.atan2
    c1, c2 = math.cos(p1), math.sin(p1)
    t1 = a * c2 / c1 if a * c1 > 0.0 and abs(a) > tiny else None
    c1, c2 = math.cos(p2), math.sin(p2)
    t2 = F - b * c2 / c1 if b * c1 > 0.0 and abs(b) > tiny else None
    if t1 is not None and t2 is not None:
        # sorted((t1, t2, half)) as a stable three-element sort
        x0, x1, x2 = t1, t2, half
        if x0 > x1:
            x0, x1 = x1, x0
        if x1 > x2:
            x1, x2 = x2, x1
            if x0 > x1:
                x0, x1 = x1, x0
        # _cost at the three candidates, inlined
        u1 = (atan2(x0, a) - p1 + _PI) % _TWO_PI - _PI
        u2 = (atan2(F - x0, b) - p2 + _PI) % _TWO_PI - _PI
        w = x0 - half
        j0 = u1 * u1 + u2 * u2 + reg * w * w
        v1 = (atan2(x1, a) - p1 + _PI) % _TWO_PI - _PI
        v2 = (atan2(F - x1, b) - p2 + _PI) % _TWO_PI - _PI
        w = x1 - half
        j1 = v1 * v1 + v2 * v2 + reg * w * w
        e1 = (atan2(x2, a) - p1 + _PI) % _TWO_PI - _PI
        e2 = (atan2(F - x2, b) - p2 + _PI) % _TWO_PI - _PI
        w = x2 - half
        j2 = e1 * e1 + e2 * e2 + reg * w * w
        # the first of the smallest (js.index(min(js)))
        if j0 <= j1 and j0 <= j2:
            c, jc, e1, e2 = x0, j0, u1, u2
        elif j1 <= j2:
            c, jc, e1, e2 = x1, j1, v1, v2
        else:
            c, jc = x2, j2
        g, h = _grad_e(c, F - c, e1, e2, a, b, reg, half)
        if g > 0.0 and c > x0:
            t, it = _newton_bracket(x0, c, c, g, h, F, a, b, p1, p2, reg, half)
        elif g < 0.0 and c < x2:
            t, it = _newton_bracket(c, x2, c, g, h, F, a, b, p1, p2, reg, half)
        elif g == 0.0 and c > x0:     # possibly a stationary maximum: try downhill left
            t, it = _newton_bracket(x0, c, c, g, h, F, a, b, p1, p2, reg, half)
        elif g == 0.0 and c < x2:
            t, it = _newton_bracket(c, x2, c, g, h, F, a, b, p1, p2, reg, half)
        else:
            return c, 0, e1, e2
        # _cost(t, ...) inlined
        f1 = (atan2(t, a) - p1 + _PI) % _TWO_PI - _PI
        f2 = (atan2(F - t, b) - p2 + _PI) % _TWO_PI - _PI
        w = t - half
        if f1 * f1 + f2 * f2 + reg * w * w > jc:
            # J is not unimodal here: search each interval between the candidates as well
            cands, js = (x0, x1, x2), (j0, j1, j2)
            for i in (0, 1):
                lo, hi = cands[i], cands[i + 1]
                if hi - lo <= 1e-12 * (1.0 + abs(lo)):
                    continue
                x = lo if js[i] <= js[i + 1] else hi
                g, h = _grad(x, F, a, b, p1, p2, reg, half)
                x, n = _newton_bracket(lo, hi, x, g, h, F, a, b, p1, p2, reg, half)
                it += n
                jx, u1, u2 = _cost(x, F, a, b, p1, p2, reg)
                if jx < jc:
                    c, jc, e1, e2 = x, jx, u1, u2
            return c, it, e1, e2
        return t, it, f1, f2
    # a subplane cannot reach its previous angle (T_iz ~ 0 or beyond +-pi/2, e.g. the
    # vertical configuration): that term is monotone towards +-inf, the regulariser bounds
    # the minimiser to |t - c| <= sqrt(J(c) / reg); search downhill from the best candidate
    c = half
    jc, e1, e2 = _cost(half, F, a, b, p1, p2, reg)
    for x in (t1, t2):
        if x is not None:
            jx, u1, u2 = _cost(x, F, a, b, p1, p2, reg)
            if jx < jc:
                c, jc, e1, e2 = x, jx, u1, u2
    r = math.sqrt(jc / reg) + 1e-9
    g, h = _grad_e(c, F - c, e1, e2, a, b, reg, half)
    if g > 0.0:
        t, it = _newton_bracket(c - r, c, c, g, h, F, a, b, p1, p2, reg, half)
    elif g < 0.0:
        t, it = _newton_bracket(c, c + r, c, g, h, F, a, b, p1, p2, reg, half)
    else:
        return c, 0, e1, e2
    jt, f1, f2 = _cost(t, F, a, b, p1, p2, reg)
    if jt > jc:
        return c, it, e1, e2
    return t, it, f1, f2


class ThrustAllocator:
    """Algorithm 1: body force/torque -> thrusts, joint angles and subplane torques.

    Parameters
    ----------
    arm_length : float, d = p_ix [m]
    thrust_max : float, T_max per subplane [N]
    method : 'min_dbeta' (eqs. 61-62, default) or 'equal_split' (eq. 59)
    beta_dot_filter_tau : float, low-pass time constant of beta_dot_d [s] (0 = raw difference)
    thrust_eps : float, thrust below which the previous angle is held [N]
    reg_weight : float, rho of the regularising term (module docstring)
    """

    def __init__(self, arm_length, thrust_max, method='min_dbeta', beta_dot_filter_tau=0.02,
                 thrust_eps=1e-6, reg_weight=1e-2):
        if method not in ('min_dbeta', 'equal_split'):
            raise ValueError(f"method must be 'min_dbeta' or 'equal_split', got {method!r}")
        self.arm_length = float(arm_length)
        self.thrust_max = float(thrust_max)
        if not (self.arm_length > 0.0 and self.thrust_max > 0.0):
            raise ValueError('arm_length and thrust_max must be > 0')
        self.method = method
        self.beta_dot_filter_tau = float(beta_dot_filter_tau)
        self.thrust_eps = float(thrust_eps)
        self.reg_weight = float(reg_weight)
        self._reg = self.reg_weight / (self.thrust_max * self.thrust_max)

    def initial_memory(self, beta=(0.0, 0.0)):
        """Memory before the first call; ``beta`` (2,) [rad] seeds the continuity (measured)."""
        return ThrustMemory(beta=(float(beta[0]), float(beta[1])))

    def update_fast(self, fx, fz, tbx, tby, tbz, memory, dt):
        """Hot-path form on floats; returns (tuple of results, memory).

        Result tuple: (T1, T2, beta1, beta2, bdot1, bdot2, tau1x, tau2x, tau1z, tau2z,
        sat1, sat2, T1_unclipped, T2_unclipped, T1x, T2x, T1z, T2z).
        """
        d = self.arm_length
        a = (d * fz - tby) / (2.0 * d)
        b = (d * fz + tby) / (2.0 * d)
        p1, p2 = memory.beta
        if self.method == 'equal_split':
            t, it = 0.5 * fx, 0
            t1x, t2x = t, fx - t
            e1 = (math.atan2(t1x, a) - p1 + _PI) % _TWO_PI - _PI
            e2 = (math.atan2(t2x, b) - p2 + _PI) % _TWO_PI - _PI
        else:
            # e_i: the wrapped angle errors at t, as below for the equal split
            t, it, e1, e2 = _min_dbeta(fx, a, b, p1, p2, self._reg)
            t1x, t2x = t, fx - t
        T1 = math.hypot(t1x, a)
        T2 = math.hypot(t2x, b)
        eps = self.thrust_eps
        b1 = p1 + e1 if T1 > eps else p1
        b2 = p2 + e2 if T2 > eps else p2
        tmax = self.thrust_max
        sat1, sat2 = T1 > tmax, T2 > tmax
        T1c = tmax if sat1 else T1
        T2c = tmax if sat2 else T2
        if memory.initialized and dt > 0.0:
            al = dt / (self.beta_dot_filter_tau + dt)
            bd1 = memory.beta_dot[0] + al * ((b1 - p1) / dt - memory.beta_dot[0])
            bd2 = memory.beta_dot[1] + al * ((b2 - p2) / dt - memory.beta_dot[1])
        elif memory.initialized:
            bd1, bd2 = memory.beta_dot
        else:
            bd1 = bd2 = 0.0
        c1, s1 = math.cos(b1), math.sin(b1)
        c2, s2 = math.cos(b2), math.sin(b2)
        res = (T1c, T2c, b1, b2, bd1, bd2,
               0.5 * (c1 * tbx - s1 * tbz), 0.5 * (c2 * tbx - s2 * tbz),
               0.5 * (s1 * tbx + c1 * tbz), 0.5 * (s2 * tbx + c2 * tbz),
               sat1, sat2, T1, T2, t1x, t2x, a, b)
        # _make: the fields in order, without the keyword-argument __new__ (hot path)
        return res, ThrustMemory._make(((b1, b2), (bd1, bd2), True, it))

    def update(self, force_body, tau_b, memory, dt):
        """Allocate a body wrench (Algorithm 1).

        Parameters
        ----------
        force_body : (3,) desired F_b = (F_b,x, ., F_b,z) [N, body] (the y entry is ignored:
            the PADUAV cannot produce it)
        tau_b : (3,) desired body torque [N m, body]
        memory : ThrustMemory or None (``initial_memory(beta_measured)`` at start)
        dt : float, time since the previous call [s]

        Returns
        -------
        (ThrustAllocation, ThrustMemory)

        Raises
        ------
        InvalidInput
            On a NaN/Inf input.
        """
        vals = [float(force_body[0]), float(force_body[2]), float(tau_b[0]), float(tau_b[1]),
                float(tau_b[2]), float(dt)]
        check_finite('thrust allocation inputs', vals)
        if memory is None:
            memory = self.initial_memory()
        elif not isinstance(memory, ThrustMemory):
            raise InvalidInput('thrust allocation memory must be a ThrustMemory')
        r, mem = self.update_fast(*vals[:5], memory, vals[5])
        out = ThrustAllocation(
            thrust=np.array(r[0:2]), beta_d=np.array(r[2:4]), beta_dot_d=np.array(r[4:6]),
            tau_x=np.array(r[6:8]), tau_z=np.array(r[8:10]), saturated=bool(r[10] or r[11]),
            saturated_each=(bool(r[10]), bool(r[11])), thrust_unclipped=np.array(r[12:14]),
            T_x=np.array(r[14:16]), T_z=np.array(r[16:18]))
        return out, mem
