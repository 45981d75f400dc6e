"""Benchmark: the realtime stack at 200 Hz against the lockstep run of the same seed.

For each case (default case 1, seed 4, the scenario's full duration) the ``stack`` runner runs

- once in lockstep (direct layout: the same trajectory as every lockstep layout and as the
  headless runner, bit for bit up to message rounding), the reference of the ratios;
- then in realtime (``--mode realtime``, the plant paced by the wall clock at the control rate)
  in each layout: 7 processes with the SingleThreadedExecutor, 7 processes with the
  EventsExecutor, composed in one process (EventsExecutor, loop topics on DDS), and direct (the
  composed process with the loop topics in-process; what ``--mode realtime`` uses by default).

Each realtime run reports its own deadline watch (``summary.json`` ``deadline``, measured inside
the plant, no probe process): end-to-end latency from the odometry's publication to both
commands back at the plant (p50 / p99), the steps whose commands were on time, late (within
the grace tick) or missed (held), the timer ticks' lateness, and the tracking error. Ratios
are to the lockstep run of the same bench run (RMS position error) and to the budget
(``nodes.plant.latency_budget``, one control period); the machine is shared, so a realtime run
and its lockstep reference are made back to back.

Usage (workspace venv, after ``source install/setup.bash``):
``python bench/bench_realtime.py [--cases case1 case2] [--seed 4] [--duration S]
[--layouts direct composed events single]``.
"""

import argparse
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

LAYOUTS = {
    # name: (stack arguments, label)
    'single': (('--layout', 'processes', '--executor', 'single'),
               '7 processes, SingleThreadedExecutor'),
    'events': (('--layout', 'processes', '--executor', 'events'),
               '7 processes, EventsExecutor'),
    'composed': (('--layout', 'composed', '--executor', 'events'),
                 'composed, 1 process, EventsExecutor'),
    'direct': (('--layout', 'direct', '--executor', 'events'),
               'direct (default), 1 process, EventsExecutor, loop in-process'),
}


def run_stack(case, seed, duration, mode, layout_args, work, timeout):
    """One ``stack`` run on a leased domain; returns its summary (or an error)."""
    domain = common.private_domain_id()
    tag = f'{case}_{mode}_{"_".join(layout_args[1::2])}_d{domain}'
    out_dir = os.path.join(work, tag)
    log_path = os.path.join(work, f'{tag}.log')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    argv = [sys.executable, '-m', 'paduav_control.nodes.stack', '--scenario', case,
            '--seed', str(seed), '--mode', mode, '--no-plots', '--out', out_dir,
            '--domain-id', str(domain), *layout_args]
    if duration:
        argv += ['--duration', str(duration)]
    t0 = time.perf_counter()
    code = common.run_logged(argv, env, log_path, timeout)
    res = {'mode': mode, 'layout_args': list(layout_args), 'exit_code': code,
           'domain_id': domain, 'process_wall_s': time.perf_counter() - t0, 'log': log_path}
    path = os.path.join(out_dir, 'summary.json')
    if not os.path.isfile(path):
        with open(log_path, 'r', encoding='utf-8', errors='replace') as stream:
            res['error'] = 'no summary.json; log tail: ' + stream.read()[-1500:]
        return res
    with open(path, 'r', encoding='utf-8') as stream:
        s = json.load(stream)
    dl = s.get('deadline') or {}
    res.update(rms=s.get('rms_position_error'), max=s.get('max_position_error'),
               diverged=s.get('diverged'), steps=s.get('control_steps'),
               real_time_factor=s.get('real_time_factor'), deadline=dl)
    return res


