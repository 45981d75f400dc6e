"""Position-control allocation: desired force -> desired attitude R_0,d and body force F0.

Singularity-free allocation (proof of Theorem 1, eqs. 5-18, and Section 3.4, eqs. 31-35),
re-derived (docs/conventions.md, "Position-control allocation"):

1. ``F_nograv = F_ext,d + m_L g e3`` (world) is the force the rotors must produce.
2. ``R_l = Rz(psi_d) Ry(theta_d)`` (eq. 6) and ``f = R_l^T F_nograv`` (local frame {L}).
3. ``z3`` is the projection of ``f`` on the local x-z plane, normalised (eqs. 13-18 build the
   normal ``z1`` of that projection; the sign is chosen so that ``z3`` has the direction of
   the projection, hence ``phibar = 0`` when ``f`` already lies in the plane), and
   ``z1 = e2 x z3``, ``R_z = [z1, e2, z3] = Ry(atan2(z3_x, z3_z))``, ``z3 x z1 = e2``.
4. ``exp(phibar hat(z1)) = R_z Rx(phibar) R_z^T`` rotates ``z3`` onto ``f/|f|``:
   with ``R_z^T f = (f.z1, f_y, f.z3)`` the y row of ``Rx(-phibar) R_z^T f`` vanishes for
   ``phibar = atan2(-f_y, f.z3)`` (in [-pi/2, pi/2] since ``f.z3 >= 0``).
5. ``R_0,d = R_l exp(phibar hat(z1))`` (eq. 33) and ``F0 = R_0,d^T F_nograv = f.z1 z1 +
   sqrt(f_y^2 + (f.z3)^2) z3`` (eq. 35; ``f.z1 = 0`` in the regular case, so ``F0 = |f| z3``).

The round trip ``R_0,d F0 = F_nograv`` holds for ANY unit ``z3`` in the x-z plane (with
``phibar = atan2(-f_y, f.z3)`` in (-pi, pi]); ``z3`` is therefore a free design variable, and
that is how the degenerate inputs are handled:

* Continuity through the projection's zero (force along local y). No memoryless map from the
  projection ``p`` to a unit ``z3`` can equal ``p/|p|`` for ``|p| >= force_eps`` and be
  continuous inside (the map on the circle has degree 1), so ``z3`` has memory: each call it
  rotates from the previous ``z3`` towards ``p/|p|`` by at most
  ``z3_rate_max * dt * min(1, |p| / force_eps)`` [rad]. When the projection direction moves
  slower than ``z3_rate_max`` (every regular flight) ``z3 = p/|p|`` exactly, the paper's
  choice; when ``f`` passes through the local y axis ``z3`` lags and ``phibar`` may leave
  [-pi/2, pi/2] for a while; ``R_0,d`` then changes by a bounded amount per step and the
  round trip stays exact. ``|p| <= 1e-12 force_eps`` holds the previous ``z3``. The first call (and
  :func:`allocate_singularity_free` without ``dt``) takes ``z3 = p/|p|`` directly.
* Zero force ``|f| < force_eps``: ``phibar`` is scaled by ``|f| / force_eps`` so that
  ``R_0,d -> R_l`` and ``F0 -> 0`` continuously; the round-trip error is then bounded by
  ``|f| < force_eps`` (the dropped F0_y).

The baseline (:class:`BaselineAllocator`) is the conventional ZYX allocation with the third
rotation about the FIXED body x axis: ``R_0,d = R_l Rx(phi)``, ``phi = atan2(-f_y, f_z)``,
``F0 = (f_x, 0, hypot(f_y, f_z))``. It is singular when ``f`` lies along the local x axis
(``f_y = f_z = 0``: the vertical configuration at pitch pi/2): there ``phi`` is undefined and
jumps by pi when the pitch crosses pi/2.

Desired angular velocity and acceleration (feed-forward of the attitude controller): a FILTERED
DERIVATIVE on SO(3), ``omega_raw = vee(log(R_prev^T R_0,d)) / dt`` (desired body frame),
first-order low-pass (time constant ``omega_filter_tau``), then the same for omega_dot_d, both
norm-clipped (``omega_d_max``, ``omega_dot_d_max``). Why not analytic: the analytic derivative
through flatness needs dF_ext,d/dt and d2F_ext,d/dt2, i.e. the vehicle's actual acceleration and
jerk (not measured) and the reference snap (not in FlatReference); a filtered derivative is one
implementation valid for every branch (regular, rate-limited z3, baseline), bounded by design.
"""

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from .errors import finite_float, finite_floats, InvalidInput
from .filters import clip_norm, lowpass_derivative
from .so3 import _exp, _log, _mat_to_quat, _mm, _mtm, _mtv, _ry, _rz, _sub
from .types import AttitudeSetpoint


