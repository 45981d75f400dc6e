"""Full multibody dynamics of the PADUAV (Section 4.2, eqs. 44-45), re-derived.

Model
-----
Three rigid bodies: the central body (mass ``m_b``, inertia ``J_b`` about its COM at the body
centre) and two subplanes (mass ``m_i``, inertia ``J_i`` in {S_i}, COM on the hinge axis at
``p_ci`` in {B}), each on a revolute joint about body +y: ``R_body_subplane_i = Ry(beta_i)``
(``docs/conventions.md``).

Coordinates
-----------
Configuration ``(p_b, R_b, beta_1, beta_2)``: ``p_b`` (3,) body centre [m, world ENU], ``R_b``
(3, 3) body-to-world. Velocity (quasi-velocities, as in the paper)
``zeta = (v_b, omega_b, beta_dot_1, beta_dot_2)`` (8,), with ``v_b`` [m/s] and ``omega_b``
[rad/s] BOTH in the body frame {B}. With this choice the mass matrix depends on ``r = beta``
only, ``M = M(r)`` as in eq. 44. Kinematics: ``p_dot = R_b v_b``, ``R_dot = R_b hat(omega_b)``.

Derivation (Kane's method / projected Newton-Euler)
---------------------------------------------------
Body k has COM velocity (body frame) ``v_k = v_b + omega_b x p_k = Jv_k zeta`` and angular
velocity in its own frame ``w_k = Jw_k zeta`` with ``Jv_k = [I, -hat(p_k), 0]`` and
``Jw_b = [0, I, 0]``, ``Jw_i = [0, Ry(beta_i)^T, e2 e_i^T]``. Kane's equations
``sum_k Jv_k^T (m_k a_k - F_k) + Jw_k^T (J_k alpha_k + w_k x J_k w_k - n_k) = 0`` with the
inertial accelerations expressed in the moving frames,
``a_k = Jv_k zeta_dot + omega_b x v_k`` and ``alpha_k = Jw_k zeta_dot + (Ry^T omega_b) x
(beta_dot_i e2)``, give eq. 44, ``M(r) zeta_dot + C(r, zeta) + G(r, R_b) = Q`` with

- ``M = sum_k Jv_k^T m_k Jv_k + Jw_k^T J_k Jw_k`` (8, 8), symmetric positive definite;
- ``C = sum_k Jv_k^T m_k (omega_b x v_k) + Jw_k^T (J_k alpha_bias_k + w_k x J_k w_k)`` (8,),
  every coupling term kept (no eq. 54 approximation);
- ``G = -sum_k Jv_k^T m_k R_b^T g_vec`` (8,), ``g_vec = (0, 0, -g)``;
- ``Q`` the generalised input by virtual power (eq. 45 in these coordinates): thrust
  ``F_i = T_i Ry(beta_i) e3`` at ``p_ci`` and subplane torque ``tau_i`` (in {S_i}) give
  ``Q_v = sum F_i``, ``Q_omega = sum p_ci x F_i + Ry(beta_i) tau_i`` (y component included),
  ``Q_beta_i = tau_iy``; a world force ``f_d`` at the body centre adds ``R_b^T f_d`` to ``Q_v``
  and a body torque ``n_d`` adds to ``Q_omega``.

Two implementations: :meth:`PaduavDynamics.mass_matrix` / :meth:`bias` build the terms
generically from the Jacobians with NumPy (reference, used by the tests), and
:meth:`PaduavDynamics.accel` evaluates ``zeta_dot`` with scalar arithmetic exploiting the
structure (the beta rows give ``lambda_dot_i = (Q - C - G)_beta_i / J_iyy`` exactly, leaving a
3x3 Schur complement for ``omega_dot``), which is what the integrator calls. Tests check they
agree.
"""

import array
import math

import numpy as np

from paduav_control.core.so3 import hat, Ry

E2 = np.array([0.0, 1.0, 0.0])


def ry(beta):
    """Rotation (3, 3) about +y by ``beta`` [rad] (``core.so3.Ry``)."""
    return Ry(beta)