def run(cases, seed, duration, layouts, timeout):
    work = tempfile.mkdtemp(prefix='paduav-bench-rt-')
    res = {'seed': seed, 'duration_s': duration, 'work_dir': work, 'cases': {}}
    for case in cases:
        entry = {'lockstep': None, 'realtime': {}}
        for name in layouts:
            # each realtime run right after a lockstep reference: the shared machine's load
            # changes over minutes, so every ratio compares two runs made back to back
            load = [round(x, 2) for x in os.getloadavg()]
            ref = run_stack(case, seed, duration, 'lockstep', LAYOUTS['direct'][0], work,
                            timeout)
            rt = run_stack(case, seed, duration, 'realtime', LAYOUTS[name][0], work, timeout)
            rt['loadavg_at_start'] = load
            rt['lockstep_rms'] = ref.get('rms')
            if rt.get('rms') is not None and ref.get('rms'):
                rt['rms_ratio'] = rt['rms'] / ref['rms']
            entry['realtime'][name] = rt
            entry['lockstep'] = entry['lockstep'] or ref
            print(f'bench_realtime: {case} {name}: rms {rt.get("rms")} vs lockstep '
                  f'{ref.get("rms")}, ratio {rt.get("rms_ratio")}', flush=True)
        res['cases'][case] = entry
    return res


def _ms(stats, key):
    v = (stats or {}).get(key)
    return '-' if v is None else f'{v * 1e3:.2f}'


def render(res):
    rows = []
    for case, entry in res['cases'].items():
        for name, r in entry['realtime'].items():
            dl = r.get('deadline') or {}
            e2e = dl.get('end_to_end') or {}
            budget = dl.get('budget_s')
            p99 = e2e.get('p99_s')
            rows.append([
                case, LAYOUTS[name][1],
                f'{_ms(e2e, "p50_s")} / {_ms(e2e, "p99_s")}',
                common.fmt(p99 / budget if p99 is not None and budget else None, 2),
                f'{dl.get("on_time", "-")} / {dl.get("late", "-")} / {dl.get("missed", "-")}',
                _ms(dl.get('tick_lateness'), 'p99_s'),
                common.fmt(r.get('rms'), 4), common.fmt(r.get('lockstep_rms'), 4),
                common.fmt(r.get('rms_ratio'), 2),
                'yes' if r.get('diverged') else 'no',
                common.fmt(r.get('real_time_factor'), 2),
                str(r.get('loadavg_at_start') or '-'),
                str(r.get('exit_code'))])
    text = common.table(
        ['case', 'realtime layout', 'end to end p50 / p99 [ms]', 'p99 / budget',
         'steps on time / late / missed', 'tick lateness p99 [ms]', 'RMS [m]',
         'lockstep RMS [m]', 'RMS ratio', 'diverged', 'real-time factor', 'load at start',
         'exit'], rows)
    cut = f' cut to {res["duration_s"]:g} s' if res['duration_s'] else ''
    text += (f'\n\nSeed {res["seed"]}, 200 Hz control, 1 kHz physics, the scenario\'s '
             f'duration{cut}; each realtime run made right after its lockstep reference (direct '
             'layout, the same trajectory as every lockstep layout). End to end: odometry '
             'published -> both commands back at the plant, measured by the plant itself. '
             'Late: applied at its stamp within the one grace tick; missed: held. The budget '
             'is one control period (nodes.plant.latency_budget, 5 ms).')
    for case, entry in res['cases'].items():
        for name, r in entry['realtime'].items():
            if r.get('error'):
                text += f'\n\n{case} {name} failed: {r["error"][-600:]}'
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cases', nargs='+', default=['case1'])
    ap.add_argument('--seed', type=int, default=4)
    ap.add_argument('--duration', type=float, default=None,
                    help="simulated time [s] (default: the scenario's)")
    ap.add_argument('--layouts', nargs='+', default=list(LAYOUTS), choices=list(LAYOUTS))
    ap.add_argument('--timeout', type=float, default=300.0, help='wall limit per run [s]')
    args = ap.parse_args(argv)
    res = run(args.cases, args.seed, args.duration, args.layouts, args.timeout)
    common.emit('realtime', 'ROS 2 stack, realtime 200 Hz against lockstep', render(res), res)
    return 0


if __name__ == '__main__':
    sys.exit(main())
