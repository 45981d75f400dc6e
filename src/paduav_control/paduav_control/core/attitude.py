"""Hybrid geometric attitude tracking in exponential coordinates (eqs. 24-29, 52-55).

Error (re-derived; docs/conventions.md): ``R_e = R_d^T R``, ``omega_e = omega - R_e^T omega_d``
(body frame), which gives ``R_e_dot = R_e hat(omega_e)`` and, with eq. 23,
``xi_e_dot = J_a(xi_e) omega_e``. Differentiating ``omega_e``:
``omega_e_dot = omega_dot + omega x (R_e^T omega_d) - R_e^T omega_dot_d``.
Imposing ``omega_e_dot = -k_xi xi_e - k_omega omega_e`` on ``M omega_dot + omega x M omega = tau``
gives the PADUAV form of eqs. 29/55::

    tau_b,d = M_res (-k_xi xi_e - k_omega omega_e + R_e^T omega_dot_d - omega x R_e^T omega_d)
              + omega x (M_res omega)                      (C_res(omega) = omega x M_res omega)

With ``V = k_xi/2 |xi_e|^2 + 1/2 |omega_e|^2`` and ``J_a(xi)^T xi = xi``:
``V_dot = -k_omega |omega_e|^2`` along flows (test: V non-increasing in closed loop).

Hybrid representative (eqs. 24-28 with the delta hysteresis of eqs. 27-28): ``xi_e`` is the
candidate, among ``xi0 = log(R_e)`` (``|xi0| <= pi``) and ``xi0 - 2 pi xi0/|xi0|``, closest to
the previous representative (continuity); when that continuation leaves the ball
``|xi| <= pi + delta`` (it can only do so moving outward) it jumps to the other candidate, of
norm ``2 pi - |xi| < pi - delta``. A jump back needs the error to travel ``2 delta``, so noise
smaller than delta cannot make it chatter. The attitude is used as a matrix, so q and -q give
the same torque (no unwinding).
"""

import math
from typing import NamedTuple, Optional

import numpy as np

from .errors import finite_floats, InvalidInput
from .so3 import _cross, _log, _mtm, _mtv, _mv, _quat_to_mat, _sub

_TWO_PI = 2.0 * math.pi


class AttitudeMemory(NamedTuple):
    """Hybrid state of the attitude controller (also its diagnostics).

    Attributes
    ----------
    xi : 3-tuple, current representative xi_e [rad], or None before the first call
    jumps : number of jumps so far
    jumped : True when the last update jumped
    omega_e : 3-tuple, last angular-velocity error [rad/s, body]
    """

    xi: Optional[tuple] = None
    jumps: int = 0
    jumped: bool = False
    omega_e: tuple = (0.0, 0.0, 0.0)


def hybrid_representative(xi0, prev, delta):
    """Hybrid exponential coordinate of the error (eqs. 27-28), on tuples.

    Parameters
    ----------
    xi0 : 3-tuple, principal log of R_e (|xi0| <= pi)
    prev : 3-tuple or None, previous representative
    delta : hysteresis width [rad], 0 < delta < pi

    Returns
    -------
    (xi, jumped) : 3-tuple and bool
    """
    n0 = math.sqrt(xi0[0] * xi0[0] + xi0[1] * xi0[1] + xi0[2] * xi0[2])
    if prev is None or n0 < 1e-9:
        return xi0, False
    k = 1.0 - _TWO_PI / n0
    alt = (xi0[0] * k, xi0[1] * k, xi0[2] * k)
    d0 = (xi0[0] - prev[0]) ** 2 + (xi0[1] - prev[1]) ** 2 + (xi0[2] - prev[2]) ** 2
    d1 = (alt[0] - prev[0]) ** 2 + (alt[1] - prev[1]) ** 2 + (alt[2] - prev[2]) ** 2
    if d1 < d0:
        xi0, alt, n0 = alt, xi0, _TWO_PI - n0
    if n0 > math.pi + delta:
        return alt, True
    return xi0, False


