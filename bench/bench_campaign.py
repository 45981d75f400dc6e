"""Benchmark 5: campaign throughput, runs per minute per worker, 1 worker against 2.

A generated spec (one group, ``case1`` shortened to ``--duration`` s, paper conditions,
``--runs`` runs) is run by the ``campaign`` executable in a fresh process per setting, each
into a fresh output directory (nothing resumed): 1 local worker (in-process), 2 local worker
processes, and optionally (``--dask``) a Dask ``LocalCluster`` of 2 single-threaded worker
processes started by this script. The settings are interleaved over ``--passes`` passes, the
order rotated per pass, so that a change of the machine's load hits them alike; the table gives
each setting's median.

Measured by the campaign itself (``summary.json``, ``run_stats``): the wall time from the first
run submitted to the last result written (the spec's expansion and the process start-up are
left out; the pool's start-up and the workers' imports are in), hence runs per minute, per
worker, and the simulated seconds per wall second; and the steady rate once every worker has
delivered its first result (start-up behind): (runs - W) / (time of the last result - time of
the W-th result), W the number of workers. The ratio 2 workers /
1 worker is the speed-up (2.0 ideal on two free cores; on a shared machine it shows what the
other jobs leave).

Usage (workspace venv, after ``source install/setup.bash``):
``python bench/bench_campaign.py [--runs N] [--duration S] [--passes P] [--dask]``.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

SPEC = """
campaign: bench
scenario: case1
duration: {duration}
runs: {runs}
seed: 0
metrics: {{final_window: 1.0}}
criteria: {{diverged: false, final_position_error: {{max: 0.1}}}}
groups: [{{name: case1}}]
"""


def run_setting(spec, extra, timeout):
    out = tempfile.mkdtemp(prefix='paduav-bench-campaign-')
    argv = [sys.executable, '-m', 'paduav_sim.campaign', spec, '--out', out, '--no-plots',
            '--no-progress', *extra]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f'{" ".join(argv)}: exit {proc.returncode}: {proc.stderr[-2000:]}')
    with open(os.path.join(out, 'summary.json'), 'r', encoding='utf-8') as stream:
        return json.load(stream)['run_stats']


def run(runs, duration, passes, dask, timeout):
    work = tempfile.mkdtemp(prefix='paduav-bench-campaign-')
    spec = os.path.join(work, 'bench.yaml')
    with open(spec, 'w', encoding='utf-8') as stream:
        stream.write(textwrap.dedent(SPEC.format(duration=duration, runs=runs)))
    settings = [('1 worker', 1, ['--workers', '1']), ('2 workers', 2, ['--workers', '2'])]
    cluster = None
    if dask:
        from distributed import LocalCluster
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        settings.append(('Dask LocalCluster, 2 workers', 2,
                         ['--scheduler', cluster.scheduler_address]))
    samples = {name: [] for name, _, _ in settings}
    try:
        for k in range(passes):
            # the order rotates per pass, so that a drift of the machine's load over a pass
            # does not always favour the same setting
            for name, workers, extra in settings[k % len(settings):] + \
                    settings[:k % len(settings)]:
                stats = run_setting(spec, extra, timeout)
                times = stats['result_times_s']
                samples[name].append((stats['elapsed_s'], times[workers - 1], times[-1]))
                print(f'{name}: {runs} runs in {stats["elapsed_s"]:.1f} s', flush=True)
    finally:
        if cluster is not None:
            cluster.close()
    res = {'title': 'Campaign throughput', 'runs': runs, 'duration_s': duration,
           'passes': passes, 'settings': {}}
    for name, workers, _ in settings:
        elapsed = statistics.median(e for e, _, _ in samples[name])
        # from each worker's first result on: the pool and the workers' imports are behind
        steady = statistics.median(60.0 * (runs - workers) / (last - f)
                                   for _, f, last in samples[name])
        rpm = 60.0 * runs / elapsed
        res['settings'][name] = {'workers': workers, 'samples_s': samples[name],
                                 'median_elapsed_s': elapsed, 'runs_per_minute': rpm,
                                 'steady_runs_per_minute': steady,
                                 'runs_per_minute_per_worker': rpm / workers,
                                 'sim_seconds_per_wall_second': runs * duration / elapsed}
    base = res['settings']['1 worker']['runs_per_minute']
    for s in res['settings'].values():
        s['speedup_vs_1_worker'] = s['runs_per_minute'] / base
    base = res['settings']['1 worker']['steady_runs_per_minute']
    for s in res['settings'].values():
        s['steady_speedup_vs_1_worker'] = s['steady_runs_per_minute'] / base
    res['table'] = render(res)
    return res


def render(res):
    rows = []
    for name, s in res['settings'].items():
        rows.append([name, common.fmt(s['median_elapsed_s']), common.fmt(s['runs_per_minute']),
                     common.fmt(s['runs_per_minute_per_worker']),
                     common.fmt(s['sim_seconds_per_wall_second']),
                     common.fmt(s['speedup_vs_1_worker'], 2),
                     common.fmt(s['steady_runs_per_minute']),
                     common.fmt(s['steady_speedup_vs_1_worker'], 2)])
    head = (f'{res["runs"]} runs of case 1 shortened to {res["duration_s"]:g} s (paper '
            f'conditions), fresh output each time, median of {res["passes"]} interleaved '
            'passes:\n\n')
    return head + common.table(['setting', 'wall [s]', 'runs/min', 'runs/min per worker',
                                'sim s per wall s', 'vs 1 worker',
                                'steady runs/min', 'vs 1 worker'], rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=12)
    parser.add_argument('--duration', type=float, default=10.0, help='simulated s per run')
    parser.add_argument('--passes', type=int, default=3)
    parser.add_argument('--dask', action='store_true', help='also on a Dask LocalCluster')
    parser.add_argument('--timeout', type=float, default=600.0, help='s per setting')
    args = parser.parse_args(argv)
    res = run(args.runs, args.duration, args.passes, args.dask, args.timeout)
    print(res['table'])
    print('wrote', common.write_result('campaign', res))
    return 0


if __name__ == '__main__':
    sys.exit(main())
