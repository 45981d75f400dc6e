"""Figures of a run, equivalent to the paper's Figures 8-20, plus a one-page overview.

The table is a dict of column name -> (N,) array with the columns of ``trajectory.csv``
(:data:`paduav_sim.scenario.COLUMNS`, documented in ``docs/outputs.md``); :func:`read_table`
loads one from CSV, and a table built from a recorded bag has the same columns. The summary
(``summary.json`` content, optional) gives the actuator limits and masses (``plant``), the
requested duration and the divergence, which every figure marks. Matplotlib, Agg backend.

Reading aids: angles in degrees; actual solid, desired dashed, reference dotted; legends outside
the axes; saturated inputs shaded; a diverged run marked by a red line and the time it did not
fly greyed out. Attitude is also shown in hinge angles (:func:`hinge_angles`), which stay
regular at the vertical configuration where ZYX Euler angles are singular.

The code: :mod:`paduav_sim.plots_signals` (the table and its derived signals),
:mod:`paduav_sim.plots_style` (what every figure shares), one module per group of figures
(:mod:`~paduav_sim.plots_overview`, :mod:`~paduav_sim.plots_position`,
:mod:`~paduav_sim.plots_attitude`, :mod:`~paduav_sim.plots_inputs`); this module draws them all
(:func:`plot_all`, ``python -m paduav_sim.plots DIR``) and re-exports their names.
"""

import os

import numpy as np

from .plots_attitude import plot_attitude, plot_attitude_error, plot_euler, plot_quaternion
from .plots_inputs import plot_inputs, plot_joints, plot_wrench
from .plots_overview import plot_overview
from .plots_position import plot_path, plot_position
from .plots_signals import (  # noqa: F401 - re-exported: the signals of a run table
    actual_wrench,
    attitude_error_vectors,
    euler_angles,
    hinge_angles,
    read_table,
)
from .plots_style import _Run, AXIS_COLORS, DPI, EULER_SINGULAR_DEG, SUB_COLORS  # noqa: F401 - re-exported

FIGURES = (plot_overview, plot_position, plot_attitude, plot_euler, plot_attitude_error,
           plot_quaternion, plot_inputs, plot_wrench, plot_joints, plot_path)


def plot_all(table, out_dir, title='', summary=None):
    """Write every figure into ``out_dir``; returns the list of PNG paths.

    Files: ``overview.png`` (dashboard of the key signals), ``position.png`` (Figs. 8, 17),
    ``attitude.png`` (hinge angles, regular at the vertical), ``attitude_euler.png`` (Fig. 9),
    ``attitude_error.png`` (Figs. 10, 19), ``attitude_quaternion.png`` (Figs. 11, 18),
    ``inputs.png`` (Fig. 12), ``equivalent_force.png`` (Fig. 13),
    ``equivalent_torque.png`` (Fig. 14), ``joints.png`` (Figs. 15, 20), ``path_3d.png``
    (Fig. 16).

    Parameters
    ----------
    table : dict column -> (N,) array (``trajectory.csv``)
    out_dir : str
    title : str, appended to each figure's title
    summary : dict or None, ``summary.json`` content (limits, duration, divergence)
    """
    os.makedirs(out_dir, exist_ok=True)
    files = []
    if table['t'].size == 0:
        return files
    run = _Run(table, title, summary)
    with np.errstate(invalid='ignore'):
        for figure in FIGURES:
            figure(run, table, out_dir, files)
    return files


def main(argv=None):
    """Re-plot a run directory: ``python -m paduav_sim.plots DIR`` (trajectory.csv, summary)."""
    import argparse
    import json
    ap = argparse.ArgumentParser(description='Write the figures of a run directory again.')
    ap.add_argument('run_dir')
    args = ap.parse_args(argv)
    table = read_table(os.path.join(args.run_dir, 'trajectory.csv'))
    summary = None
    path = os.path.join(args.run_dir, 'summary.json')
    if os.path.isfile(path):
        with open(path, 'r', encoding='utf-8') as stream:
            summary = json.load(stream)
    title = ''
    if summary:
        title = f"{summary.get('scenario')}, {summary.get('controller')}"
    for f in plot_all(table, args.run_dir, title, summary):
        print(f)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
