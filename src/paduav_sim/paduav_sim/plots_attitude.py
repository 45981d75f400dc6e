"""Attitude figures: hinge and ZYX Euler angles, attitude error, quaternions.

Hinge angles (regular at the vertical), Euler angles (Fig. 9), attitude error (Figs. 10, 19),
quaternions (Figs. 11, 18).
"""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MultipleLocator  # noqa: E402
import numpy as np  # noqa: E402

from .plots_signals import _quats, attitude_error_vectors, euler_angles  # noqa: E402
from .plots_style import (  # noqa: E402
    _deg,
    _finish,
    _hinge_deg,
    _legend,
    _ref_deg,
    _shade,
    _signals,
    AXIS_COLORS,
    EULER_SINGULAR_DEG,
)


def plot_attitude(run, table, out_dir, files):
    """``attitude.png``: hinge angles (regular at the vertical) and the body-x error."""
    t = run.t
    th, ph, ps = _hinge_deg(_quats(table))
    th_d, ph_d, ps_d = _hinge_deg(_quats(table, '_d'))
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    _signals(axes[0], t, th, th_d, _ref_deg(table, 'theta_ref'), 'pitch theta [deg]')
    axes[0].yaxis.set_major_locator(MultipleLocator(90.0 if np.nanmax(np.abs(th)) > 95 else 30.0))
    _signals(axes[1], t, ps, ps_d, _ref_deg(table, 'psi_ref'), 'heading psi [deg]')
    _signals(axes[2], t, ph, ph_d, None, 'bank phi [deg]')
    axes[3].plot(t, _deg(table['x_axis_err']), color='tab:red',
                 label='body x axis vs reference')
    axes[3].set_ylabel('x-axis error [deg]')
    _legend(axes[3])
    _finish(run, fig, axes, 'Attitude in hinge angles: R = Rz(psi) Rx(phi) Ry(theta)',
            out_dir, 'attitude.png', files,
            note='theta: pitch about the hinge (body y) axis, the angle of the body x '
             'axis below the horizontal; 90 deg = vertical configuration (body x down).\n'
             'psi: heading of the hinge axis; phi: its bank. Regular at the vertical (singular '
             'only if the hinge axis were vertical, |phi| = 90 deg), unlike ZYX Euler angles.')


def plot_euler(run, table, out_dir, files):
    """``attitude_euler.png`` (Fig. 9): ZYX Euler angles in degrees, singular band shaded."""
    t = run.t
    eul = _deg(euler_angles(_quats(table)))
    eul_d = _deg(euler_angles(_quats(table, '_d')))
    with np.errstate(invalid='ignore'):
        near = (np.abs(eul[:, 1]) > EULER_SINGULAR_DEG) | \
            (np.abs(eul_d[:, 1]) > EULER_SINGULAR_DEG)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ('roll', 'pitch', 'yaw'))):
        _shade(ax, t, near, 'gold', alpha=0.35,
               label=f'|pitch| > {EULER_SINGULAR_DEG:g} deg: ZYX near-singular')
        ref = {'pitch': 'theta_ref', 'yaw': 'psi_ref'}.get(name)
        _signals(ax, t, eul[:, i], eul_d[:, i], _ref_deg(table, ref) if ref else None,
                 f'{name} [deg]')
    _finish(run, fig, axes, 'Attitude, ZYX Euler angles R = Rz(yaw) Ry(pitch) Rx(roll)',
            out_dir, 'attitude_euler.png', files,
            note='ZYX Euler angles are singular at pitch = +-90 deg (gimbal lock, '
             'shaded): there roll and yaw are not defined, only their sum or difference,\n'
             'so both may jump by 180 deg while the vehicle moves smoothly. That is the '
             'representation, not the vehicle: see attitude.png (hinge angles).',
             color='darkgoldenrod')


def plot_attitude_error(run, table, out_dir, files):
    """``attitude_error.png`` (Figs. 10, 19): xi_e = log(R_d^T R) and |xi_e| in degrees."""
    t = run.t
    xi = _deg(attitude_error_vectors(_quats(table), _quats(table, '_d')))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for i, c in enumerate('xyz'):
        ax.plot(t, xi[:, i], color=AXIS_COLORS[c], lw=1.0, label=f'xi_e,{c} (body)')
    ax.plot(t, np.linalg.norm(xi, axis=1), 'k', lw=1.2, label='|xi_e| (geodesic)')
    ax.set_ylabel('[deg]')
    _legend(ax)
    _finish(run, fig, ax, 'Attitude error xi_e = log(R_d^T R) (R_d from the allocation)',
            out_dir, 'attitude_error.png', files)


def plot_quaternion(run, table, out_dir, files):
    """``attitude_quaternion.png`` (Figs. 11, 18): q and q_d, (x, y, z, w) body to world."""
    t = run.t
    q, q_d = _quats(table), _quats(table, '_d')
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for i, (ax, c) in enumerate(zip(axes, 'xyzw')):
        ax.plot(t, q[:, i], label=f'q_{c} actual')
        ax.plot(t, q_d[:, i], '--', color='k', lw=1.0, label=f'q_{c},d desired')
        ax.set_ylabel(f'q_{c}')
        _legend(ax)
    _finish(run, fig, axes, 'Attitude quaternion (x, y, z, w), body to world', out_dir,
            'attitude_quaternion.png', files)
