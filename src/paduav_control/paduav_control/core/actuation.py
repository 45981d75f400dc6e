"""Forward actuation map of the PADUAV, eq. 45 (written once; the simulator uses it too).

Body frame FLU; subplane i sits at ``p_ci = (+d, 0, 0)`` for i = 1 and ``(-d, 0, 0)`` for i = 2,
``R_body_subplane_i = Ry(beta_i)``, thrust ``T_i`` along the subplane +z, subplane torque
``tau_i`` in {S_i}. Re-derived by virtual power (docs/conventions.md):

* ``F_b = sum_i T_i (sin beta_i, 0, cos beta_i)``;
* ``tau_b,y = d (T_2z - T_1z)`` (``p_c1 x F_1 + p_c2 x F_2``);
* ``(tau_b,x, tau_b,z) = A (tau_1x, tau_2x, tau_1z, tau_2z)`` with
  ``A = [[c1, c2, s1, s2], [-s1, -s2, c1, c2]]`` (x and z rows of ``Ry(beta_i) tau_i``, eq. 63).

That is the wrench in the coordinates ``(omega_b, lambda_i = omega_b,y + beta_dot_i)`` of
eq. 45, where ``tau_iy`` is the joint input ``n_iy`` and does not act on the body's y row. In the
coordinates ``(omega_b, beta_dot_i)`` the body y row also receives ``tau_1y + tau_2y``
(``include_joint_torque=True``).
"""

import math

import numpy as np


def body_wrench(T, beta, tau_sub, arm_length, include_joint_torque=False):
    """Equivalent body force and torque of the two subplanes (eq. 45).

    Parameters
    ----------
    T : (2,) thrusts T_1, T_2 [N]
    beta : (2,) joint angles [rad]
    tau_sub : (2, 3) subplane torques (tau_ix, tau_iy, tau_iz) [N m, subplane FLU]
    arm_length : float, d = p_ix [m]
    include_joint_torque : bool
        Add ``tau_1y + tau_2y`` to the body y torque (generalised force on omega_b in the
        (omega_b, beta_dot) coordinates) instead of the eq. 45 (lambda) form.

    Returns
    -------
    F_b : (3,) [N, body FLU], F_b,y = 0
    tau_b : (3,) [N m, body FLU]
    """
    d = float(arm_length)
    t1, t2 = float(T[0]), float(T[1])
    c1, s1 = math.cos(beta[0]), math.sin(beta[0])
    c2, s2 = math.cos(beta[1]), math.sin(beta[1])
    tau_sub = np.asarray(tau_sub, dtype=float)
    t1x, t1y, t1z = tau_sub[0]
    t2x, t2y, t2z = tau_sub[1]
    fx = t1 * s1 + t2 * s2
    fz = t1 * c1 + t2 * c2
    tx = c1 * t1x + c2 * t2x + s1 * t1z + s2 * t2z
    tz = -s1 * t1x - s2 * t2x + c1 * t1z + c2 * t2z
    ty = d * (t2 * c2 - t1 * c1)
    if include_joint_torque:
        ty += t1y + t2y
    return np.array([fx, 0.0, fz]), np.array([tx, ty, tz])


def allocation_matrix(beta):
    """Matrix A (2, 4) of eq. 63 mapping (tau_1x, tau_2x, tau_1z, tau_2z) to (tau_b,x, tau_b,z).

    ``A A^T = 2 I`` for every beta, hence ``A^+ = A^T / 2``.
    """
    c1, s1 = math.cos(beta[0]), math.sin(beta[0])
    c2, s2 = math.cos(beta[1]), math.sin(beta[1])
    return np.array([[c1, c2, s1, s2], [-s1, -s2, c1, c2]])
