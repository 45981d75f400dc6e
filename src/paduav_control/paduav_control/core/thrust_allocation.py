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
   (exact, ``A A^T = 2 I``), evaluated at the commanded ``beta_d`` or at the joint angles the
   caller passes, and with ``torque_limits`` roll before yaw within the subplane torque limits
   (:func:`paduav_control.core.torque_split.split_torque`; both beyond the paper).
5. Saturation: ``T_i > T_max`` is scaled down to ``T_max`` keeping ``beta_i,d``; reported in
   ``saturated`` / ``saturated_each`` / ``thrust_unclipped``, never silent.

``beta_dot_d`` is a first-order filtered derivative of the unwrapped ``beta_d`` (time constant
``beta_dot_filter_tau``; 0 on the first call).
"""

from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np

from .errors import finite_float, finite_floats, InvalidInput
from .filters import lowpass_derivative
from .so3 import wrap_pi
from .torque_split import split_torque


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
    torque_scale : (mu, lambda), roll and yaw scales of the torque split [-] (1, 1: the
        demanded body torque within the subplane limits; core.torque_split)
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
    torque_scale: tuple = (1.0, 1.0)

    @property
    def torque_limited(self):
        """True when the torque split scaled the roll or yaw demand down (core.torque_split)."""
        return torque_scaled(self.torque_scale)

    @classmethod
    def from_split(cls, split):
        """The arrays of a :class:`ThrustSplit` (same values)."""
        sat = (bool(split.saturated[0]), bool(split.saturated[1]))
        return cls(thrust=np.array(split.thrust), beta_d=np.array(split.beta_d),
                   beta_dot_d=np.array(split.beta_dot_d), tau_x=np.array(split.tau_x),
                   tau_z=np.array(split.tau_z), saturated=sat[0] or sat[1], saturated_each=sat,
                   thrust_unclipped=np.array(split.thrust_unclipped), T_x=np.array(split.T_x),
                   T_z=np.array(split.T_z), torque_scale=tuple(split.torque_scale))


class ThrustSplit(NamedTuple):
    """Result of :meth:`ThrustAllocator.allocate` on floats: each field (subplane 1, 2).

    Attributes
    ----------
    thrust : T_i within [0, T_max] [N]
    beta_d : desired joint angles [rad], unwrapped
    beta_dot_d : desired joint rates [rad/s] (filtered derivative)
    tau_x, tau_z : subplane torques tau_ix, tau_iz [N m, subplane FLU]
    saturated : bool, T_i clipped to T_max
    thrust_unclipped : T_i before clipping [N]
    T_x, T_z : components T_ix, T_iz [N, body] before clipping
    torque_scale : (mu, lambda), roll and yaw scales of the torque split [-]
    """

    thrust: tuple
    beta_d: tuple
    beta_dot_d: tuple
    tau_x: tuple
    tau_z: tuple
    saturated: tuple
    thrust_unclipped: tuple
    T_x: tuple
    T_z: tuple
    torque_scale: tuple

    @property
    def torque_limited(self):
        """True when the torque split scaled the roll or yaw demand down (core.torque_split)."""
        return torque_scaled(self.torque_scale)


def torque_scaled(torque_scale):
    """True when either scale (mu, lambda) of the torque split is below 1 [-]."""
    return torque_scale[0] < 1.0 or torque_scale[1] < 1.0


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
    """``J(t) = e_1^2 + e_2^2 + w (t - F/2)^2`` (eqs. 61-62 plus the regulariser), e_1, e_2.

    For ``T_1x = t``, ``T_2x = F - t`` (``a, b = T_1z, T_2z``): ``e_i = beta_i(t) -
    beta_i,prev`` wrapped to [-pi, pi), ``beta_1 = atan2(t, T_1z)``, ``beta_2 = atan2(F - t,
    T_2z)`` (eq. 60).
    """
    e1 = wrap_pi(math.atan2(t, a) - p1)
    e2 = wrap_pi(math.atan2(F - t, b) - p2)
    h = t - 0.5 * F
    return e1 * e1 + e2 * e2 + w * h * h, e1, e2


def _slope(t, e1, e2, F, a, b, reg):
    """``J'(t)/2`` and ``J''(t)/2`` from the angle errors ``e1``, ``e2`` at t (smooth case).

    ``d beta_1/dt = T_1z / (t^2 + T_1z^2)``, ``d beta_2/dt = -T_2z / ((F - t)^2 + T_2z^2)``.
    """
    s = F - t
    r1 = t * t + a * a + 1e-18     # [N^2]; guards T_i = 0 exactly
    r2 = s * s + b * b + 1e-18
    g = e1 * a / r1 - e2 * b / r2 + reg * (t - 0.5 * F)
    h = a * (a - 2.0 * e1 * t) / (r1 * r1) + b * (b - 2.0 * e2 * s) / (r2 * r2) + reg
    return g, h


def _newton_bracket(lo, hi, t, g, h, F, a, b, p1, p2, reg):
    """Safeguarded Newton on J' in [lo, hi]; keeps J'(lo) < 0 < J'(hi) (a local minimum).

    ``g, h`` are :func:`_slope` at the start ``t`` (the caller has the angle errors there).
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
        _, e1, e2 = _cost(t, F, a, b, p1, p2, reg)
        g, h = _slope(t, e1, e2, F, a, b, reg)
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