def _diag3(x, name):
    arr = np.asarray(x, dtype=float)
    if arr.shape == (3,):
        return arr.copy()
    if arr.shape == (3, 3) and np.allclose(arr, np.diag(np.diag(arr))):
        return np.diag(arr).copy()
    raise ValueError(f'{name}: expected a diagonal inertia (3,) or (3, 3), got {arr!r}')


class PaduavDynamics:
    """Equations of motion (eq. 44) of the PADUAV with all coupling terms.

    Parameters
    ----------
    mass_body : float
        ``m_b`` [kg].
    mass_sub : (2,) float
        ``m_1, m_2`` [kg].
    inertia_body : (3,)
        Diagonal of ``J_b`` [kg m^2, body frame].
    inertia_sub : sequence of two (3,)
        Diagonals of ``J_1, J_2`` [kg m^2, subplane frames].
    p_c : (2, 3)
        Hinge points / subplane COMs ``p_c1, p_c2`` [m, body frame]; ``p_c,y`` must be 0 only if
        the joint axis is to pass through them (it is parallel to body y in any case).
    gravity : float
        ``g`` [m/s^2], >= 0; 0 switches gravity off.
    hinge : dict, optional
        Passive-joint model (the ``hinge:`` section of ``config/paduav.yaml``, radians):
        ``range`` [beta_min, beta_max] or None, ``stop_stiffness`` [N m/rad],
        ``stop_damping`` [N m s/rad], ``friction_viscous`` [N m s/rad], ``friction_coulomb``
        [N m], ``friction_smoothing`` [rad/s]. None: frictionless joints without stops.
        The joint torque (:meth:`hinge_torque`) acts between the body and subplane i, so it
        enters only the generalised force of beta_i (its virtual power is tau beta_dot_i).
    """

    def __init__(self, mass_body, mass_sub, inertia_body, inertia_sub, p_c, gravity=9.81,
                 hinge=None):
        self.m_b = float(mass_body)
        self.m_sub = tuple(float(m) for m in mass_sub)
        self.J_b = _diag3(inertia_body, 'inertia_body')
        self.J_sub = tuple(_diag3(j, 'inertia_sub') for j in inertia_sub)
        self.p_c = np.asarray(p_c, dtype=float).reshape(2, 3)
        self.g = float(gravity)
        self.m_total = self.m_b + sum(self.m_sub)
        # s = sum_k m_k p_k: first mass moment about the body centre [kg m, body]
        self.s = self.m_sub[0] * self.p_c[0] + self.m_sub[1] * self.p_c[1]
        # Constants of the fast path (python floats).
        self._pc = [tuple(float(x) for x in pk) for pk in self.p_c]
        self._Jsub = [tuple(float(x) for x in j) for j in self.J_sub]
        self._s = tuple(float(x) for x in self.s)
        # yy-block of M_ww minus the subplane yy inertias (see accel) and the constant parts
        mw = np.diag(self.J_b).astype(float)
        for k in range(2):
            mw += self.m_sub[k] * (hat(self.p_c[k]).T @ hat(self.p_c[k]))
        # J_b + sum m_k hat(p)^T hat(p) as python floats (xx, yy, zz, xy, xz, yz)
        idx = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
        self._mw = tuple(float(mw[i, j]) for i, j in idx)
        self._jb = tuple(float(x) for x in self.J_b)
        self._jyy = (float(self.J_sub[0][1]), float(self.J_sub[1][1]))
        # hinge model: (on, has_range, lo, hi, k, c, has_friction, viscous, coulomb, smooth)
        self._hinge = self._hinge_constants(hinge)
        self._hinge_on = self._hinge[0] != 0.0

    @staticmethod
    def _hinge_constants(hinge):
        if hinge is None:
            return (0.0,) * 9 + (1.0,)
        rng = hinge.get('range')
        visc = float(hinge.get('friction_viscous', 0.0))
        coul = float(hinge.get('friction_coulomb', 0.0))
        has_range = 0.0 if rng is None else 1.0
        has_fric = 1.0 if (visc != 0.0 or coul != 0.0) else 0.0
        lo, hi = (0.0, 0.0) if rng is None else (float(rng[0]), float(rng[1]))
        return (1.0 if (has_range or has_fric) else 0.0, has_range, lo, hi,
                float(hinge.get('stop_stiffness', 0.0)), float(hinge.get('stop_damping', 0.0)),
                has_fric, visc, coul, float(hinge.get('friction_smoothing', 1.0)))

    def hinge_torque(self, beta, beta_dot):
        """Torque [N m] of hinge i on subplane i about body +y (reaction on the body).

        End stop (a penalty spring-damper beyond the range, pushing only):
        ``-(k (beta - beta_max) + c beta_dot)`` clipped to <= 0 above the range, and
        ``k (beta_min - beta) - c beta_dot`` clipped to >= 0 below it; friction
        ``-(b beta_dot + f tanh(beta_dot / w))``. The compiled kernel repeats it exactly.
        """
        on, has_range, lo, hi, k, c, has_fric, visc, coul, smooth = self._hinge
        tau = 0.0
        if has_range != 0.0:
            if beta > hi:
                tau = -(k * (beta - hi) + c * beta_dot)
                if tau > 0.0:
                    tau = 0.0
            elif beta < lo:
                tau = k * (lo - beta) - c * beta_dot
                if tau < 0.0:
                    tau = 0.0
        if has_fric != 0.0:
            tau = tau - (visc * beta_dot + coul * math.tanh(beta_dot / smooth))
        return tau

    @classmethod
    def from_vehicle(cls, vehicle, gravity=None, hinge=None):
        """Build from :class:`paduav_control.core.params.VehicleParams` (Table 1).

        Subplane 1 at ``(+d, 0, 0)``, subplane 2 at ``(-d, 0, 0)``, ``d = arm_length``;
        ``hinge``: the joint model (see the class).
        """
        d = float(vehicle.arm_length)
        return cls(vehicle.mass_body, (vehicle.mass_subplane, vehicle.mass_subplane),
                   vehicle.inertia_body, (vehicle.inertia_subplane, vehicle.inertia_subplane),
                   ((d, 0.0, 0.0), (-d, 0.0, 0.0)),
                   vehicle.gravity if gravity is None else gravity, hinge)

    # ------------------------------------------------------------------ reference (NumPy)
    def jacobians(self, beta):
        """Per-body ``(m, J (3,3), Jv (3,8), Jw (3,8), R_body_k (3,3))`` for body, sub 1, sub 2."""
        out = []
        jv = np.zeros((3, 8))
        jv[:, 0:3] = np.eye(3)
        jw = np.zeros((3, 8))
        jw[:, 3:6] = np.eye(3)
        out.append((self.m_b, np.diag(self.J_b), jv, jw, np.eye(3)))
        for k in range(2):
            rk = ry(beta[k])
            jv = np.zeros((3, 8))
            jv[:, 0:3] = np.eye(3)
            jv[:, 3:6] = -hat(self.p_c[k])
            jw = np.zeros((3, 8))
            jw[:, 3:6] = rk.T
            jw[:, 6 + k] = E2
            out.append((self.m_sub[k], np.diag(self.J_sub[k]), jv, jw, rk))
        return out

    def mass_matrix(self, beta):
        """``M(r)`` (8, 8) of eq. 44 [kg, kg m, kg m^2 blocks]."""
        m = np.zeros((8, 8))
        for mk, jk, jv, jw, _ in self.jacobians(beta):
            m += mk * jv.T @ jv + jw.T @ jk @ jw
        return m

    def coriolis(self, beta, zeta):
        """``C(r, zeta)`` (8,) of eq. 44: centrifugal and Coriolis terms [N, N m]."""
        zeta = np.asarray(zeta, dtype=float)
        w = zeta[3:6]
        c = np.zeros(8)
        for k, (mk, jk, jv, jw, rk) in enumerate(self.jacobians(beta)):
            vk = jv @ zeta
            wk = jw @ zeta
            c += jv.T @ (mk * np.cross(w, vk))
            abias = np.zeros(3)
            if k > 0:
                abias = np.cross(rk.T @ w, zeta[5 + k] * E2)
            c += jw.T @ (jk @ abias + np.cross(wk, jk @ wk))
        return c

    def gravity_vector(self, beta, R):
        """``G(r, R_b)`` (8,) of eq. 44 [N, N m]."""
        gb = np.asarray(R).T @ np.array([0.0, 0.0, -self.g])
        g = np.zeros(8)
        for mk, _, jv, _, _ in self.jacobians(beta):
            g -= jv.T @ (mk * gb)
        return g

    def generalized_input(self, beta, thrust, torque, R=None, f_dist=None, tau_dist=None,
                          beta_dot=None):
        """Generalised force ``Q`` (8,) by virtual power (eq. 45 in (v, omega, beta_dot)).

        Parameters
        ----------
        beta : (2,) [rad]
        thrust : (2,) ``T_i`` [N] along subplane +z
        torque : (2, 3) ``tau_i`` [N m, subplane frames]
        R : (3, 3) body-to-world, needed only with ``f_dist``
        f_dist : (3,) world force at the body centre [N], optional
        tau_dist : (3,) body torque [N m, body frame], optional
        beta_dot : (2,) joint rates [rad/s], optional: adds the hinge torques (stop, friction)
        """
        q = np.zeros(8)
        torque = np.asarray(torque, dtype=float).reshape(2, 3)
        for k in range(2):
            rk = ry(beta[k])
            f = thrust[k] * rk[:, 2]
            q[0:3] += f
            q[3:6] += np.cross(self.p_c[k], f) + rk @ torque[k]
            q[6 + k] = torque[k][1]
            if beta_dot is not None and self._hinge_on:
                q[6 + k] += self.hinge_torque(beta[k], beta_dot[k])
        if f_dist is not None:
            q[0:3] += np.asarray(R).T @ np.asarray(f_dist, dtype=float)
        if tau_dist is not None:
            q[3:6] += np.asarray(tau_dist, dtype=float)
        return q

    def accel_reference(self, R, beta, zeta, q):
        """``zeta_dot`` (8,) from the NumPy terms: ``M^-1 (Q - C - G)``."""
        rhs = q - self.coriolis(beta, zeta) - self.gravity_vector(beta, R)
        return np.linalg.solve(self.mass_matrix(beta), rhs)

    # ------------------------------------------------------------------ invariants
    def energy(self, R, p, beta, zeta):
        """Total mechanical energy [J]: ``zeta^T M zeta / 2 + g (m_L p_z + (R s)_z)``."""
        zeta = np.asarray(zeta, dtype=float)
        ke = 0.5 * zeta @ self.mass_matrix(beta) @ zeta
        pe = self.g * (self.m_total * p[2] + (np.asarray(R) @ self.s)[2])
        return ke + pe

    def com(self, R, p):
        """Composite COM [m, world] (eq. 50: equals ``p`` when ``s = 0``)."""
        return np.asarray(p) + np.asarray(R) @ self.s / self.m_total

    def momentum(self, R, p, beta, zeta):
        """Linear momentum and angular momentum about the composite COM, world frame.

        Returns
        -------
        lin : (3,) [kg m/s]
        ang : (3,) [kg m^2/s]
        """
        R = np.asarray(R)
        zeta = np.asarray(zeta, dtype=float)
        pc = self.com(R, p)
        lin = np.zeros(3)
        ang = np.zeros(3)
        for k, (mk, jk, jv, jw, rk) in enumerate(self.jacobians(beta)):
            lin_k = mk * (R @ (jv @ zeta))
            lin += lin_k
            pk = np.zeros(3) if k == 0 else self.p_c[k - 1]
            pos = np.asarray(p) + R @ pk
            ang += np.cross(pos - pc, lin_k) + R @ rk @ (jk @ (jw @ zeta))
        return lin, ang

    # ------------------------------------------------------------------ fast path
    def kernel_constants(self):
        """The constants of :meth:`accel` packed for the compiled kernel (``_physics.c``).

        Returns
        -------
        array.array of 40 float64: ``m_L, s (3), g, J_b (3), p_c1 (3), p_c2 (3), m_1, m_2,
        J_1 (3), J_2 (3), M_ww constant part (xx, yy, zz, xy, xz, yz), J_1yy, J_2yy`` and the
        hinge model ``on, has_range, beta_min, beta_max, k_stop, c_stop, has_friction,
        viscous, coulomb, smoothing`` [kg, kg m, m/s^2, kg m^2, m, rad, N m/rad, N m s/rad,
        N m, rad/s], in the order of the kernel's ``C_*`` indices.
        """
        vals = [self.m_total, *self._s, self.g, *self._jb, *self._pc[0], *self._pc[1],
                *self.m_sub, *self._Jsub[0], *self._Jsub[1], *self._mw, *self._jyy,
                *self._hinge]
        return array.array('d', vals)

    def accel(self, R, beta, zeta, u):
        """``zeta_dot`` (8,) as a list of floats, scalar arithmetic (the integrator's hot path).

        Parameters
        ----------
        R : sequence of 9 floats, row-major body-to-world rotation
        beta : sequence of 2 floats [rad]
        zeta : sequence of 8 floats ``(v_b, omega_b, beta_dot)`` [m/s, rad/s, body frame]
        u : tuple ``(T1, T2, tau1 (3), tau2 (3), f_dist_world (3) or None, tau_dist (3) or
            None)`` [N, N m]

        Notes
        -----
        Rows of eq. 44 (diagonal inertias): ``m_L a - s x alpha = f_v``;
        ``s x a + M_ww alpha + sum J_iyy e2 gamma_i = f_w``; ``J_iyy (alpha_y + gamma_i) = f_bi``
        with ``a = v_dot``, ``alpha = omega_dot``, ``gamma_i = beta_ddot_i`` and
        ``f = Q - C - G``. Eliminating ``gamma`` then ``a`` leaves
        ``(M_ww - sum J_iyy e2 e2^T - hat(s)^T hat(s) / m_L) alpha =
        f_w - e2 sum f_bi - s x f_v / m_L``.
        """
        vx, vy, vz, wx, wy, wz = zeta[0:6]
        t1, t2, tau1, tau2, fd, nd = u
        mL = self.m_total
        sx, sy, sz = self._s
        # gravity in body frame: R^T (0, 0, -g) = -g * third row of R
        g = self.g
        gbx, gby, gbz = -g * R[6], -g * R[7], -g * R[8]
        # f_v = Q_v - C_v - G_v ;  C_v = mL w x v + w x (w x s)
        wxs = (wy * sz - wz * sy, wz * sx - wx * sz, wx * sy - wy * sx)
        fvx = mL * gbx - (mL * (wy * vz - wz * vy) + (wy * wxs[2] - wz * wxs[1]))
        fvy = mL * gby - (mL * (wz * vx - wx * vz) + (wz * wxs[0] - wx * wxs[2]))
        fvz = mL * gbz - (mL * (wx * vy - wy * vx) + (wx * wxs[1] - wy * wxs[0]))
        # f_w starts with gravity moment s x g_b and the body gyroscopic term
        jbx, jby, jbz = self._jb
        fwx = (sy * gbz - sz * gby) - (wy * jbz * wz - wz * jby * wy)
        fwy = (sz * gbx - sx * gbz) - (wz * jbx * wx - wx * jbz * wz)
        fwz = (sx * gby - sy * gbx) - (wx * jby * wy - wy * jbx * wx)
        # the two subplanes (each statement in the order the compiled kernel repeats)
        mwxx = mwzz = mwxz = 0.0
        fb = [0.0, 0.0]
        for k in (0, 1):
            c = math.cos(beta[k])
            sn = math.sin(beta[k])
            px, py, pz = self._pc[k]
            mk = self.m_sub[k]
            ja, jb_, jc = self._Jsub[k]
            bd = zeta[6 + k]
            thrust = t1 if k == 0 else t2
            tx, ty, tz = tau1 if k == 0 else tau2
            # C_w of the translation of body k: p_k x m_k (w x v_k), v_k = v + w x p_k
            vkx = vx + (wy * pz - wz * py)
            vky = vy + (wz * px - wx * pz)
            vkz = vz + (wx * py - wy * px)
            ax = mk * (wy * vkz - wz * vky)
            ay = mk * (wz * vkx - wx * vkz)
            az = mk * (wx * vky - wy * vkx)
            fwx -= py * az - pz * ay
            fwy -= pz * ax - px * az
            fwz -= px * ay - py * ax
            # rotation of subplane k in {S_k}: u = Ry^T w, w_k = (ux, lam, uz), lam = wy + bd
            ux = c * wx - sn * wz
            uz = sn * wx + c * wz
            lam = wy + bd
            # h = J_k alpha_bias + w_k x J_k w_k, alpha_bias = u x (bd e2) = (-uz bd, 0, ux bd)
            hx = -ja * uz * bd + (jc - jb_) * lam * uz
            hy = (ja - jc) * ux * uz
            hz = jc * ux * bd + (jb_ - ja) * ux * lam
            # thrust F_k = T_k (sin, 0, cos) at p_k: Q_v += F_k, Q_w += p_k x F_k
            fx = thrust * sn
            fz = thrust * c
            fvx += fx
            fvz += fz
            # Q_w += Ry tau_k, Q_beta_k = tau_ky; minus the bias Jw_k^T h: Ry (tau_k - h)
            dx = tx - hx
            dy = ty - hy
            dz = tz - hz
            fwx += py * fz + c * dx + sn * dz
            fwy += pz * fx - px * fz + dy
            fwz += -py * fx - sn * dx + c * dz
            fb[k] = dy
            # M_ww contribution of Ry J Ry^T without its yy entry
            mwxx += ja * c * c + jc * sn * sn
            mwzz += ja * sn * sn + jc * c * c
            mwxz += (jc - ja) * sn * c
        fb1, fb2 = fb
        if self._hinge_on:      # the joint torques act on the beta rows only
            fb1 = fb1 + self.hinge_torque(beta[0], zeta[6])
            fb2 = fb2 + self.hinge_torque(beta[1], zeta[7])
        if fd is not None:
            fvx += R[0] * fd[0] + R[3] * fd[1] + R[6] * fd[2]
            fvy += R[1] * fd[0] + R[4] * fd[1] + R[7] * fd[2]
            fvz += R[2] * fd[0] + R[5] * fd[1] + R[8] * fd[2]
        if nd is not None:
            fwx += nd[0]
            fwy += nd[1]
            fwz += nd[2]
        # Schur complement system for alpha
        mxx, myy, mzz, mxy, mxz, myz = self._mw
        ss = sx * sx + sy * sy + sz * sz
        # hat(s)^T hat(s) = |s|^2 I - s s^T
        a11 = mxx + mwxx - (ss - sx * sx) / mL
        a22 = myy - (ss - sy * sy) / mL
        a33 = mzz + mwzz - (ss - sz * sz) / mL
        a12 = mxy + sx * sy / mL
        a13 = mxz + mwxz + sx * sz / mL
        a23 = myz + sy * sz / mL
        b1 = fwx - (sy * fvz - sz * fvy) / mL
        b2 = fwy - fb1 - fb2 - (sz * fvx - sx * fvz) / mL
        b3 = fwz - (sx * fvy - sy * fvx) / mL
        # symmetric 3x3 solve by cofactors
        c11 = a22 * a33 - a23 * a23
        c12 = a13 * a23 - a12 * a33
        c13 = a12 * a23 - a13 * a22
        c22 = a11 * a33 - a13 * a13
        c23 = a12 * a13 - a11 * a23
        c33 = a11 * a22 - a12 * a12
        det = a11 * c11 + a12 * c12 + a13 * c13
        alx = (c11 * b1 + c12 * b2 + c13 * b3) / det
        aly = (c12 * b1 + c22 * b2 + c23 * b3) / det
        alz = (c13 * b1 + c23 * b2 + c33 * b3) / det
        # a = (f_v + s x alpha) / m_L
        ax_ = (fvx + (sy * alz - sz * aly)) / mL
        ay_ = (fvy + (sz * alx - sx * alz)) / mL
        az_ = (fvz + (sx * aly - sy * alx)) / mL
        g1 = fb1 / self._jyy[0] - aly
        g2 = fb2 / self._jyy[1] - aly
        return [ax_, ay_, az_, alx, aly, alz, g1, g2]
