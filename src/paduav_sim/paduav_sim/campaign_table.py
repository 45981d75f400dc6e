"""Campaign results: the table of runs, the per-group summary with its intervals, Markdown.

:func:`build_table` makes one row per run (drawn values, metrics, criteria verdicts);
:func:`summarize` gives per-group success rates with their :func:`proportion_ci` interval and
metric quantiles; :func:`markdown` the table the README shows; :func:`write_table` the file.
"""

import math
import os

import numpy as np

from .campaign_metrics import BOOL_METRICS, evaluate, METRICS
from .campaign_spec import SpecError

FORMATS = ('csv', 'parquet')


def proportion_ci(k, n, confidence=0.95, method='wilson'):
    """Two-sided interval of a binomial proportion ``k / n``: Wilson score or Clopper-Pearson.

    ``wilson``: the score interval without continuity correction; ``clopper_pearson``: the
    exact interval from the beta quantiles. Both from :func:`scipy.stats.binomtest`.
    """
    from scipy.stats import binomtest
    if n == 0:
        return (math.nan, math.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(
        confidence_level=confidence, method='wilson' if method == 'wilson' else 'exact')
    return (float(ci.low), float(ci.high))


def build_table(runs, results, errors, groups):
    """Pandas DataFrame, one row per run in spec order (unfinished runs left out)."""
    import pandas as pd
    crit = {g['name']: g['criteria'] for g in groups}
    rows = []
    for run in runs:
        if run['key'] not in results:
            continue
        m = results[run['key']]['metrics']
        row = {'group': run['group'], 'run': run['index'], 'scenario': run['scenario_name'],
               'controller': run['controller'], 'seed': run['seed']}
        for path, value in run['values'].items():
            if isinstance(value, list):
                row.update({f'{path}[{j}]': float(v) for j, v in enumerate(value)})
            else:
                row[path] = float(value)
        row.update({k: m.get(k) for k in METRICS})
        ok = evaluate(m, crit[run['group']])
        row.update({f'ok.{k}': v for k, v in ok.items()})
        row['pass'] = all(ok.values())
        row['run_key'] = run['key']
        rows.append(row)
    return pd.DataFrame(rows)


def value_columns(df):
    """Columns of drawn parameters (dotted paths) in table order."""
    fixed = {'group', 'run', 'scenario', 'controller', 'seed', 'pass', 'run_key'}
    return [c for c in df.columns if c not in fixed and c not in METRICS
            and not c.startswith('ok.')]


def summarize(spec, groups, df, runs, errors, stats):
    """Per-group success rates with intervals, criteria counts and metric quantiles."""
    out = {'campaign': spec['campaign'], 'description': spec['description'],
           'interval': spec['interval'], 'confidence': spec['confidence'], 'groups': [],
           'run_stats': stats}
    for g in groups:
        sub = df[df['group'] == g['name']] if len(df) else df
        n, k = int(len(sub)), int(sub['pass'].sum()) if len(sub) else 0
        lo, hi = proportion_ci(k, n, spec['confidence'], spec['interval'])
        entry = {'name': g['name'], 'scenario': g['scenario'], 'controller': g['controller'],
                 'runs_planned': sum(1 for r in runs if r['group'] == g['name']),
                 'runs': n, 'passed': k, 'success_rate': k / n if n else None,
                 'interval': [lo, hi], 'target': g['target'],
                 'failed_to_run': sum(1 for r in runs if r['group'] == g['name']
                                      and r['key'] in errors),
                 'criteria': {}, 'metrics': {}}
        if g['target'] is not None and n:
            entry['target_met'] = k / n >= g['target']
            entry['target_met_at_lower_bound'] = lo >= g['target']
        for metric, bound in g['criteria'].items():
            col = sub[f'ok.{metric}'] if n else []
            entry['criteria'][metric] = {'bound': bound, 'passed': int(sum(col))}
        for metric in METRICS:
            if metric in BOOL_METRICS or not n:
                continue
            x = sub[metric].to_numpy(dtype=float)
            x = x[np.isfinite(x)]
            entry['metrics'][metric] = ({'median': float(np.median(x)),
                                         'p95': float(np.percentile(x, 95)),
                                         'max': float(np.max(x)),
                                         'non_finite': int(n - x.size)} if x.size else
                                        {'non_finite': n})
        if n:
            entry['diverged'] = int(sub['diverged'].sum())
        out['groups'].append(entry)
    return out


def markdown(summary):
    """The summary as a Markdown table (what the README shows)."""
    name = 'Wilson' if summary['interval'] == 'wilson' else 'Clopper-Pearson'
    conf = f'{100 * summary["confidence"]:g} %'
    lines = [f'| group | scenario | controller | passed / runs | success [{conf} {name}] | '
             'target | diverged | median / max final pos. err. [m] | median / max final '
             'body-x err. [deg] |', '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']

    def mm(g, metric, fmt):
        m = g['metrics'].get(metric) or {}
        if 'median' not in m:
            return '-'
        return f'{m["median"]:{fmt}} / {m["max"]:{fmt}}'

    for g in summary['groups']:
        if g['runs']:
            lo, hi = g['interval']
            rate = f'{100 * g["success_rate"]:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]'
        else:
            rate = '-'
        target = '-' if g['target'] is None else f'{100 * g["target"]:g} %' + (
            (' met' if g.get('target_met') else ' not met') if g['runs'] else '')
        lines.append(f'| {g["name"]} | {g["scenario"]} | {g["controller"]} | '
                     f'{g["passed"]} / {g["runs"]} | {rate} | {target} | '
                     f'{g.get("diverged", "-")} | {mm(g, "final_position_error", ".3f")} | '
                     f'{mm(g, "final_x_axis_error_deg", ".2f")} |')
    return '\n'.join(lines) + '\n'


def write_table(df, out_dir, fmt):
    """``runs.csv`` or ``runs.parquet`` (pyarrow) in ``out_dir``; returns the path."""
    path = os.path.join(out_dir, f'runs.{fmt}')
    for other in FORMATS:      # no stale table of the other format beside the new one
        stale = os.path.join(out_dir, f'runs.{other}')
        if other != fmt and os.path.exists(stale):
            os.remove(stale)
    if fmt == 'parquet':
        try:
            import pyarrow  # noqa: F401 - pandas' Parquet engine
        except ImportError as exc:
            raise SpecError('--format parquet needs pyarrow (requirements/python.txt)') from exc
        df.to_parquet(path, index=False, engine='pyarrow')
    else:
        df.to_csv(path, index=False)
    return path