def _axis_gains(name, value):
    """A gain as its 3 per-axis values (x, y, z), each > 0 and finite; ValueError otherwise."""
    vals = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    if not np.all((vals > 0.0) & np.isfinite(vals)):
        raise ValueError(f'{name} must be > 0 and finite (a float or 3 per-axis values), '
                         f'got {value!r}')
    return tuple(float(k) for k in vals)


def residual_inertia(vehicle):
    """Residual inertia M_res (3,3) [kg m^2] of the decoupled main-body rotation (eqs. 52-54).

    ``M_res = J_b + sum_i diag(J_ixx, 0, J_izz) + sum_k m_k (|r_k|^2 I - r_k r_k^T)``, the sum
    over the body (at the origin) and the two subplanes (at ``p_c1 = (+d, 0, 0)``,
    ``p_c2 = (-d, 0, 0)``), ``r_k`` measured from the composite COM. Each subplane's own
    ``J_iyy`` belongs to the joint coordinate ``lambda_i`` (``M_yy``), not to ``M_res``. The
    subplane x/z inertia is taken as ``diag(J_ixx, J_izz)`` in the body frame, exact when
    ``J_ixx = J_izz`` (Table 1); otherwise the beta-dependent term ``(J_ixx - J_izz) M_ixz``
    of eq. 52 is neglected, as the paper's decoupling does.

    Parameters
    ----------
    vehicle : VehicleParams

    Returns
    -------
    (3, 3) ndarray
    """
    d = float(vehicle.arm_length)
    mb, ms = float(vehicle.mass_body), float(vehicle.mass_subplane)
    Jb = np.diag(np.asarray(vehicle.inertia_body, dtype=float))
    Js = np.asarray(vehicle.inertia_subplane, dtype=float)
    M = Jb + 2.0 * np.diag([Js[0], 0.0, Js[2]])
    pos = [np.zeros(3), np.array([d, 0.0, 0.0]), np.array([-d, 0.0, 0.0])]
    mass = [mb, ms, ms]
    com = sum(m * p for m, p in zip(mass, pos)) / sum(mass)
    for m, p in zip(mass, pos):
        r = p - com
        M = M + m * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return M