class AllocationMemory(NamedTuple):
    """State carried between allocation calls (also the allocation diagnostics).

    Attributes
    ----------
    z3 : (a, c) previous z3 = (a, 0, c) in the local frame (unit), used in degenerate cases
    R_prev : flat 9-tuple of the previous R_0,d, or None before the first call
    omega_d : 3-tuple, filtered desired angular velocity [rad/s, desired body]
    omega_dot_d : 3-tuple, filtered desired angular acceleration [rad/s^2, desired body]
    phibar : last phibar [rad] (0 for the baseline, which stores its roll in ``roll``)
    roll : last ZYX roll of R_0,d relative to R_l for the baseline [rad]
    z3_lag : angle [rad] still separating z3 from the projection direction (0 = the paper's
        z3; non-zero only while the rate limit is active)
    zero_force : True when |f| < force_eps (phibar scaled down)
    """

    z3: Tuple[float, float] = (0.0, 1.0)
    R_prev: Optional[tuple] = None
    omega_d: tuple = (0.0, 0.0, 0.0)
    omega_dot_d: tuple = (0.0, 0.0, 0.0)
    phibar: float = 0.0
    roll: float = 0.0
    z3_lag: float = 0.0
    zero_force: bool = False


def _next_z3(z3_prev, fx, fz, eps, max_step):
    """z3 = (a, 0, c) of eqs. 13-18: the direction of the projection ``(f_x, 0, f_z)``.

    Rate limited when ``max_step`` [rad] is given: z3 turns from ``z3_prev`` towards the
    projection direction by at most ``max_step min(1, |p| / eps)``; a numerically zero
    projection (``|p| <= 1e-12 eps``) holds ``z3_prev``. Returns ``((a, c), lag)``, ``lag``
    [rad] the angle still separating z3 from the projection direction.
    """
    pn = math.hypot(fx, fz)
    if not pn > 1e-12 * eps:
        return z3_prev, 0.0
    na, nc = fx / pn, fz / pn
    if max_step is None:
        return (na, nc), 0.0
    a, c = z3_prev
    ang = math.atan2(c * na - a * nc, a * na + c * nc)   # signed angle about e2
    lim = max_step * min(1.0, pn / eps)
    step = lim if ang > lim else (-lim if ang < -lim else ang)
    if step == ang:
        return (na, nc), ang - step
    cs, sn = math.cos(step), math.sin(step)
    a, c = cs * a + sn * c, cs * c - sn * a
    n = math.hypot(a, c)
    return (a / n, c / n), ang - step


def _singularity_free(F, theta, psi, z3_prev, eps, max_step=None):
    """Singularity-free allocation of ``F_nograv`` on floats (module docstring, steps 2-5).

    ``max_step`` [rad] bounds the rotation of z3 from ``z3_prev`` (None: z3 = projection
    direction). Returns (R0d flat, F0, z3 (a, c), phibar, lag, zero_force).
    """
    R_l = _mm(_rz(psi), _ry(theta))                   # eq. 6
    fx, fy, fz = _mtv(R_l, F)                         # f = R_l^T F_nograv
    z3, lag = _next_z3(z3_prev, fx, fz, eps, max_step)
    a, c = z3
    phibar = math.atan2(-fy, fx * a + fz * c)         # atan2(-f_y, f . z3)
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    zero_force = fn < eps
    if zero_force:
        phibar *= fn / eps
    Q = _exp((phibar * c, 0.0, -phibar * a))          # exp(phibar hat(z1)), z1 = (c, 0, -a)
    F0 = _mtv(Q, (fx, fy, fz))                        # F0 = Q^T f, its y entry 0 (eq. 35)
    return _mm(R_l, Q), (F0[0], 0.0, F0[2]), z3, phibar, lag, zero_force     # eq. 33


