"""Body roll and yaw torque -> subplane torques (eq. 63), with roll before yaw at the limits.

Forward map (docs/conventions.md, "Thrust allocation"): subplane ``i`` turned by ``beta_i``
about body y adds ``(c_i tau_ix + s_i tau_iz, -s_i tau_ix + c_i tau_iz)`` to the body torque
``(tau_b,x, tau_b,z)`` (``c_i, s_i = cos, sin beta_i``). Eq. 63 is its minimum-norm inverse,
each subplane taking half::

    tau_ix = (c_i tau_b,x - s_i tau_b,z) / 2,    tau_iz = (s_i tau_b,x + c_i tau_b,z) / 2

(``A^+ = A^T / 2``, exact since ``A A^T = 2 I``). The paper evaluates it at the commanded
``beta_d``; with ``control.torque_at_measured_joints`` the caller passes the measured joint
angles instead, where the subplanes actually are (as ``thrust_projection`` does for thrust).

Limits (``control.torque_priority``, an extension beyond the paper). A quadrotor's yaw torque
(rotor drag, ``|tau_iz| <= 0.5`` N m) is a quarter of its roll torque (``|tau_ix| <= 2``). Eq. 63
followed by a clip per axis changes the direction of the body torque: with ``beta`` away from
0 a large yaw demand saturates ``tau_iz`` while its share of ``tau_ix`` stays, which turns into
a ROLL torque of the wrong sign (measured: a 60 deg roll start with 1.7 rad/s of yaw rate never
levels and diverges). Here the demand is scaled instead, roll first: ``(mu tau_b,x,
lambda tau_b,z)`` with the largest ``lambda`` in [0, 1] that keeps all four subplane torques
within their limits at ``mu = 1``; when the roll demand alone does not fit, ``mu`` is the
largest that fits with no yaw and ``lambda`` the largest at that ``mu``. Each constraint
``|u_k + lambda v_k| <= L_k`` is an interval of ``lambda``, so both scales are closed forms.
The body torque produced is then exactly ``(mu tau_b,x, lambda tau_b,z)``: no axis changes sign
or leaks into the other. Within the limits, ``mu = lambda = 1``: eq. 63 unchanged.
"""

import math


def _largest_scale(u, v, limits):
    """Largest ``s`` in [0, 1] with ``|u_k + s v_k| <= L_k`` for every k, or None (sequences)."""
    lo, hi = 0.0, 1.0
    for uk, vk, lk in zip(u, v, limits):
        if vk == 0.0:
            if abs(uk) > lk:
                return None
            continue
        a, b = (-lk - uk) / vk, (lk - uk) / vk
        if a > b:
            a, b = b, a
        lo, hi = max(lo, a), min(hi, b)
    return hi if lo <= hi else None


def split_torque(tbx, tbz, beta, limits=None):
    """Subplane torques of eq. 63 at the joint angles ``beta``, roll first within ``limits``.

    Parameters
    ----------
    tbx, tbz : float, desired body roll and yaw torque tau_b,x, tau_b,z [N m, body FLU]
    beta : 2-sequence, joint angles [rad] at which the map is evaluated
    limits : (L_x, L_z) or None, subplane torque limits |tau_ix| <= L_x, |tau_iz| <= L_z
        [N m] (> 0); None: eq. 63 as it is (the caller clips)

    Returns
    -------
    tau_x : 2-tuple, tau_1x, tau_2x [N m, subplane FLU]
    tau_z : 2-tuple, tau_1z, tau_2z [N m]
    scale : (mu, lambda), the roll and yaw scales [-] (1.0, 1.0 within the limits)
    """
    c1, s1 = math.cos(beta[0]), math.sin(beta[0])
    c2, s2 = math.cos(beta[1]), math.sin(beta[1])
    mu = lam = 1.0
    if limits is not None:
        lx, lz = limits
        lim = (lx, lx, lz, lz)
        roll = (0.5 * c1 * tbx, 0.5 * c2 * tbx, 0.5 * s1 * tbx, 0.5 * s2 * tbx)   # per unit mu
        yaw = (-0.5 * s1 * tbz, -0.5 * s2 * tbz, 0.5 * c1 * tbz, 0.5 * c2 * tbz)   # per lambda
        got = _largest_scale(roll, yaw, lim)
        if got is None:         # the roll demand alone exceeds a limit: scale it, yaw 0
            mu = _largest_scale((0.0,) * 4, roll, lim)
            mu = 0.0 if mu is None else mu
            got = _largest_scale(tuple(mu * r for r in roll), yaw, lim)
        lam = 0.0 if got is None else got
    rx, rz = mu * tbx, lam * tbz
    tau_x = (0.5 * (c1 * rx - s1 * rz), 0.5 * (c2 * rx - s2 * rz))
    tau_z = (0.5 * (s1 * rx + c1 * rz), 0.5 * (s2 * rx + c2 * rz))
    return tau_x, tau_z, (mu, lam)
