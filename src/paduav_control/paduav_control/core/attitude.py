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

from .errors import check_finite, InvalidInput
from .so3 import _log, _quat_to_mat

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
    k_xi : float, attitude gain [1/s^2] (> 0, scaled by M_res)
    k_omega : float, rate gain [1/s] (> 0)
    delta : float, hysteresis width of the jump set [rad], 0 < delta < pi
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
        """Set any of k_xi [1/s^2], k_omega [1/s] (> 0) and delta [rad] (0 < delta < pi)."""
        if k_xi is not None:
            if not float(k_xi) > 0.0:
                raise ValueError('k_xi must be > 0')
            self.k_xi = float(k_xi)
        if k_omega is not None:
            if not float(k_omega) > 0.0:
                raise ValueError('k_omega must be > 0')
            self.k_omega = float(k_omega)
        if delta is not None:
            if not 0.0 < float(delta) < math.pi:
                raise ValueError('delta must be in (0, pi)')
            self.delta = float(delta)

    def initial_memory(self):
        """Memory before the first call (principal log on the first update)."""
        return AttitudeMemory()

    def update_fast(self, R, omega, R_d, omega_d, omega_dot_d, memory):
        """Hot-path form on tuples: R, R_d flat 9-tuples; returns (tau 3-tuple, memory)."""
        # R_e = R_d^T R (so3._mtm), its principal log (so3._log: the branch near pi is left
        # to _log) and hybrid_representative, written out (hot path; the same arithmetic)
        a0, a1, a2, a3, a4, a5, a6, a7, a8 = R_d
        b0, b1, b2, b3, b4, b5, b6, b7, b8 = R
        e0 = a0 * b0 + a3 * b3 + a6 * b6
        e1 = a0 * b1 + a3 * b4 + a6 * b7
        e2 = a0 * b2 + a3 * b5 + a6 * b8
        e3 = a1 * b0 + a4 * b3 + a7 * b6
        e4 = a1 * b1 + a4 * b4 + a7 * b7
        e5 = a1 * b2 + a4 * b5 + a7 * b8
        e6 = a2 * b0 + a5 * b3 + a8 * b6
        e7 = a2 * b1 + a5 * b4 + a8 * b7
        e8 = a2 * b2 + a5 * b5 + a8 * b8
        wx = 0.5 * (e7 - e5)
        wy = 0.5 * (e2 - e6)
        wz = 0.5 * (e3 - e1)
        cs = 0.5 * (e0 + e4 + e8 - 1.0)
        if cs > -0.99:
            sn = math.sqrt(wx * wx + wy * wy + wz * wz)
            k = 1.0 + sn * sn / 6.0 if sn < 1e-6 else math.atan2(sn, cs) / sn
            x0, x1, x2 = k * wx, k * wy, k * wz
        else:
            x0, x1, x2 = _log((e0, e1, e2, e3, e4, e5, e6, e7, e8))
        prev = memory.xi
        n0 = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        jumped = False
        if prev is None or n0 < 1e-9:
            xi = (x0, x1, x2)
        else:
            k = 1.0 - _TWO_PI / n0
            y0, y1, y2 = x0 * k, x1 * k, x2 * k
            p0, p1, p2 = prev
            d0 = (x0 - p0) ** 2 + (x1 - p1) ** 2 + (x2 - p2) ** 2
            d1 = (y0 - p0) ** 2 + (y1 - p1) ** 2 + (y2 - p2) ** 2
            if d1 < d0:
                x0, x1, x2, y0, y1, y2, n0 = y0, y1, y2, x0, x1, x2, _TWO_PI - n0
            if n0 > math.pi + self.delta:
                xi, jumped = (y0, y1, y2), True
            else:
                xi = (x0, x1, x2)
        # R_e^T omega_d and R_e^T omega_dot_d (so3._mtv)
        x, y, z = omega_d
        w0, w1, w2 = e0 * x + e3 * y + e6 * z, e1 * x + e4 * y + e7 * z, e2 * x + e5 * y + e8 * z
        x, y, z = omega_dot_d
        v0, v1, v2 = e0 * x + e3 * y + e6 * z, e1 * x + e4 * y + e7 * z, e2 * x + e5 * y + e8 * z
        ox, oy, oz = omega
        oe = (ox - w0, oy - w1, oz - w2)
        kx, kw = self.k_xi, self.k_omega
        # a = -k_xi xi_e - k_omega omega_e + R_e^T omega_dot_d - omega x (R_e^T omega_d)
        c0 = -kx * xi[0] - kw * oe[0] + v0 - (oy * w2 - oz * w1)
        c1 = -kx * xi[1] - kw * oe[1] + v1 - (oz * w0 - ox * w2)
        c2 = -kx * xi[2] - kw * oe[2] + v2 - (ox * w1 - oy * w0)
        M0, M1, M2, M3, M4, M5, M6, M7, M8 = self.M
        m0 = M0 * ox + M1 * oy + M2 * oz       # M_res omega
        m1 = M3 * ox + M4 * oy + M5 * oz
        m2 = M6 * ox + M7 * oy + M8 * oz
        tau = (M0 * c0 + M1 * c1 + M2 * c2 + oy * m2 - oz * m1,
               M3 * c0 + M4 * c1 + M5 * c2 + oz * m0 - ox * m2,
               M6 * c0 + M7 * c1 + M8 * c2 + ox * m1 - oy * m0)
        # AttitudeMemory(xi, jumps, jumped, omega_e); _make is the cheaper constructor
        mem = AttitudeMemory._make((xi, memory.jumps + (1 if jumped else 0), jumped, oe))
        return tau, mem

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
        q = tuple(float(c) for c in q)
        qd = tuple(float(c) for c in setpoint.q_d)
        om = tuple(float(c) for c in omega)
        wd = tuple(float(c) for c in setpoint.omega_d)
        wdd = tuple(float(c) for c in setpoint.omega_dot_d)
        check_finite('attitude inputs', q + qd + om + wd + wdd)
        if sum(c * c for c in q) < 1e-12 or sum(c * c for c in qd) < 1e-12:
            raise InvalidInput('attitude quaternion has zero norm')
        if memory is None:
            memory = self.initial_memory()
        tau, mem = self.update_fast(_quat_to_mat(q), om, _quat_to_mat(qd), wd, wdd, memory)
        return np.array(tau), mem