def allocate_singularity_free(F_nograv, theta, psi, z3_prev=None, force_eps=0.1, dt=None,
                              z3_rate_max=20.0):
    """Singularity-free allocation of one force (eqs. 12-18, 31-35), without filtering.

    Parameters
    ----------
    F_nograv : (3,) force the rotors must produce, F_ext,d + m_L g e3 [N, world]
    theta, psi : desired pitch and yaw [rad]
    z3_prev : (3,) or None, previous z3 (local frame, y ignored); None means e3
    force_eps : float, projection / zero-force threshold [N]
    dt : float or None, time step [s] of the z3 rate limit; None: z3 = projection direction
    z3_rate_max : float, rate limit of z3 [rad/s]

    Returns
    -------
    dict with R_0d (3,3), R_l (3,3), F0 (3,) [N, body], z1 (3,), z3 (3,) [local frame],
    phibar [rad], z3_lag [rad], zero_force
    """
    F = finite_floats('F_nograv', F_nograv, 3)
    theta, psi = finite_float('theta', theta), finite_float('psi', psi)
    if z3_prev is None:
        zp = (0.0, 1.0)
    else:
        zx, zz = float(z3_prev[0]), float(z3_prev[2])
        n = math.hypot(zx, zz)
        zp = (zx / n, zz / n) if n > 0.0 else (0.0, 1.0)
    step = None if dt is None else float(z3_rate_max) * float(dt)
    R0d, F0, (a, c), phibar, lag, zero_force = _singularity_free(
        F, theta, psi, zp, float(force_eps), step)
    Rl = _mm(_rz(psi), _ry(theta))
    return {
        'R_0d': np.array(R0d).reshape(3, 3), 'R_l': np.array(Rl).reshape(3, 3),
        'F0': np.array(F0), 'z1': np.array([c, 0.0, -a]), 'z3': np.array([a, 0.0, c]),
        'phibar': phibar, 'z3_lag': lag, 'zero_force': zero_force,
    }


