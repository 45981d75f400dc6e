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


def expm_so3(tx, ty, tz):
    """Rodrigues ``exp(hat(theta))`` (eq. 20) as 9 floats, row-major."""
    t2 = tx * tx + ty * ty + tz * tz
    if t2 < 1e-12:
        a = 1.0 - t2 / 6.0
        b = 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    return [1.0 - b * (ty * ty + tz * tz), -a * tz + b * tx * ty, a * ty + b * tx * tz,
            a * tz + b * tx * ty, 1.0 - b * (tx * tx + tz * tz), -a * tx + b * ty * tz,
            -a * ty + b * tx * tz, a * tx + b * ty * tz, 1.0 - b * (tx * tx + ty * ty)]


def matmul3(a, b):
    """Product of two row-major 3x3 matrices given as 9 floats."""
    return [a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
            a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
            a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
            a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
            a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
            a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            a[6] * b[2] + a[7] * b[5] + a[8] * b[8]]


def _dexpinv(tx, ty, tz, wx, wy, wz):
    cx = ty * wz - tz * wy
    cy = tz * wx - tx * wz
    cz = tx * wy - ty * wx
    ccx = ty * cz - tz * cy
    ccy = tz * cx - tx * cz
    ccz = tx * cy - ty * cx
    return (wx + 0.5 * cx + ccx / 12.0, wy + 0.5 * cy + ccy / 12.0, wz + 0.5 * cz + ccz / 12.0)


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
    """
    # stage 1
    a1 = accel(R, beta, zeta, u)
    v1 = zeta
    th1 = (zeta[3], zeta[4], zeta[5])
    # stage 2
    hh = 0.5 * h
    t2 = (hh * th1[0], hh * th1[1], hh * th1[2])
    R2 = matmul3(R, expm_so3(*t2))
    b2 = [beta[0] + hh * zeta[6], beta[1] + hh * zeta[7]]
    z2 = [zeta[i] + hh * a1[i] for i in range(8)]
    a2 = accel(R2, b2, z2, u)
    th2 = _dexpinv(t2[0], t2[1], t2[2], z2[3], z2[4], z2[5])
    # stage 3
    t3 = (hh * th2[0], hh * th2[1], hh * th2[2])
    R3 = matmul3(R, expm_so3(*t3))
    b3 = [beta[0] + hh * z2[6], beta[1] + hh * z2[7]]
    z3 = [zeta[i] + hh * a2[i] for i in range(8)]
    a3 = accel(R3, b3, z3, u)
    th3 = _dexpinv(t3[0], t3[1], t3[2], z3[3], z3[4], z3[5])
    # stage 4
    t4 = (h * th3[0], h * th3[1], h * th3[2])
    R4 = matmul3(R, expm_so3(*t4))
    b4 = [beta[0] + h * z3[6], beta[1] + h * z3[7]]
    z4 = [zeta[i] + h * a3[i] for i in range(8)]
    a4 = accel(R4, b4, z4, u)
    th4 = _dexpinv(t4[0], t4[1], t4[2], z4[3], z4[4], z4[5])
    h6 = h / 6.0
    # position: p_dot = R_stage v_stage (world)
    pd = [0.0, 0.0, 0.0]
    for Rs, zs, wgt in ((R, v1, 1.0), (R2, z2, 2.0), (R3, z3, 2.0), (R4, z4, 1.0)):
        vx, vy, vz = zs[0], zs[1], zs[2]
        pd[0] += wgt * (Rs[0] * vx + Rs[1] * vy + Rs[2] * vz)
        pd[1] += wgt * (Rs[3] * vx + Rs[4] * vy + Rs[5] * vz)
        pd[2] += wgt * (Rs[6] * vx + Rs[7] * vy + Rs[8] * vz)
    p_new = [p[i] + h6 * pd[i] for i in range(3)]
    th = [h6 * (th1[i] + 2.0 * th2[i] + 2.0 * th3[i] + th4[i]) for i in range(3)]
    R_new = matmul3(R, expm_so3(*th))
    beta_new = [beta[k] + h6 * (v1[6 + k] + 2.0 * z2[6 + k] + 2.0 * z3[6 + k] + z4[6 + k])
                for k in range(2)]
    zeta_new = [zeta[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in range(8)]
    return p_new, R_new, beta_new, zeta_new
