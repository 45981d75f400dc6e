"""Benchmark: cost of the in-process deploy chain (issue 15) against the direct path.

``paduav_sim.scenario.run`` of the first ``--duration`` seconds of case 1 (paper conditions),
direct and through the two simulated flight controllers for each profile (``hinged`` tune),
interleaved ``--repeats`` times in one process so that the ratios are taken under the same
load. Reported per run: process CPU time per simulated second (the machine is shared: CPU time
is less disturbed than wall time) and its ratio to the direct path's median; the chain adds the
two autopilots' 1 kHz rate loops and 250 Hz attitude loops and one physics call per 1 ms step.

Usage: ``python bench/bench_autopilot.py [--duration S] [--repeats N]`` in the workspace
environment (``source install/setup.bash``). Not part of ``bench/run`` yet.
"""

import argparse
import os
import statistics
import sys
import warnings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from paduav_sim import scenario  # noqa: E402

KINDS = ('direct', 'attitude_thrust', 'rates_thrust', 'actuator_controls')


def one(kind, duration):
    """Process CPU seconds per simulated second of one run of ``kind``."""
    act = None if kind == 'direct' else {'kind': 'autopilot', 'profile': kind,
                                         'tune': 'hinged'}
    with common.Stopwatch() as sw:
        summary, _ = scenario.run(scenario.load_scenario('case1'), duration=duration,
                                  plots=False, actuation=act)
    return sw.cpu / summary['duration_simulated'], sw.wall / summary['duration_simulated']


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=4.0)
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args(argv)
    warnings.simplefilter('ignore', RuntimeWarning)
    cpu = {k: [] for k in KINDS}
    wall = {k: [] for k in KINDS}
    for _ in range(args.repeats):
        for k in KINDS:
            c, w = one(k, args.duration)
            cpu[k].append(c)
            wall[k].append(w)
    base = statistics.median(cpu['direct'])
    rows = [[k, common.fmt(1e3 * statistics.median(cpu[k]), 1),
             common.fmt(1e3 * statistics.median(wall[k]), 1),
             common.fmt(statistics.median(cpu[k]) / base, 1)] for k in KINDS]
    text = common.table(['actuation', 'CPU ms / simulated s (median)',
                         'wall ms / simulated s (median)', 'CPU ratio to direct'], rows)
    common.emit('autopilot', 'Deploy chain in-process: cost against the direct path', text,
                {'duration': args.duration, 'repeats': args.repeats, 'cpu_per_sim_s': cpu,
                 'wall_per_sim_s': wall})
    return 0


if __name__ == '__main__':
    sys.exit(main())
