"""The run table and the signals derived from it for the figures.

Reading ``trajectory.csv``, Euler and hinge angles, attitude error vectors and the actual
equivalent wrench.
"""

import csv

import numpy as np

from paduav_control.core import so3
from paduav_control.core.actuation import body_wrench


def read_table(path):
    """Read ``trajectory.csv`` into a dict of float arrays (one per column)."""
    with open(path, 'r', encoding='utf-8', newline='') as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader], dtype=float)
    if rows.size == 0:
        rows = np.zeros((0, len(header)))
    return {name: rows[:, i] for i, name in enumerate(header)}


def _quats(table, suffix=''):
    return np.stack([table['q' + c + suffix] for c in 'xyzw'], axis=1)


def _matrices(q):
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) (x, y, z, w); NaN rows stay NaN."""
    out = np.full((len(q), 3, 3), np.nan)
    for i, x in enumerate(q):
        if np.all(np.isfinite(x)):
            out[i] = so3.quat_to_matrix(x)
    return out


def euler_angles(q):
    """ZYX Euler angles (N, 3) (roll, pitch, yaw) [rad] of quaternions (N, 4)."""
    out = np.full((len(q), 3), np.nan)
    for i, x in enumerate(q):
        if np.all(np.isfinite(x)):
            out[i] = so3.matrix_to_euler_zyx(so3.quat_to_matrix(x))
    return out


def hinge_angles(R):
    """Hinge angles (N, 3) ``(theta, phi, psi)`` [rad] of rotations (N, 3, 3), body to world.

    ``R = Rz(psi) Rx(phi) Ry(theta)``: ``psi`` is the heading of the hinge (body y) axis
    ``y_b = R e2`` (``psi = atan2(-y_b,x, y_b,y)``, the yaw when the body is not banked),
    ``phi = asin(y_b,z)`` its bank above the horizontal, and ``theta`` the pitch about it,
    the angle of the body x axis below the horizontal heading direction
    ``h = (cos psi, sin psi, 0)``: ``theta = atan2(h . R e3, h . R e1)``, in (-pi, pi];
    90 deg is the vertical configuration (body x down). The chart is singular only where the
    hinge axis is vertical (``|phi| = pi/2``), which the PADUAV never approaches, and regular
    through pitch 90 deg where ZYX Euler angles lose roll and yaw. For ``phi = 0`` it equals
    ZYX yaw and pitch wherever those are defined.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    y = R[:, :, 1]
    phi = np.arcsin(np.clip(y[:, 2], -1.0, 1.0))
    psi = np.arctan2(-y[:, 0], y[:, 1])
    h0, h1 = np.cos(psi), np.sin(psi)
    theta = np.arctan2(h0 * R[:, 0, 2] + h1 * R[:, 1, 2], h0 * R[:, 0, 0] + h1 * R[:, 1, 0])
    return np.stack([theta, phi, psi], axis=1)


def attitude_error_vectors(q, q_d):
    """``xi_e = log(R_d^T R)`` (N, 3) [rad] (principal branch); NaN where q_d is unknown."""
    out = np.full((len(q), 3), np.nan)
    for i, (a, b) in enumerate(zip(q, q_d)):
        if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
            out[i] = so3.log_so3(so3.quat_to_matrix(b).T @ so3.quat_to_matrix(a))
    return out


def actual_wrench(table, arm_length, mass_total, gravity):
    """Equivalent force (world, net of gravity) and torque (body) the rotors actually made.

    From the held commands ``T_i``, ``tau_i`` and the true joint angles and attitude: the
    body wrench of eq. 45 (:func:`paduav_control.core.actuation.body_wrench`, eq. 45 form
    without the joint torques), then ``F = R F_b - m_L g e3`` [N, world] and ``tau_b``
    [N m, body] (N, 3) each, comparable with the desired ``F_*`` and ``taub_*`` columns.
    """
    n = len(table['t'])
    force = np.full((n, 3), np.nan)
    torque = np.full((n, 3), np.nan)
    Rs = _matrices(_quats(table))
    for i in range(n):
        T = (table['T1'][i], table['T2'][i])
        beta = (table['beta1'][i], table['beta2'][i])
        tau = [[table[f'tau{k}_{c}'][i] for c in 'xyz'] for k in (1, 2)]
        if not (np.all(np.isfinite(T)) and np.all(np.isfinite(beta)) and
                np.all(np.isfinite(tau)) and np.all(np.isfinite(Rs[i]))):
            continue
        F_b, tau_b = body_wrench(T, beta, tau, arm_length)
        force[i] = Rs[i] @ F_b - np.array([0.0, 0.0, mass_total * gravity])
        torque[i] = tau_b
    return force, torque