def _first(x):
    return x[0]


def _term_minimiser(T_z, beta_prev):
    """``T_z tan(beta_prev)``, the T_x at which the subplane keeps its previous angle, or None.

    None when it does not exist (``T_z cos(beta_prev) <= 0``: the subplane would have to cross
    +-pi/2) or when ``|T_z|`` is below 1e-9 N (beta barely depends on T_x there).
    """
    c, s = math.cos(beta_prev), math.sin(beta_prev)
    return T_z * s / c if T_z * c > 0.0 and abs(T_z) > 1e-9 else None


def _min_dbeta(F, a, b, p1, p2, reg):
    """:func:`min_dbeta_split` returning (t, iterations, e1, e2).

    ``e1``, ``e2`` are the angle errors of :func:`_cost` at t, so the caller's new
    ``beta_i = beta_i,prev + e_i`` needs no further atan2.
    """
    args = (F, a, b, p1, p2, reg)
    t1 = _term_minimiser(a, p1)                 # T_1x at which beta_1 stays
    k2 = _term_minimiser(b, p2)
    t2 = None if k2 is None else F - k2         # T_1x at which beta_2 stays
    if t1 is not None and t2 is not None:
        cands = sorted((t1, t2, 0.5 * F))
        costs = [_cost(x, *args) + (x,) for x in cands]     # (J, e1, e2, t)
        jc, e1, e2, c = min(costs, key=_first)              # the first of the smallest
        g, h = _slope(c, e1, e2, F, a, b, reg)
        lo, hi = cands[0], cands[2]
        if g >= 0.0 and c > lo:                             # downhill to the left
            t, it = _newton_bracket(lo, c, c, g, h, *args)
        elif g <= 0.0 and c < hi:                          # downhill to the right
            t, it = _newton_bracket(c, hi, c, g, h, *args)
        else:
            return c, 0, e1, e2
        jt, f1, f2 = _cost(t, *args)
        if jt <= jc:
            return t, it, f1, f2
        # J is not unimodal here: search each interval between the candidates as well
        for i in (0, 1):
            lo, hi = cands[i], cands[i + 1]
            if hi - lo <= 1e-12 * (1.0 + abs(lo)):
                continue
            x = lo if costs[i][0] <= costs[i + 1][0] else hi
            _, u1, u2 = _cost(x, *args)
            g, h = _slope(x, u1, u2, F, a, b, reg)
            x, n = _newton_bracket(lo, hi, x, g, h, *args)
            it += n
            jx, u1, u2 = _cost(x, *args)
            if jx < jc:
                c, jc, e1, e2 = x, jx, u1, u2
        return c, it, e1, e2
    # a subplane cannot reach its previous angle (T_iz ~ 0 or beyond +-pi/2, e.g. the
    # vertical configuration): that term is monotone towards +-inf, the regulariser bounds
    # the minimiser to |t - c| <= sqrt(J(c) / reg); search downhill from the best candidate
    c = 0.5 * F
    jc, e1, e2 = _cost(c, *args)
    for x in (t1, t2):
        if x is not None:
            jx, u1, u2 = _cost(x, *args)
            if jx < jc:
                c, jc, e1, e2 = x, jx, u1, u2
    r = math.sqrt(jc / reg) + 1e-9
    g, h = _slope(c, e1, e2, F, a, b, reg)
    if g > 0.0:
        t, it = _newton_bracket(c - r, c, c, g, h, *args)
    elif g < 0.0:
        t, it = _newton_bracket(c, c + r, c, g, h, *args)
    else:
        return c, 0, e1, e2
    jt, f1, f2 = _cost(t, *args)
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
    torque_limits : (L_x, L_z) or None, subplane roll and yaw torque limits [N m] within which
        eq. 63 keeps roll before yaw (``control.torque_priority``); None: eq. 63 as in the
        paper, clipped by the caller
    """

    def __init__(self, arm_length, thrust_max, method='min_dbeta', beta_dot_filter_tau=0.02,
                 thrust_eps=1e-6, reg_weight=1e-2, torque_limits=None):
        if method not in ('min_dbeta', 'equal_split'):
            raise ValueError(f"method must be 'min_dbeta' or 'equal_split', got {method!r}")
        self.arm_length = float(arm_length)
        if not self.arm_length > 0.0:
            raise ValueError('arm_length must be > 0')
        self.method = method
        self.thrust_max = self.beta_dot_filter_tau = self.thrust_eps = self.reg_weight = None
        self.set_limits(thrust_max, beta_dot_filter_tau, thrust_eps, reg_weight)
        self.torque_limits = None
        self.set_torque_limits(torque_limits)

    def set_torque_limits(self, limits):
        """``(L_x, L_z)`` [N m], both > 0 and finite, or None (module docstring, step 4)."""
        if limits is None:
            self.torque_limits = None
            return
        lx, lz = (float(x) for x in limits)
        if not (0.0 < lx < float('inf') and 0.0 < lz < float('inf')):
            raise ValueError(f'torque limits must be > 0 and finite, got {limits!r}')
        self.torque_limits = (lx, lz)

    def set_limits(self, thrust_max=None, beta_dot_filter_tau=None, thrust_eps=None,
                   reg_weight=None):
        """Set any of T_max, the beta_dot_d filter, the hold threshold and the regulariser.

        ``thrust_max`` [N] > 0, ``beta_dot_filter_tau`` [s] >= 0, ``thrust_eps`` [N] >= 0,
        ``reg_weight`` (rho) > 0 (it bounds the split where a subplane is vertical); an
        out-of-range value raises ValueError and changes nothing.
        """
        new = dict(thrust_max=self.thrust_max, beta_dot_filter_tau=self.beta_dot_filter_tau,
                   thrust_eps=self.thrust_eps, reg_weight=self.reg_weight)
        for name, value in (('thrust_max', thrust_max),
                            ('beta_dot_filter_tau', beta_dot_filter_tau),
                            ('thrust_eps', thrust_eps), ('reg_weight', reg_weight)):
            if value is not None:
                new[name] = float(value)
        for name in ('thrust_max', 'reg_weight'):
            if not 0.0 < new[name] < float('inf'):
                raise ValueError(f'{name} must be > 0 and finite')
        for name in ('beta_dot_filter_tau', 'thrust_eps'):
            if not 0.0 <= new[name] < float('inf'):
                raise ValueError(f'{name} must be >= 0 and finite')
        self.thrust_max, self.beta_dot_filter_tau = new['thrust_max'], new['beta_dot_filter_tau']
        self.thrust_eps, self.reg_weight = new['thrust_eps'], new['reg_weight']
        self._reg = self.reg_weight / (self.thrust_max * self.thrust_max)   # rho / T_max^2

    def initial_memory(self, beta=(0.0, 0.0)):
        """Memory before the first call; ``beta`` (2,) [rad] seeds the continuity (measured)."""
        return ThrustMemory(beta=(float(beta[0]), float(beta[1])))

    def allocate(self, fx, fz, tau_b, memory, dt, joint_angles=None):
        """Algorithm 1 on floats: (F_b,x, F_b,z) [N], tau_b 3-tuple [N m] -> (ThrustSplit, memory).

        ``joint_angles`` (2-tuple [rad]) are the angles eq. 63 maps the torque at (None: the
        new beta_d, the paper). No input checks (:meth:`update` and ``PaduavController.update``
        check).
        """
        tbx, tby, tbz = tau_b
        d = self.arm_length
        a = (d * fz - tby) / (2.0 * d)                  # T_1z (eq. 58)
        b = (d * fz + tby) / (2.0 * d)                  # T_2z
        p1, p2 = memory.beta
        if self.method == 'equal_split':                # eq. 59
            t, it = 0.5 * fx, 0
            _, e1, e2 = _cost(t, fx, a, b, p1, p2, self._reg)
        else:                                           # eqs. 61-62
            t, it, e1, e2 = _min_dbeta(fx, a, b, p1, p2, self._reg)
        T_x = (t, fx - t)
        T_z = (a, b)
        T = (math.hypot(T_x[0], a), math.hypot(T_x[1], b))     # eq. 57
        eps, tmax = self.thrust_eps, self.thrust_max
        beta = (p1 + e1 if T[0] > eps else p1, p2 + e2 if T[1] > eps else p2)
        if memory.initialized and dt > 0.0:
            beta_dot = lowpass_derivative(memory.beta_dot, (beta[0] - p1, beta[1] - p2), dt,
                                          self.beta_dot_filter_tau)
        elif memory.initialized:
            beta_dot = memory.beta_dot
        else:
            beta_dot = (0.0, 0.0)
        # eq. 63: (tau_ix, tau_iz) = A^+ (tau_b,x, tau_b,z), A^+ = A^T / 2, at beta_d (or the
        # angles given), roll before yaw within the torque limits (core.torque_split)
        tau_x, tau_z, scale = split_torque(tbx, tbz, beta if joint_angles is None
                                           else joint_angles, self.torque_limits)
        # ThrustSplit(thrust, beta_d, beta_dot_d, tau_x, tau_z, saturated, thrust_unclipped,
        # T_x, T_z, torque_scale)
        split = ThrustSplit((min(T[0], tmax), min(T[1], tmax)), beta, beta_dot, tau_x, tau_z,
                            (T[0] > tmax, T[1] > tmax), T, T_x, T_z, scale)
        return split, ThrustMemory(beta, beta_dot, True, it)

    def update(self, force_body, tau_b, memory, dt, joint_angles=None):
        """Allocate a body wrench (Algorithm 1).

        Parameters
        ----------
        force_body : (3,) desired F_b = (F_b,x, ., F_b,z) [N, body] (the y entry is ignored:
            the PADUAV cannot produce it)
        tau_b : (3,) desired body torque [N m, body]
        memory : ThrustMemory or None (``initial_memory(beta_measured)`` at start)
        dt : float, time since the previous call [s]
        joint_angles : (2,) or None, the joint angles [rad] eq. 63 maps the torque at (None:
            beta_d; ``control.torque_at_measured_joints`` passes the measured ones)

        Returns
        -------
        (ThrustAllocation, ThrustMemory)

        Raises
        ------
        InvalidInput
            On a NaN/Inf input.
        """
        fb = finite_floats('force_body', force_body, 3)
        tb = finite_floats('tau_b', tau_b, 3)
        dt = finite_float('dt', dt)
        if memory is None:
            memory = self.initial_memory()
        elif not isinstance(memory, ThrustMemory):
            raise InvalidInput('thrust allocation memory must be a ThrustMemory')
        if joint_angles is not None:
            joint_angles = finite_floats('joint_angles', joint_angles, 2)
        split, mem = self.allocate(fb[0], fb[2], tb, memory, dt, joint_angles)
        return ThrustAllocation.from_split(split), mem