class HybridAttitudeController:
    """Hybrid exponential-coordinate attitude tracker, PADUAV form of eq. 55.

    Parameters
    ----------
    M_res : (3,3) or (3,) residual inertia [kg m^2] (see :func:`residual_inertia`)
    k_xi : float or (3,), attitude gain [1/s^2] (> 0, scaled by M_res); (3,): per body axis
        (x, y, z), a diagonal K_xi
    k_omega : float or (3,), rate gain [1/s] (> 0), likewise
    delta : float, hysteresis width of the jump set [rad], 0 < delta < pi

    Notes
    -----
    Per-axis gains: ``a = -K_xi xi_e - K_omega omega_e + ...`` with diagonal ``K_xi``,
    ``K_omega``. Linearised at ``xi_e = 0`` (``xi_e_dot = omega_e``) each body axis is the
    decoupled ``s^2 + k_omega,j s + k_xi,j``, so the error is locally exponentially stable for
    any positive gains. The Lyapunov argument of the module docstring (``J_a(xi)^T xi = xi``)
    needs ``K_xi = k_xi I``: with unequal gains ``V_dot`` has the extra term
    ``omega_e^T (J_a^T - I) K_xi xi_e``, of second order in the error; large errors are checked
    by closed-loop tests instead (docs/conventions.md, "Attitude gains").
    """

    def __init__(self, M_res, k_xi, k_omega, delta):
        M = np.asarray(M_res, dtype=float)
        if M.shape == (3,):
            M = np.diag(M)
        if M.shape != (3, 3) or not np.all(np.isfinite(M)):
            raise ValueError(f'M_res must be (3,3) or (3,) and finite, got {M_res!r}')
        if not np.allclose(M, M.T) or np.min(np.linalg.eigvalsh(0.5 * (M + M.T))) <= 0.0:
            raise ValueError('M_res must be symmetric positive definite')
        self.M = tuple(M.reshape(9).tolist())
        self.k_xi = self.k_omega = self.delta = None
        self.set_gains(k_xi, k_omega, delta)

    def set_gains(self, k_xi=None, k_omega=None, delta=None):
        """Set any of k_xi [1/s^2], k_omega [1/s] and delta [rad].

        The gains are > 0, each a float or one per body axis (x, y, z); 0 < delta < pi. A bad
        value raises ValueError and changes nothing.
        """
        kx = self.k_xi if k_xi is None else _axis_gains('k_xi', k_xi)
        kw = self.k_omega if k_omega is None else _axis_gains('k_omega', k_omega)
        if delta is not None and not 0.0 < float(delta) < math.pi:
            raise ValueError('delta must be in (0, pi)')
        self.k_xi, self.k_omega = kx, kw
        if delta is not None:
            self.delta = float(delta)

    def initial_memory(self):
        """Memory before the first call (principal log on the first update)."""
        return AttitudeMemory()

    def torque(self, R, omega, R_d, omega_d, omega_dot_d, memory):
        """Body torque of eq. 55 on floats: R, R_d flat 9-tuples; returns (tau 3-tuple, memory).

        ``tau_b,d = M_res a + omega x (M_res omega)`` with ``a = -k_xi xi_e - k_omega omega_e +
        R_e^T omega_dot_d - omega x (R_e^T omega_d)`` (module docstring). No input checks
        (:meth:`update` and ``PaduavController.update`` check).
        """
        R_e = _mtm(R_d, R)                                   # R_e = R_d^T R
        xi, jumped = hybrid_representative(_log(R_e), memory.xi, self.delta)   # eqs. 27-28
        w = _mtv(R_e, omega_d)                               # R_e^T omega_d
        omega_e = _sub(omega, w)
        kx, kw = self.k_xi, self.k_omega
        wdd = _mtv(R_e, omega_dot_d)                         # R_e^T omega_dot_d
        c = _cross(omega, w)
        # a = -K_xi xi_e - K_omega omega_e + R_e^T omega_dot_d - omega x (R_e^T omega_d)
        a = (-kx[0] * xi[0] - kw[0] * omega_e[0] + wdd[0] - c[0],
             -kx[1] * xi[1] - kw[1] * omega_e[1] + wdd[1] - c[1],
             -kx[2] * xi[2] - kw[2] * omega_e[2] + wdd[2] - c[2])
        # tau_b,d = M_res a + omega x (M_res omega), each row summed left to right
        Ma, Mw = _mv(self.M, a), _mv(self.M, omega)
        ox, oy, oz = omega
        tau = (Ma[0] + oy * Mw[2] - oz * Mw[1],
               Ma[1] + oz * Mw[0] - ox * Mw[2],
               Ma[2] + ox * Mw[1] - oy * Mw[0])
        return tau, AttitudeMemory(xi, memory.jumps + jumped, jumped, omega_e)

    def update(self, q, omega, setpoint, memory):
        """Body torque tau_b,d (3,) [N m, body] (eq. 55) and the new hybrid memory.

        Parameters
        ----------
        q : (4,) attitude (x, y, z, w) [body -> world]; q and -q are the same attitude
        omega : (3,) angular velocity [rad/s, body]
        setpoint : AttitudeSetpoint (q_d, omega_d, omega_dot_d in the desired body frame)
        memory : AttitudeMemory or None

        Raises
        ------
        InvalidInput
            On a NaN/Inf input or a zero quaternion.
        """
        q = finite_floats('q', q, 4)
        qd = finite_floats('setpoint.q_d', setpoint.q_d, 4)
        om = finite_floats('omega', omega, 3)
        wd = finite_floats('setpoint.omega_d', setpoint.omega_d, 3)
        wdd = finite_floats('setpoint.omega_dot_d', setpoint.omega_dot_d, 3)
        if sum(c * c for c in q) < 1e-12 or sum(c * c for c in qd) < 1e-12:
            raise InvalidInput('attitude quaternion has zero norm')
        if memory is None:
            memory = self.initial_memory()
        tau, mem = self.torque(_quat_to_mat(q), om, _quat_to_mat(qd), wd, wdd, memory)
        return np.array(tau), mem
