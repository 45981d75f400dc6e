#!/usr/bin/env python3
"""Compare two headless runs' ``trajectory.csv`` column by column (issue 12, item 2).

Usage: ``python scripts/compare_trajectories.py REF.csv NEW.csv [--tol 1e-9]``.

For every column it prints the largest relative difference, taken against the column's scale,
``max_i |new_i - ref_i| / max(max_i |ref_i|, tiny)``, and the largest element-wise relative
difference ``|new_i - ref_i| / |ref_i|`` over the entries with ``ref_i != 0`` (which is large
for an entry that happens to sit near zero: e.g. a torque crossing zero). NaN entries must be
NaN in both runs. Exit status 0 when every column's scale-relative difference is within
``--tol`` and both files have the same columns and rows, else 1.
"""

import argparse
import csv
import math
import sys


def read(path):
    """Header and columns (lists of floats) of a trajectory.csv."""
    with open(path, encoding='utf-8', newline='') as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    cols = [[float(r[j]) for r in rows[1:]] for j in range(len(header))]
    return header, cols


def compare(ref_path, new_path):
    """``(rows, problems)``: rows ``(name, scale_rel, elem_rel, n_different)`` per column."""
    h_ref, c_ref = read(ref_path)
    h_new, c_new = read(new_path)
    problems = []
    if h_ref != h_new:
        problems.append(f'columns differ: {h_ref} vs {h_new}')
        return [], problems
    if len(c_ref[0]) != len(c_new[0]):
        problems.append(f'row counts differ: {len(c_ref[0])} vs {len(c_new[0])}')
    rows = []
    for name, a, b in zip(h_ref, c_ref, c_new):
        scale = max((abs(x) for x in a if math.isfinite(x)), default=0.0)
        worst = elem = 0.0
        ndiff = 0
        for x, y in zip(a, b):
            if math.isnan(x) or math.isnan(y):
                if not (math.isnan(x) and math.isnan(y)):
                    problems.append(f'{name}: NaN in one run only')
                    worst = math.inf
                continue
            d = abs(y - x)
            if d != 0.0:
                ndiff += 1
            worst = max(worst, d)
            if x != 0.0:
                elem = max(elem, d / abs(x))
            elif d != 0.0:
                elem = math.inf
        rows.append((name, worst / max(scale, 1e-300), elem, ndiff))
    return rows, problems


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('ref')
    ap.add_argument('new')
    ap.add_argument('--tol', type=float, default=1e-9)
    ap.add_argument('--all', action='store_true', help='print every column, not only differing')
    args = ap.parse_args(argv)
    rows, problems = compare(args.ref, args.new)
    worst = max((r[1] for r in rows), default=0.0)
    print(f'{"column":<16} {"max |d|/scale":>14} {"max |d|/|ref|":>14} {"rows differing":>15}')
    for name, rel, elem, n in rows:
        if args.all or n:
            print(f'{name:<16} {rel:14.3e} {elem:14.3e} {n:15d}')
    n_cols = sum(1 for r in rows if r[3])
    print(f'{n_cols} of {len(rows)} columns differ; max scale-relative difference {worst:.3e} '
          f'(tolerance {args.tol:g})')
    for p in problems:
        print('problem:', p)
    return 0 if not problems and worst <= args.tol else 1


if __name__ == '__main__':
    sys.exit(main())
