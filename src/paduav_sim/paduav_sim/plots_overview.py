"""The one-page overview of a run: the key signals with its summary numbers."""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots_inputs import _thrust_panel  # noqa: E402
from .plots_signals import _quats  # noqa: E402
from .plots_style import (  # noqa: E402
    _deg,
    _hinge_deg,
    _legend,
    _ref_deg,
    _save,
    _shade,
    _signals,
    AXIS_COLORS,
    SUB_COLORS,
)
from .scenario import saturation_masks  # noqa: E402


def plot_overview(run, table, out_dir, files):
    """``overview.png``: one page of the key signals of the run, with its summary numbers."""
    t = run.t
    s = run.summary
    fig, axes = plt.subplots(3, 2, figsize=(14, 10), sharex=True)
    th, _, _ = _hinge_deg(_quats(table))
    th_d, _, _ = _hinge_deg(_quats(table, '_d'))
    ax = axes[0, 0]
    _signals(ax, t, th, th_d, _ref_deg(table, 'theta_ref'), 'pitch about hinge [deg]',
             'desired')
    ax.set_title('Body pitch (90 deg = vertical, body x down)')
    ax = axes[0, 1]
    ax.plot(t, _deg(table['x_axis_err']), color='tab:red', label='body x axis vs reference')
    ax.plot(t, _deg(table['att_err']), color='k', lw=1.0, label='|xi_e| vs allocation R_d')
    ax.set_ylabel('attitude error [deg]')
    ax.set_title('Attitude errors')
    _legend(ax)
    ax = axes[1, 0]
    for c in 'xyz':
        ax.plot(t, table['p' + c] - table['p' + c + '_d'], color=AXIS_COLORS[c], lw=1.0,
                label=f'p_{c} - p_{c},d')
    ax.plot(t, table['pos_err'], color='k', lw=1.2, label='|p - p_d|')
    ax.set_ylabel('position error [m]')
    ax.set_title('Position error (world ENU)')
    _legend(ax)
    ax = axes[1, 1]
    for k in (1, 2):
        ax.plot(t, _deg(table[f'beta{k}']), color=SUB_COLORS[k], label=f'beta_{k}')
        ax.plot(t, _deg(table[f'beta{k}_d']), '--', color='k', lw=0.8,
                label='desired' if k == 1 else None)
    ax.set_ylabel('joint angle [deg]')
    ax.set_title('Joint angles')
    _legend(ax)
    sat = saturation_masks(table, run.thrust_max, run.torque_max)
    _thrust_panel(run, table, axes[2, 0], sat)
    axes[2, 0].set_title('Thrusts (shaded: at a limit)')
    ax = axes[2, 1]
    for k in (1, 2):
        for c in 'xyz':
            m = sat[f'tau{k}_{c}']
            if np.any(m):
                _shade(ax, t, m, AXIS_COLORS[c], alpha=0.12)
        mag = np.max(np.abs(np.stack([table[f'tau{k}_{c}'] / lim for c, lim in
                                      zip('xyz', run.torque_max)])), axis=0)
        ax.plot(t, 100.0 * mag, color=SUB_COLORS[k], lw=1.0,
                label=f'subplane {k}, max over axes')
    ax.axhline(100.0, color='0.3', ls='--', lw=0.8)
    ax.set_ylim(0.0, 110.0)
    ax.set_ylabel('|tau_i| / limit [%]')
    ax.set_title('Torque use (shaded: an axis at its limit)')
    _legend(ax)
    run.mark(axes[0])
    for row in axes[1:]:
        run.mark(row, label_first=False)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')

    def num(key, fmt):
        v = s.get(key)
        return format(v, fmt) if isinstance(v, (int, float)) else '-'

    head = f'Overview{run.tag}'
    if run.diverged:
        head += f': DIVERGED at {float(run.diverged_at):.2f} s ({run.reason})'
    sub = (f'RMS / max position error {num("rms_position_error", ".3f")} / '
           f'{num("max_position_error", ".3f")} m, final body-x error '
           f'{num("final_x_axis_error_deg", ".2f")} deg, thrust '
           f'{num("min_thrust", ".1f")}-{num("max_thrust", ".1f")} N')
    fig.suptitle(head + '\n' + sub)
    fig.tight_layout()
    _save(fig, out_dir, 'overview.png', files)
