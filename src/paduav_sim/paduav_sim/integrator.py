"""Fixed-step Lie-group Runge-Kutta (RKMK4) for the PADUAV plant on R^3 x SO(3) x R^2 x R^8.

The attitude is advanced with the Runge-Kutta-Munthe-Kaas method of order 4: within a step from
``R_n`` every stage writes ``R = R_n exp(hat(theta))`` and integrates the local exponential
coordinate ``theta`` with the classical RK4 tableau, using the right-trivialised
``theta_dot = dexp(theta)^-1 omega`` (conventions: ``dR/dt = R hat(omega)``, eq. 21-23), with
``dexp^-1(theta) w = w + theta x w / 2 + theta x (theta x w) / 12 + O(|theta|^4)`` (enough for
order 4). ``R_{n+1} = R_n exp(hat(theta_{n+1}))`` by Rodrigues (eq. 20), so ``R`` stays on SO(3)
to rounding; no re-orthonormalisation is needed (tests check ``|R^T R - I|`` over long runs).
Everything else (position, joint angles, velocities) uses plain RK4.

The state is kept as flat lists of Python floats (the hot path avoids NumPy call overhead):
``p`` (3) [m, world], ``R`` (9, row-major body-to-world), ``beta`` (2) [rad],
``zeta`` (8) ``(v_b, omega_b, beta_dot)`` [m/s, rad/s; body frame].
"""

from paduav_control.core.so3 import _cross, _exp, _mm, _mv


def expm_so3(tx, ty, tz):
    """Rodrigues ``exp(hat(theta))`` (eq. 20) as 9 floats, row-major (``core.so3._exp``)."""
    return list(_exp((tx, ty, tz)))


def _dexpinv(t, w):
    """``dexp^-1(theta) w = w + theta x w / 2 + theta x (theta x w) / 12`` (order 4)."""
    c = _cross(t, w)
    cc = _cross(t, c)
    return (w[0] + 0.5 * c[0] + cc[0] / 12.0, w[1] + 0.5 * c[1] + cc[1] / 12.0,
            w[2] + 0.5 * c[2] + cc[2] / 12.0)


def mul_exp(R, tx, ty, tz):
    """``R exp(hat(theta))`` as 9 floats, row-major (``R``: 9 floats, row-major)."""
    return list(_mm(R, _exp((tx, ty, tz))))


def _axpy(x, h, k):
    """``x + h k`` element by element (lists of floats)."""
    return [xi + h * ki for xi, ki in zip(x, k)]


def _rk4_sum(k1, k2, k3, k4):
    """``k1 + 2 k2 + 2 k3 + k4`` element by element, summed left to right."""
    return [a + 2.0 * b + 2.0 * c + d for a, b, c, d in zip(k1, k2, k3, k4)]


def rkmk4_step(accel, p, R, beta, zeta, u, h):
    """Advance the plant state by one step ``h`` [s] with inputs ``u`` held constant.

    Parameters
    ----------
    accel : callable ``(R, beta, zeta, u) -> zeta_dot`` (8 floats), e.g.
        :meth:`paduav_sim.dynamics.PaduavDynamics.accel`
    p, R, beta, zeta : lists of floats (3, 9, 2, 8), see the module docstring
    u : inputs passed through to ``accel``
    h : step [s]

    Returns
    -------
    (p, R, beta, zeta) : new lists

    Notes
    -----
    The reference of the compiled kernel ``paduav_sim._physics`` (the same arithmetic in the
    same order, checked bit for bit by ``test_physics_kernel.py``).
    """
    hh = 0.5 * h
    # stage 1 (theta_1 = 0, its rate omega_n)
    a1 = accel(R, beta, zeta, u)
    # stage 2
    t2 = [hh * w for w in zeta[3:6]]
    R2 = mul_exp(R, *t2)
    z2 = _axpy(zeta, hh, a1)
    a2 = accel(R2, _axpy(beta, hh, zeta[6:8]), z2, u)
    th2 = _dexpinv(t2, z2[3:6])
    # stage 3
    t3 = [hh * w for w in th2]
    R3 = mul_exp(R, *t3)
    z3 = _axpy(zeta, hh, a2)
    a3 = accel(R3, _axpy(beta, hh, z2[6:8]), z3, u)
    th3 = _dexpinv(t3, z3[3:6])
    # stage 4
    t4 = [h * w for w in th3]
    R4 = mul_exp(R, *t4)
    z4 = _axpy(zeta, h, a3)
    a4 = accel(R4, _axpy(beta, h, z3[6:8]), z4, u)
    th4 = _dexpinv(t4, z4[3:6])
    h6 = h / 6.0
    # position: p_dot = R_stage v_stage (world); 0.0 + the first term: the loop form's
    # accumulator start, kept for the sign of zero (as in the kernel)
    q1 = [0.0 + x for x in _mv(R, zeta[0:3])]
    p_new = _axpy(p, h6, _rk4_sum(q1, _mv(R2, z2[0:3]), _mv(R3, z3[0:3]), _mv(R4, z4[0:3])))
    R_new = mul_exp(R, *[h6 * x for x in _rk4_sum(zeta[3:6], th2, th3, th4)])
    beta_new = _axpy(beta, h6, _rk4_sum(zeta[6:8], z2[6:8], z3[6:8], z4[6:8]))
    zeta_new = _axpy(zeta, h6, _rk4_sum(a1, a2, a3, a4))
    return p_new, R_new, beta_new, zeta_new
