"""Position figures: the position of the body centre (Figs. 8, 17) and the path (Fig. 16)."""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots_style import _finish, _legend, _save, AXIS_COLORS  # noqa: E402


def plot_position(run, table, out_dir, files):
    """``position.png`` (Figs. 8, 17): p and p_d per world axis, and |p - p_d|."""
    t = run.t
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for ax, c in zip(axes, 'xyz'):
        ax.plot(t, table['p' + c], color=AXIS_COLORS[c], label=f'p_{c} actual')
        ax.plot(t, table['p' + c + '_d'], '--', color='k', lw=1.0, label=f'p_{c},d desired')
        ax.set_ylabel(f'{c} [m]')
        _legend(ax)
    axes[3].plot(t, table['pos_err'], color='k', label='|p - p_d|')
    axes[3].set_ylabel('error [m]')
    _legend(axes[3])
    _finish(run, fig, axes, 'Position of the body centre, world ENU', out_dir, 'position.png',
            files)


def _equal_limits(pts, pad=0.05, floor=0.1):
    """Per-axis (lo, hi) with one common scale: the largest span plus a margin."""
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    span = max(float(np.max(hi - lo)), floor) * (1.0 + 2.0 * pad)
    mid = 0.5 * (lo + hi)
    return [(m - 0.5 * span, m + 0.5 * span) for m in mid]


def _path_points(table):
    p = np.stack([table['px'], table['py'], table['pz']], axis=1)
    p_d = np.stack([table['px_d'], table['py_d'], table['pz_d']], axis=1)
    both = np.concatenate([p, p_d])
    return p, p_d, both[np.all(np.isfinite(both), axis=1)]


def _top_view(run, ax, p, p_d, pts):
    ax.plot(p_d[:, 0], p_d[:, 1], '--', color='k', lw=1.0, label='desired')
    ax.plot(p[:, 0], p[:, 1], color='tab:blue', lw=1.0, label='actual')
    ax.plot(p[0, 0], p[0, 1], 'o', color='tab:green', label='start')
    ax.plot(p[-1, 0], p[-1, 1], 's', color='red' if run.diverged else 'k',
            label='divergence' if run.diverged else 'end')
    (x0, x1), (y0, y1), _ = _equal_limits(pts)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect('equal', adjustable='box')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.4)


def plot_path(run, table, out_dir, files):
    """``path_3d.png`` (Fig. 16): the path in 3-D and from above, equal scales on every axis."""
    p, p_d, pts = _path_points(table)
    if not pts.size:
        return
    fig = plt.figure(figsize=(13, 5.5))
    fig.subplots_adjust(wspace=0.35)
    ax = fig.add_subplot(1, 2, 1, projection='3d')
    ax.plot(p_d[:, 0], p_d[:, 1], p_d[:, 2], '--', color='k', lw=1.0, label='desired')
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color='tab:blue', lw=1.0, label='actual')
    ax.scatter(*p[0], color='tab:green', label='start')
    ax.scatter(*p[-1], color='red' if run.diverged else 'k', marker='s',
               label='divergence' if run.diverged else 'end')
    lims = _equal_limits(pts)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_zlim(*lims[2])
    ax.set_box_aspect((1.0, 1.0, 1.0))   # equal ranges in a cube: a circle looks round
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_title('3-D, world ENU, equal scales')
    top = fig.add_subplot(1, 2, 2)
    _top_view(run, top, p, p_d, pts)
    top.set_title('seen from above (x-y), equal scales')
    _legend(top)
    text = 'Path of the body centre' + run.tag
    if run.diverged:
        text += f': diverged at {float(run.diverged_at):.2f} s'
    fig.suptitle(text)
    _save(fig, out_dir, 'path_3d.png', files)
