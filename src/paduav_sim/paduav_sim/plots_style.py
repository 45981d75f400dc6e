"""What every figure of a run shares.

Colours, the run's limits and divergence marks (:class:`_Run`), legends, notes, saturation
shading and saving.
"""

import os

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from paduav_control.core.params import VehicleParams  # noqa: E402

from .plots_signals import _matrices, hinge_angles  # noqa: E402

DPI = 100
AXIS_COLORS = {'x': 'tab:red', 'y': 'tab:green', 'z': 'tab:blue'}
SUB_COLORS = {1: 'tab:orange', 2: 'tab:purple'}
EULER_SINGULAR_DEG = 85.0  # |ZYX pitch| above which the ZYX plot is shaded as near-singular


def _save(fig, out_dir, name, files):
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=DPI, bbox_inches='tight')
    plt.close(fig)
    files.append(path)


def _note(fig, text, **kwargs):
    """A reading note under the axes of ``fig`` (laid out so that nothing overlaps)."""
    lines = text.count('\n') + 1
    fig.tight_layout(rect=(0.0, 0.025 * lines + 0.01, 1.0, 1.0))
    fig.text(0.01, 0.005, text, fontsize='small', va='bottom', **kwargs)


def _legend(ax, **kwargs):
    """Legend outside the axes, on the right, so that it never covers data."""
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              fontsize='small', **kwargs)


def _shade(ax, t, mask, color, label=None, alpha=0.18, rug=None):
    """Shade the time spans where ``mask`` holds (full axis height).

    ``rug``: also a tick at that height (axes fraction) for every such step, so that single
    steps, too thin to see as a span, still show.
    """
    if mask is None or not np.any(mask):
        return
    ax.fill_between(t, 0.0, 1.0, where=mask, transform=ax.get_xaxis_transform(),
                    color=color, alpha=alpha, linewidth=0.0, step='mid', label=label)
    if rug is not None:
        ax.plot(t[mask], np.full(int(np.count_nonzero(mask)), rug), '|', color=color, ms=7,
                transform=ax.get_xaxis_transform(), clip_on=False)


class _Run:
    """What every figure of one run needs: time, limits, duration and divergence."""

    def __init__(self, table, title, summary):
        summary = summary or {}
        self.summary = summary
        self.t = table['t']
        self.tag = f' ({title})' if title else ''
        plant = summary.get('plant') or {}
        v = VehicleParams()
        self.thrust_max = float(plant.get('thrust_max', v.thrust_max))
        self.torque_max = [float(x) for x in plant.get('torque_max', v.torque_max)]
        self.arm_length = float(plant.get('arm_length', v.arm_length))
        self.mass_total = float(plant.get('mass_total', v.mass_total))
        self.gravity = float(plant.get('gravity', v.gravity))
        self.diverged = bool(summary.get('diverged'))
        self.diverged_at = summary.get('diverged_at')
        self.reason = summary.get('divergence_reason') or ''
        end = float(self.t[-1]) if self.t.size else 0.0
        requested = summary.get('duration_requested')
        self.t_end = max(end, float(requested)) if requested else end

    def mark(self, axes, label_first=True):
        """Time limits, and on a diverged run the divergence line and the unflown time."""
        axes = np.atleast_1d(axes)
        for k, ax in enumerate(axes):
            ax.set_xlim(0.0, self.t_end)
            ax.grid(True, alpha=0.4)
            if not self.diverged or self.diverged_at is None:
                continue
            td = float(self.diverged_at)
            ax.axvline(td, color='red', lw=1.5)
            if self.t_end > td:
                ax.axvspan(td, self.t_end, color='0.88', zorder=0)
            if k == 0 and label_first:
                ax.text(0.5 * (td + self.t_end) if self.t_end > td else td, 0.5,
                        f'diverged at {td:.2f} s\n({self.reason}):\nrun stopped, no data',
                        transform=ax.get_xaxis_transform(), color='red', fontsize='small',
                        va='center', ha='center')

    def title(self, ax, text):
        ax.set_title(text + self.tag)


def _finish(run, fig, axes, title, out_dir, name, files, note=None, **note_kwargs):
    """Mark the run on every time axis, title the top one, label t, add the note, save."""
    axes = np.atleast_1d(axes)
    run.mark(axes)
    run.title(axes[0], title)
    axes[-1].set_xlabel('t [s]')
    if note:
        _note(fig, note, **note_kwargs)
    _save(fig, out_dir, name, files)


def _deg(x):
    return np.degrees(x)


def _signals(ax, t, actual, desired, reference=None, ylabel='', desired_label='desired '
             '(allocation)'):
    """Actual (solid), desired (dashed), optional reference (dotted) on one axis."""
    ax.plot(t, actual, label='actual')
    ax.plot(t, desired, '--', color='k', lw=1.0, label=desired_label)
    if reference is not None:
        ax.plot(t, reference, ':', color='tab:green', lw=2.0, label='reference')
    ax.set_ylabel(ylabel)
    _legend(ax)


def _ref_deg(table, key):
    return _deg(table[key]) if key in table else None


def _unwrap_deg(x):
    """Radians (N,) -> degrees, unwrapped across NaN gaps (no 360 deg jumps)."""
    out = np.full(len(x), np.nan)
    fin = np.isfinite(x)
    if np.any(fin):
        out[fin] = np.degrees(np.unwrap(x[fin]))
    return out


def _hinge_deg(q):
    ang = hinge_angles(_matrices(q))
    return _unwrap_deg(ang[:, 0]), _deg(ang[:, 1]), _unwrap_deg(ang[:, 2])
