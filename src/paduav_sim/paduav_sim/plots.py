"""Plots equivalent to the paper's Figures 8-20, from a trajectory table.

The table is a dict of column name -> (N,) array with the columns of ``trajectory.csv``
(see :mod:`paduav_sim.scenario`); :func:`read_table` loads one from CSV, and a table built from a
recorded bag with the same columns plots the same way. Matplotlib with the Agg backend.
"""

import csv
import os

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from paduav_control.core import so3  # noqa: E402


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


def euler_angles(q):
    """ZYX Euler angles (N, 3) (roll, pitch, yaw) [rad] of quaternions (N, 4)."""
    return np.array([so3.matrix_to_euler_zyx(so3.quat_to_matrix(x)) for x in q]).reshape(-1, 3)


def attitude_error_vectors(q, q_d):
    """``xi_e = log(R_d^T R)`` (N, 3) [rad] (principal branch)."""
    out = []
    for a, b in zip(q, q_d):
        out.append(so3.log_so3(so3.quat_to_matrix(b).T @ so3.quat_to_matrix(a)))
    return np.array(out).reshape(-1, 3)


def _save(fig, out_dir, name, files):
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    files.append(path)


def _tracking(t, rows, title, figsize, out_dir, name, files, extra=None):
    """One figure of stacked axes, each an actual signal and its desired one (dashed).

    ``rows``: ``(actual, desired, label, desired label, y label)`` per axis; ``extra``: axis
    index -> ``(signal, style, label)`` of one more line on that axis.
    """
    fig, axes = plt.subplots(len(rows), 1, figsize=figsize, sharex=True)
    for i, (ax, (y, y_d, label, label_d, ylabel)) in enumerate(zip(axes, rows)):
        ax.plot(t, y, label=label)
        ax.plot(t, y_d, '--', label=label_d)
        if extra and i in extra:
            y_x, style, label_x = extra[i]
            ax.plot(t, y_x, style, label=label_x)
        ax.set_ylabel(ylabel)
    _finish(fig, axes, title, out_dir, name, files)


def _finish(fig, axes, title, out_dir, name, files):
    """Legend and grid on every axis, the title on top, the time label below; save."""
    for ax in axes:
        ax.legend(loc='best')
        ax.grid(True)
    axes[0].set_title(title)
    axes[-1].set_xlabel('t [s]')
    _save(fig, out_dir, name, files)


def plot_all(table, out_dir, title=''):
    """Write every figure into ``out_dir``; returns the list of PNG paths.

    Files: ``position.png`` (Figs. 8, 17), ``attitude_euler.png`` (Fig. 9),
    ``attitude_error.png`` (Figs. 10, 19), ``attitude_quaternion.png`` (Figs. 11, 18),
    ``inputs.png`` (Fig. 12), ``equivalent_force.png`` (Fig. 13),
    ``equivalent_torque.png`` (Fig. 14), ``joints.png`` (Figs. 15, 20), ``path_3d.png``
    (Fig. 16).
    """
    os.makedirs(out_dir, exist_ok=True)
    files = []
    t = table['t']
    if t.size == 0:
        return files
    tag = f' ({title})' if title else ''

    _tracking(t, [(table['p' + c], table['p' + c + '_d'], f'p_{c}', f'p_{c},d', f'{c} [m]')
                  for c in 'xyz'], 'Position of the body centre (world ENU)' + tag,
              (8, 7), out_dir, 'position.png', files)

    q = _quats(table)
    q_d = _quats(table, '_d')
    eul = euler_angles(q)
    eul_d = euler_angles(q_d)
    extra = {1: (table['theta_ref'], ':', 'pitch reference')} if 'theta_ref' in table else {}
    _tracking(t, [(eul[:, i], eul_d[:, i], name, name + ' desired (allocation)', f'{name} [rad]')
                  for i, name in enumerate(('roll', 'pitch', 'yaw'))],
              'Attitude, ZYX Euler angles' + tag, (8, 7), out_dir, 'attitude_euler.png', files,
              extra)

    xi = attitude_error_vectors(q, q_d)
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, c in enumerate('xyz'):
        ax.plot(t, xi[:, i], label=f'xi_e,{c}')
    ax.plot(t, np.linalg.norm(xi, axis=1), 'k', lw=0.8, label='|xi_e|')
    ax.set_ylabel('[rad]')
    _finish(fig, [ax], 'Attitude error xi_e = log(R_d^T R)' + tag, out_dir,
            'attitude_error.png', files)

    _tracking(t, [(q[:, i], q_d[:, i], f'q_{c}', f'q_{c},d', f'q_{c}')
                  for i, c in enumerate('xyzw')],
              'Attitude quaternion (x, y, z, w), body to world' + tag, (8, 8), out_dir,
              'attitude_quaternion.png', files)

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    axes[0].plot(t, table['T1'], label='T_1')
    axes[0].plot(t, table['T2'], label='T_2')
    axes[0].set_ylabel('thrust [N]')
    for k, ax in ((1, axes[1]), (2, axes[2])):
        for c in 'xyz':
            ax.plot(t, table[f'tau{k}_{c}'], label=f'tau_{k}{c}')
        ax.set_ylabel(f'torque {k} [N m]')
    _finish(fig, axes, 'Control inputs of each quadrotor (subplane frames)' + tag, out_dir,
            'inputs.png', files)

    for name, key, unit, what in (
            ('equivalent_force.png', 'F', 'N', 'Equivalent desired force (world)'),
            ('equivalent_torque.png', 'taub', 'N m', 'Equivalent torque on the body (body)')):
        if key + '_x' not in table:
            continue
        fig, ax = plt.subplots(figsize=(8, 4))
        for c in 'xyz':
            ax.plot(t, table[f'{key}_{c}'], label=f'{key}_{c}')
        ax.set_ylabel(f'[{unit}]')
        _finish(fig, [ax], what + tag, out_dir, name, files)

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, ax in ((1, axes[0]), (2, axes[1])):
        ax.plot(t, table[f'beta{k}'], label=f'beta_{k}')
        ax.plot(t, table[f'beta{k}_d'], '--', label=f'beta_{k},d')
        ax.set_ylabel('[rad]')
    for k in (1, 2):
        axes[2].plot(t, table[f'beta{k}'] - table[f'beta{k}_d'], label=f'beta_{k} - beta_{k},d')
    axes[2].set_ylabel('error [rad]')
    _finish(fig, axes, 'Joint angles' + tag, out_dir, 'joints.png', files)

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    ax.plot(table['px'], table['py'], table['pz'], label='actual')
    ax.plot(table['px_d'], table['py_d'], table['pz_d'], '--', label='desired')
    pts = np.stack([table['px'], table['py'], table['pz'],
                    table['px_d'], table['py_d'], table['pz_d']])
    pts = pts[:, np.all(np.isfinite(pts), axis=0)]
    if pts.size:
        lo = np.minimum(pts[0:3].min(axis=1), pts[3:6].min(axis=1))
        hi = np.maximum(pts[0:3].max(axis=1), pts[3:6].max(axis=1))
        half = max(0.5 * float(np.max(hi - lo)), 0.05)
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - half, mid[0] + half)   # equal scales: a circle looks round
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_title('Path of the body centre' + tag)
    ax.legend(loc='best')
    _save(fig, out_dir, 'path_3d.png', files)
    return files