def _baseline(F, theta, psi):
    Rl = _mm(_rz(psi), _ry(theta))
    fx, fy, fz = _mtv(Rl, F)
    phi = math.atan2(-fy, fz)
    c, s = math.cos(phi), math.sin(phi)
    R0d = _mm(Rl, (1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
    return R0d, (fx, 0.0, c * fz - s * fy), phi


_ALLOCATOR_PARAMS = ('force_eps', 'omega_filter_tau', 'omega_dot_filter_tau', 'omega_d_max',
                     'omega_dot_d_max', 'z3_rate_max')


class _AllocatorBase:
    """Shared interface: gravity compensation, filtered SO(3) derivative, numpy wrapping."""

    def __init__(self, mass, gravity, force_eps=0.1, omega_filter_tau=0.02,
                 omega_dot_filter_tau=0.02, omega_d_max=20.0, omega_dot_d_max=200.0,
                 z3_rate_max=20.0):
        self.mass = float(mass)
        self.gravity = float(gravity)
        if not (self.mass > 0.0 and self.gravity > 0.0):
            raise ValueError('mass and gravity must be > 0')
        self.force_eps = self.omega_filter_tau = self.omega_dot_filter_tau = None
        self.omega_d_max = self.omega_dot_d_max = self.z3_rate_max = None
        self.set_params(force_eps=force_eps, omega_filter_tau=omega_filter_tau,
                        omega_dot_filter_tau=omega_dot_filter_tau, omega_d_max=omega_d_max,
                        omega_dot_d_max=omega_dot_d_max, z3_rate_max=z3_rate_max)

    def set_params(self, **params):
        """Set any of the thresholds, limits and filter time constants (constructor names).

        ``force_eps`` [N], ``omega_d_max`` [rad/s], ``omega_dot_d_max`` [rad/s^2],
        ``z3_rate_max`` [rad/s] must be > 0; ``omega_filter_tau``, ``omega_dot_filter_tau``
        [s] >= 0. An unknown name or an out-of-range value raises ValueError and changes
        nothing.
        """
        new = {}
        for name, value in params.items():
            if name not in _ALLOCATOR_PARAMS:
                raise ValueError(f'unknown allocation parameter {name!r}')
            value = float(value)
            low_ok = value >= 0.0 if name.endswith('_tau') else value > 0.0
            if not (low_ok and value < float('inf')):
                raise ValueError(f'{name} must be {">= 0" if name.endswith("_tau") else "> 0"}'
                                 f' and finite, got {value!r}')
            new[name] = value
        for name, value in new.items():
            setattr(self, name, value)

    def initial_memory(self):
        """Memory before the first call: z3 = e3, no previous R_0,d, zero feed-forward."""
        return AllocationMemory()

    def _solve(self, F, theta, psi, memory, dt):
        """(R0d, F0, z3, phibar, roll, z3_lag, zero_force) of one allocation (subclasses)."""
        raise NotImplementedError

    def allocate(self, F_ext_d, theta, psi, memory, dt):
        """Allocation on floats: F_ext,d [N, world] -> (R_0,d flat 9-tuple, F0 3-tuple, memory).

        ``F_nograv = F_ext,d + m_L g e3``; the new memory holds the setpoint's feed-forward
        ``omega_d``, ``omega_dot_d`` (filtered derivatives of ``R_0,d``, module docstring).
        No input checks (:meth:`update` and ``PaduavController.update`` check).
        """
        F = (F_ext_d[0], F_ext_d[1], F_ext_d[2] + self.mass * self.gravity)
        R0d, F0, z3, phibar, roll, lag, zero_force = self._solve(F, theta, psi, memory, dt)
        omega_d, omega_dot_d = memory.omega_d, memory.omega_dot_d
        if memory.R_prev is not None and dt > 0.0:
            turn = _log(_mtm(memory.R_prev, R0d))       # vee(log(R_prev^T R_0,d)) [rad]
            w = clip_norm(lowpass_derivative(omega_d, turn, dt, self.omega_filter_tau),
                          self.omega_d_max)
            omega_dot_d = clip_norm(lowpass_derivative(omega_dot_d, _sub(w, omega_d), dt,
                                                       self.omega_dot_filter_tau),
                                    self.omega_dot_d_max)
            omega_d = w
        return R0d, F0, AllocationMemory(z3, R0d, omega_d, omega_dot_d, phibar, roll, lag,
                                         zero_force)

    def update(self, F_ext_d, ref, memory, dt):
        """Allocate the desired force to (R_0,d, F0) and the attitude feed-forward.

        Parameters
        ----------
        F_ext_d : (3,) desired net force [N, world, gravity not included] (eq. 30)
        ref : FlatReference (uses theta, psi [rad] and t)
        memory : AllocationMemory (``initial_memory()`` at start)
        dt : float, time since the previous call [s]; <= 0 holds the filtered rates

        Returns
        -------
        setpoint : AttitudeSetpoint (q_d of R_0,d, omega_d, omega_dot_d [desired body], F0)
        memory : AllocationMemory

        Raises
        ------
        InvalidInput
            On a NaN/Inf input.
        """
        F = finite_floats('F_ext_d', F_ext_d, 3)
        theta, psi = finite_float('ref.theta', ref.theta), finite_float('ref.psi', ref.psi)
        dt = finite_float('dt', dt)
        if memory is None:
            memory = self.initial_memory()
        elif not isinstance(memory, AllocationMemory):
            raise InvalidInput('allocation memory must be an AllocationMemory')
        R0d, F0, mem = self.allocate(F, theta, psi, memory, dt)
        sp = AttitudeSetpoint(q_d=np.array(_mat_to_quat(R0d)), omega_d=np.array(mem.omega_d),
                              omega_dot_d=np.array(mem.omega_dot_d), force_body=np.array(F0),
                              t=float(ref.t))
        return sp, mem


class FlatnessAllocator(_AllocatorBase):
    """Singularity-free allocation through the variable intermediate frame (Theorem 1).

    Parameters
    ----------
    mass : float, m_L [kg]
    gravity : float, g [m/s^2] (gravity is -g e3 in ENU)
    force_eps : float, projection and zero-force threshold [N] (module docstring)
    omega_filter_tau, omega_dot_filter_tau : float, low-pass time constants [s] of the
        filtered derivatives (0 = raw finite difference)
    omega_d_max, omega_dot_d_max : float, norm limits of the feed-forward [rad/s, rad/s^2]
    z3_rate_max : float, rate limit of z3 [rad/s] (module docstring)
    """

    def _solve(self, F, theta, psi, memory, dt):
        step = None if memory.R_prev is None or dt <= 0.0 else self.z3_rate_max * dt
        R0d, F0, z3, phibar, lag, zero_force = _singularity_free(
            F, theta, psi, memory.z3, self.force_eps, step)
        return R0d, F0, z3, phibar, memory.roll, lag, zero_force


class BaselineAllocator(_AllocatorBase):
    """Conventional ZYX allocation: roll about the fixed body x axis (singular at pitch pi/2).

    Same parameters and interface as :class:`FlatnessAllocator` (``force_eps`` is unused).
    """

    def _solve(self, F, theta, psi, memory, dt):
        R0d, F0, phi = _baseline(F, theta, psi)
        return R0d, F0, memory.z3, memory.phibar, phi, memory.z3_lag, memory.zero_force
