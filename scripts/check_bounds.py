#!/usr/bin/env python3
"""Judge runs from their ``trajectory.csv`` against the case 1 bounds of issue 15.

Usage: ``python3 scripts/check_bounds.py OUT_DIR_OR_CSV [...] [--markdown]``.

Bounds (the direct path's case 1, issue 15): final body-x error <= 5 deg, position error
<= 0.5 m at every step and <= 0.2 m at the last one. Everything is recomputed from the state
columns, not read from ``pos_err``/``x_axis_err`` or ``summary.json``: position error
``|p - p_d|`` from ``px..pz`` and ``px_d..pz_d``; body-x error the angle between the body x axis
``R(q) e1`` (``qx..qw``, body -> world) and the reference ``Rz(psi_ref) Ry(theta_ref) e1``. A
NaN anywhere in those columns fails the run. Exit status 0 when every run passes, else 1 (2 for
an unreadable file). ``--markdown`` prints the rows of the README's deploy table (case,
profile and tune from ``summary.json`` beside the CSV when there is one).
"""

import argparse
import csv
import json
import math
import os
import sys

BOUNDS = {'max_position_error_m': 0.5, 'final_position_error_m': 0.2,
          'final_x_axis_error_deg': 5.0}
COLUMNS = ('t', 'px', 'py', 'pz', 'px_d', 'py_d', 'pz_d', 'qx', 'qy', 'qz', 'qw', 'theta_ref',
           'psi_ref')


def body_x_error(q, theta, psi):
    """Angle [rad] between ``R(q) e1`` (q = x, y, z, w, body -> world) and Rz(psi) Ry(theta) e1."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    bx = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))
    ref = (math.cos(psi) * math.cos(theta), math.sin(psi) * math.cos(theta), -math.sin(theta))
    dot = sum(a * b for a, b in zip(bx, ref))
    return math.acos(max(-1.0, min(1.0, dot)))


def read_columns(path):
    """The :data:`COLUMNS` of a trajectory.csv as lists of floats."""
    with open(path, encoding='utf-8', newline='') as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(f'{path}: columns {missing} missing')
    idx = {c: header.index(c) for c in COLUMNS}
    return {c: [float(r[j]) for r in rows[1:]] for c, j in idx.items()}


def judge(path):
    """Figures of one run and whether it passes: a dict (see :data:`BOUNDS`)."""
    c = read_columns(path)
    n = len(c['t'])
    if n == 0:
        raise ValueError(f'{path}: no rows')
    e = [math.dist((c['px'][k], c['py'][k], c['pz'][k]),
                   (c['px_d'][k], c['py_d'][k], c['pz_d'][k])) for k in range(n)]
    last = n - 1
    x_err = math.degrees(body_x_error([c[k][last] for k in ('qx', 'qy', 'qz', 'qw')],
                                      c['theta_ref'][last], c['psi_ref'][last]))
    finite = all(math.isfinite(v) for col in c.values() for v in col)
    out = {'duration_s': c['t'][last], 'steps': n,
           'rms_position_error_m': math.sqrt(sum(v * v for v in e) / n),
           'max_position_error_m': max(e), 'final_position_error_m': e[last],
           'final_x_axis_error_deg': x_err, 'finite': finite}
    out['pass'] = finite and all(out[k] <= v for k, v in BOUNDS.items())
    return out


def _csv_path(arg):
    return os.path.join(arg, 'trajectory.csv') if os.path.isdir(arg) else arg


def _labels(csv_path):
    path = os.path.join(os.path.dirname(csv_path), 'summary.json')
    try:
        with open(path, encoding='utf-8') as stream:
            s = json.load(stream)
    except (OSError, ValueError):
        return '-', '-', '-'
    return s.get('scenario', '-'), s.get('profile', 'direct'), s.get('tune', '-')


def main(argv=None):
    """Judge every run given; print one line (or markdown row) per run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('runs', nargs='+', help='output directories or trajectory.csv files')
    ap.add_argument('--markdown', action='store_true')
    args = ap.parse_args(argv)
    ok = True
    if args.markdown:
        print('| case | profile | tune | RMS / max / final position error [m] '
              '| final body-x error [deg] | within the bounds |\n| --- | --- | --- | --- | --- '
              '| --- |')
    for arg in args.runs:
        path = _csv_path(arg)
        try:
            r = judge(path)
        except (OSError, ValueError, IndexError) as exc:
            print(f'{path}: cannot judge: {exc}', file=sys.stderr)
            return 2
        ok = ok and r['pass']
        if args.markdown:
            case, profile, tune = _labels(path)
            print(f"| {case} | {profile} | {tune} | {r['rms_position_error_m']:.3f} / "
                  f"{r['max_position_error_m']:.3f} / {r['final_position_error_m']:.3f} "
                  f"| {r['final_x_axis_error_deg']:.2f} | {'yes' if r['pass'] else '**no**'} |")
        else:
            print(f"{path}: {'PASS' if r['pass'] else 'FAIL'} ({r['steps']} steps, "
                  f"{r['duration_s']:.2f} s): position error RMS {r['rms_position_error_m']:.4f}"
                  f" max {r['max_position_error_m']:.4f} final {r['final_position_error_m']:.4f}"
                  f" m, final body-x error {r['final_x_axis_error_deg']:.3f} deg"
                  f"{'' if r['finite'] else ', NaN in the state'}")
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
