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

import math


def _exp_entries(tx, ty, tz):
    """The 9 entries (row-major) of Rodrigues' ``exp(hat(theta))`` (eq. 20)."""
    t2 = tx * tx + ty * ty + tz * tz
    if t2 < 1e-12:
        a = 1.0 - t2 / 6.0
        b = 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    return (1.0 - b * (ty * ty + tz * tz), -a * tz + b * tx * ty, a * ty + b * tx * tz,
            a * tz + b * tx * ty, 1.0 - b * (tx * tx + tz * tz), -a * tx + b * ty * tz,
            -a * ty + b * tx * tz, a * tx + b * ty * tz, 1.0 - b * (tx * tx + ty * ty))


def expm_so3(tx, ty, tz):
    """Rodrigues ``exp(hat(theta))`` (eq. 20) as 9 floats, row-major."""
    return list(_exp_entries(tx, ty, tz))


def _dexpinv(tx, ty, tz, wx, wy, wz):
    cx = ty * wz - tz * wy
    cy = tz * wx - tx * wz
    cz = tx * wy - ty * wx
    ccx = ty * cz - tz * cy
    ccy = tz * cx - tx * cz
    ccz = tx * cy - ty * cx
    return (wx + 0.5 * cx + ccx / 12.0, wy + 0.5 * cy + ccy / 12.0, wz + 0.5 * cz + ccz / 12.0)


def mul_exp(R, tx, ty, tz):
    """``R exp(hat(theta))`` as 9 floats, row-major (``R``: 9 floats, row-major)."""
    e0, e1, e2, e3, e4, e5, e6, e7, e8 = _exp_entries(tx, ty, tz)
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
    return [r0 * e0 + r1 * e3 + r2 * e6, r0 * e1 + r1 * e4 + r2 * e7, r0 * e2 + r1 * e5 + r2 * e8,
            r3 * e0 + r4 * e3 + r5 * e6, r3 * e1 + r4 * e4 + r5 * e7, r3 * e2 + r4 * e5 + r5 * e8,
            r6 * e0 + r7 * e3 + r8 * e6, r6 * e1 + r7 * e4 + r8 * e7, r6 * e2 + r7 * e5 + r8 * e8]


def _rv(R, vx, vy, vz):
    """``R v`` (3-tuple) for a row-major 3x3 matrix of 9 floats."""
    return (R[0] * vx + R[1] * vy + R[2] * vz, R[3] * vx + R[4] * vy + R[5] * vz,
            R[6] * vx + R[7] * vy + R[8] * vz)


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
    Written out element by element (no per-element loops or comprehensions), each
    expression in the order of the RK4 sums, so the result is bit-for-bit that of the
    loop form.
    """
    z0, z1, z2_, z3_, z4_, z5, z6, z7 = zeta
    b0, b1 = beta
    hh = 0.5 * h
    # stage 1
    a1 = accel(R, beta, zeta, u)
    # stage 2 (th1 = omega_n)
    t2x, t2y, t2z = hh * z3_, hh * z4_, hh * z5
    R2 = mul_exp(R, t2x, t2y, t2z)
    z2 = [z0 + hh * a1[0], z1 + hh * a1[1], z2_ + hh * a1[2], z3_ + hh * a1[3],
          z4_ + hh * a1[4], z5 + hh * a1[5], z6 + hh * a1[6], z7 + hh * a1[7]]
    a2 = accel(R2, [b0 + hh * z6, b1 + hh * z7], z2, u)
    th2 = _dexpinv(t2x, t2y, t2z, z2[3], z2[4], z2[5])
    # stage 3
    t3x, t3y, t3z = hh * th2[0], hh * th2[1], hh * th2[2]
    R3 = mul_exp(R, t3x, t3y, t3z)
    z3 = [z0 + hh * a2[0], z1 + hh * a2[1], z2_ + hh * a2[2], z3_ + hh * a2[3],
          z4_ + hh * a2[4], z5 + hh * a2[5], z6 + hh * a2[6], z7 + hh * a2[7]]
    a3 = accel(R3, [b0 + hh * z2[6], b1 + hh * z2[7]], z3, u)
    th3 = _dexpinv(t3x, t3y, t3z, z3[3], z3[4], z3[5])
    # stage 4
    t4x, t4y, t4z = h * th3[0], h * th3[1], h * th3[2]
    R4 = mul_exp(R, t4x, t4y, t4z)
    z4 = [z0 + h * a3[0], z1 + h * a3[1], z2_ + h * a3[2], z3_ + h * a3[3],
          z4_ + h * a3[4], z5 + h * a3[5], z6 + h * a3[6], z7 + h * a3[7]]
    a4 = accel(R4, [b0 + h * z3[6], b1 + h * z3[7]], z4, u)
    th4 = _dexpinv(t4x, t4y, t4z, z4[3], z4[4], z4[5])
    h6 = h / 6.0
    # position: p_dot = R_stage v_stage (world), weights 1, 2, 2, 1 (0.0 + first term: the
    # loop form's accumulator start, kept for the sign of zero)
    q1 = _rv(R, z0, z1, z2_)
    q2 = _rv(R2, z2[0], z2[1], z2[2])
    q3 = _rv(R3, z3[0], z3[1], z3[2])
    q4 = _rv(R4, z4[0], z4[1], z4[2])
    p_new = [p[0] + h6 * ((((0.0 + q1[0]) + 2.0 * q2[0]) + 2.0 * q3[0]) + q4[0]),
             p[1] + h6 * ((((0.0 + q1[1]) + 2.0 * q2[1]) + 2.0 * q3[1]) + q4[1]),
             p[2] + h6 * ((((0.0 + q1[2]) + 2.0 * q2[2]) + 2.0 * q3[2]) + q4[2])]
    R_new = mul_exp(R, h6 * (z3_ + 2.0 * th2[0] + 2.0 * th3[0] + th4[0]),
                     h6 * (z4_ + 2.0 * th2[1] + 2.0 * th3[1] + th4[1]),
                     h6 * (z5 + 2.0 * th2[2] + 2.0 * th3[2] + th4[2]))
    beta_new = [b0 + h6 * (z6 + 2.0 * z2[6] + 2.0 * z3[6] + z4[6]),
                b1 + h6 * (z7 + 2.0 * z2[7] + 2.0 * z3[7] + z4[7])]
    zeta_new = [z0 + h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
                z1 + h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
                z2_ + h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]),
                z3_ + h6 * (a1[3] + 2.0 * a2[3] + 2.0 * a3[3] + a4[3]),
                z4_ + h6 * (a1[4] + 2.0 * a2[4] + 2.0 * a3[4] + a4[4]),
                z5 + h6 * (a1[5] + 2.0 * a2[5] + 2.0 * a3[5] + a4[5]),
                z6 + h6 * (a1[6] + 2.0 * a2[6] + 2.0 * a3[6] + a4[6]),
                z7 + h6 * (a1[7] + 2.0 * a2[7] + 2.0 * a3[7] + a4[7])]
    return p_new, R_new, beta_new, zeta_new
