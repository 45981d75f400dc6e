"""Force management at large attitude and joint errors (an extension beyond the paper).

The paper's allocation (eqs. 31-35) expresses the desired force in the DESIRED body frame,
``F0 = R_0,d^T F``, and Algorithm 1 turns its x and z components into thrusts and joint angles.
While the measured attitude ``R`` is far from ``R_0,d`` that force is produced along the wrong
axes: full hover thrust pushes the vehicle sideways while the attitude loop catches up.

Two projections, each the part of the demand the current configuration can make
(docs/conventions.md, "Force management"):

1. :func:`manage_force`. The subplane thrusts lie in the body x-z plane for any joint angles,
   so the forces the MEASURED attitude can make are that plane. The desired world force
   ``R_0,d F0`` is expressed in the measured body frame, ``f = R^T R_0,d F0``, and its body-y
   part dropped: ``F0' = (f_x, 0, f_z)``, the orthogonal projection onto the plane (the closest
   producible force). With ``R = R_0,d`` it is ``F0`` itself (``F0_y = 0`` by construction).
   Then attitude first: while the attitude error angle ``e = angle(R^T R_0,d)`` is large the
   force is scaled by ``s(e)``: 1 up to ``e_lo``, ``s_min`` from ``e_hi`` on, a cosine blend
   between (continuous, monotone).
2. :func:`project_thrust`. Each subplane's thrust acts along its own z axis at the MEASURED
   joint angle ``beta``, while Algorithm 1 planned it at ``beta_d``; the useful part of
   ``T`` along the planned direction is ``T cos(beta - beta_d)``, clipped at 0 (no thrust
   while the joint is more than 90 deg from its target).
"""

import math

from .so3 import _mtv, _mv

_PI = math.pi


def taper(e, e_lo, e_hi, s_min):
    """Scale ``s(e)`` [-]: 1 for ``e <= e_lo``, ``s_min`` for ``e >= e_hi``, cosine between.

    Parameters
    ----------
    e : float, error angle [rad] >= 0
    e_lo, e_hi : float, taper start and end [rad], 0 <= e_lo < e_hi
    s_min : float, scale at and beyond e_hi, in [0, 1]
    """
    if e <= e_lo:
        return 1.0
    if e >= e_hi:
        return s_min
    u = (e - e_lo) / (e_hi - e_lo)
    return s_min + (1.0 - s_min) * 0.5 * (1.0 + math.cos(_PI * u))


def manage_force(F0, R, R0d, e_lo, e_hi, s_min):
    """Desired force projected onto the measured body x-z plane, tapered by the attitude error.

    Parameters
    ----------
    F0 : 3-sequence, desired force in the desired body frame R_0,d [N]
    R : 9-sequence, measured body-to-world rotation, row-major
    R0d : 9-sequence, desired body-to-world rotation R_0,d, row-major
    e_lo, e_hi, s_min : see :func:`taper` [rad, rad, -]

    Returns
    -------
    F0_cmd : 3-tuple, commanded force in the MEASURED body frame, y component 0 [N]
    scale : float, s(e) [-]
    e : float, attitude error angle angle(R^T R_0,d) [rad], in [0, pi]
    """
    bx, _, bz = _mtv(R, _mv(R0d, F0))       # f = R^T (R_0,d F0), measured body frame
    e = attitude_error_angle(R, R0d)
    s = taper(e, e_lo, e_hi, s_min)
    return (s * bx, 0.0, s * bz), s, e


def attitude_error_angle(R, R0d):
    """Geodesic angle of ``R^T R_0,d`` [rad] in [0, pi], from its trace (flat row-major)."""
    tr = sum([a * b for a, b in zip(R, R0d)])       # trace(R^T R0d) = sum_ij R_ij R0d_ij
    return math.acos(max(-1.0, min(1.0, 0.5 * (tr - 1.0))))


def project_thrust(T, beta, beta_d):
    """Part of a planned thrust the joint's measured angle makes along the planned direction.

    Parameters
    ----------
    T : float, planned thrust [N] >= 0
    beta, beta_d : float, measured and planned joint angle [rad] (any branch: the cosine is
        2 pi periodic)

    Returns
    -------
    float, ``T max(0, cos(beta - beta_d))`` [N]
    """
    c = math.cos(beta - beta_d)
    return T * c if c > 0.0 else 0.0
