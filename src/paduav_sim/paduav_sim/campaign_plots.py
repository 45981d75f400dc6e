"""Campaign figures: success rate against each drawn parameter, and metric histograms."""

import os
import re

import numpy as np

from .campaign_metrics import BOOL_METRICS, METRICS
from .campaign_table import proportion_ci, value_columns


def plot(df, groups, out_dir):
    """``success_vs_<parameter>.png`` and ``hist_<metric>.png`` in ``out_dir/plots``.

    ``success_vs_``: the success rate in quantile bins of the parameter with 95 % Wilson
    intervals (top) and every run's final position error (bottom), one colour per group.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder = os.path.join(out_dir, 'plots')
    os.makedirs(folder, exist_ok=True)
    for old in os.listdir(folder):
        if old.endswith('.png'):
            os.remove(os.path.join(folder, old))
    files = []
    if not len(df):
        return files
    names = [g['name'] for g in groups]
    for col in value_columns(df):
        if df[col].nunique() < 2:
            continue
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
        for c, name in enumerate(names):
            color = f'C{c % 10}'
            sub = df[df['group'] == name][[col, 'pass', 'final_position_error']].dropna(
                subset=[col, 'pass'])
            ax2.scatter(sub[col], sub['final_position_error'], s=10, color=color,
                        marker='o', alpha=0.7, label=name)
            if sub[col].nunique() < 2:
                continue
            nbins = int(min(8, max(2, len(sub) // 10), sub[col].nunique()))
            edges = np.unique(np.quantile(sub[col], np.linspace(0, 1, nbins + 1)))
            idx = np.clip(np.searchsorted(edges, sub[col], side='right') - 1, 0,
                          len(edges) - 2)
            xs, ys, err = [], [], [[], []]
            for b in range(len(edges) - 1):
                sel = sub['pass'].to_numpy()[idx == b]
                if not sel.size:
                    continue
                k, n = int(sel.sum()), int(sel.size)
                lo, hi = proportion_ci(k, n)
                xs.append(0.5 * (edges[b] + edges[b + 1]))
                ys.append(k / n)
                err[0].append(k / n - lo)
                err[1].append(hi - k / n)
            ax.errorbar(xs, ys, yerr=err, marker='o', capsize=3, color=color, label=name)
        ax.set_ylabel('success rate (95 % Wilson)')
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        for bound in {g['criteria'].get('final_position_error', {}).get('max')
                      for g in groups} - {None}:
            ax2.axhline(bound, color='k', linestyle='--', linewidth=1)
        ax2.set_xlabel(col)
        ax2.set_ylabel('final position error [m]')
        ax2.set_yscale('log')
        ax2.grid(alpha=0.3)
        files.append(_savefig(fig, folder, f'success_vs_{_safe(col)}.png'))
    hist_metrics = ['final_position_error', 'final_x_axis_error_deg', 'max_position_error']
    for g in groups:
        hist_metrics += [m for m in g['criteria'] if m not in hist_metrics
                         and m not in BOOL_METRICS]
    for metric in hist_metrics:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for name in names:
            x = df[df['group'] == name][metric].to_numpy(dtype=float)
            fin = x[np.isfinite(x)]
            if fin.size:
                ax.hist(fin, bins=30, histtype='step', linewidth=1.5,
                        label=f'{name} ({x.size - fin.size} non-finite)')
        for g in groups:
            bound = g['criteria'].get(metric) or {}
            for side in ('max', 'min'):
                if side in bound:
                    ax.axvline(bound[side], color='k', linestyle='--', linewidth=1)
        unit = METRICS[metric][0]
        ax.set_xlabel(f'{metric} [{unit}]')
        ax.set_ylabel('runs')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        files.append(_savefig(fig, folder, f'hist_{metric}.png'))
    return files


def _safe(name):
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name).strip('_')


def _savefig(fig, folder, name):
    import matplotlib.pyplot as plt
    path = os.path.join(folder, name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
