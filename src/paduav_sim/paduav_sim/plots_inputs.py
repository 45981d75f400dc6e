"""Input figures: the inputs, the equivalent wrench and the joints.

Thrusts and torques (Fig. 12), equivalent force and torque (Figs. 13, 14), joints (Figs. 15,
20).
"""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots_signals import actual_wrench  # noqa: E402
from .plots_style import _deg, _finish, _legend, _shade, AXIS_COLORS, SUB_COLORS  # noqa: E402
from .scenario import saturation_masks  # noqa: E402


def _pct(mask):
    return 100.0 * float(np.count_nonzero(mask)) / max(1, len(mask))


def _thrust_panel(run, table, ax, sat):
    t = run.t
    for k in (1, 2):
        m = sat[f'T{k}']
        _shade(ax, t, m, SUB_COLORS[k], label=f'T_{k} at a limit ({_pct(m):.1f} % of steps)',
               rug=1.0 - 0.04 * k)
        ax.plot(t, table[f'T{k}'], color=SUB_COLORS[k], label=f'T_{k}')
    for y in (0.0, run.thrust_max):
        ax.axhline(y, color='0.3', ls='--', lw=0.8)
    ax.plot([], [], color='0.3', ls='--', lw=0.8, label=f'limits 0, {run.thrust_max:g} N')
    ax.set_ylabel('thrust [N]')
    _legend(ax)


def plot_inputs(run, table, out_dir, files):
    """``inputs.png`` (Fig. 12): thrust and torque of each quadrotor, limits and saturation."""
    t = run.t
    sat = saturation_masks(table, run.thrust_max, run.torque_max)
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    _thrust_panel(run, table, axes[0], sat)
    for k, ax in ((1, axes[1]), (2, axes[2])):
        for j, c in enumerate('xyz'):
            m = sat[f'tau{k}_{c}']
            _shade(ax, t, m, AXIS_COLORS[c], rug=1.0 - 0.04 * (j + 1))
            ax.plot(t, table[f'tau{k}_{c}'], color=AXIS_COLORS[c], lw=0.8,
                    label=f'tau_{k}{c}: limit +-{run.torque_max[j]:g}, '
                    f'at it {_pct(m):.1f} %')
            if j == 1 or run.torque_max[j] != run.torque_max[1]:
                for s in (-1.0, 1.0):
                    ax.axhline(s * run.torque_max[j], color=AXIS_COLORS[c], ls='--', lw=0.8)
        ax.set_ylabel(f'torque {k} [N m]')
        _legend(ax, title='shaded and ticked: at the limit')
    _finish(run, fig, axes, 'Control inputs of each quadrotor (torques in the subplane frames)',
            out_dir, 'inputs.png', files)


def plot_wrench(run, table, out_dir, files):
    """``equivalent_force.png`` (Fig. 13), ``equivalent_torque.png`` (Fig. 14)."""
    t = run.t
    force, torque = actual_wrench(table, run.arm_length, run.mass_total, run.gravity)
    for name, key, unit, actual, what in (
            ('equivalent_force.png', 'F', 'N', force,
             'Equivalent force, world, net of gravity: F_ext,d desired vs made by the rotors'),
            ('equivalent_torque.png', 'taub', 'N m', torque,
             'Equivalent torque on the body, body frame: tau_b,d desired vs made (eq. 45)')):
        if key + '_x' not in table:
            continue
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for ax, (i, c) in zip(axes, enumerate('xyz')):
            ax.plot(t, table[f'{key}_{c}'], '--', color='k', lw=0.8,
                    label=f'{key}_{c} desired')
            ax.plot(t, actual[:, i], color=AXIS_COLORS[c], lw=1.0, label=f'{key}_{c} actual')
            ax.set_ylabel(f'{c} [{unit}]')
            _legend(ax)
        _finish(run, fig, axes, what, out_dir, name, files,
                note='actual: eq. 45 from the held thrusts and torques, the true joint '
                 'angles and attitude' + (' (F = R F_b - m_L g e3)' if key == 'F' else ''))


def plot_joints(run, table, out_dir, files):
    """``joints.png`` (Figs. 15, 20): beta_i and beta_i,d in degrees, and their error."""
    t = run.t
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, ax in ((1, axes[0]), (2, axes[1])):
        ax.plot(t, _deg(table[f'beta{k}']), color=SUB_COLORS[k], label=f'beta_{k} actual')
        ax.plot(t, _deg(table[f'beta{k}_d']), '--', color='k', lw=1.0,
                label=f'beta_{k},d desired')
        ax.set_ylabel(f'beta_{k} [deg]')
    for k in (1, 2):
        axes[2].plot(t, _deg(table[f'beta{k}'] - table[f'beta{k}_d']), color=SUB_COLORS[k],
                     lw=1.0, label=f'beta_{k} - beta_{k},d')
    axes[2].set_ylabel('error [deg]')
    for ax in axes:
        _legend(ax)
    _finish(run, fig, axes, 'Joint angles (rotation of each quadrotor about body +y)', out_dir,
            'joints.png', files)
