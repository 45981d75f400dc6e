"""Benchmark 3: the ROS 2 node stack in lockstep, every node its own process.

For each executor (``SingleThreadedExecutor``, ``rclpy.experimental.EventsExecutor``; and, for
scale, all nodes composed in one process with the EventsExecutor) the node engineer's ``stack``
runner runs case 1 in lockstep (``python -m paduav_control.nodes.stack --scenario case1
--executor KIND``) on a private ``ROS_DOMAIN_ID``:

- closed-loop steps per wall-clock second: the plant's own count (``summary.json``
  ``steps_per_s``), from a run without the probe and from the run with it;
- latency per hop and end to end, p50 and p99: the stack publishes no hop timestamps, so a
  probe process (``ros_probe.py``, EventsExecutor) subscribes to every topic of the loop and
  stamps each message's arrival with CLOCK_MONOTONIC; messages are matched by header stamp.
  A hop = arrival of a node's output minus the arrival of the last of its inputs (both seen by
  the probe, so one DDS delivery is counted per hop); end to end = arrival of the later of
  the two subplane commands minus the arrival of the odometry of the same stamp, i.e. state
  published -> commands at the simulator up to one delivery. The probe adds one process and
  eight subscriptions to a 2-core machine; the run without it gives the unperturbed rate;
- the ceiling, in the same run: a bare ring of 6 rclpy processes relaying one message with no
  computation (``ros_ring.py``), per executor: a lap is 6 DDS deliveries in series, as the
  stack's lockstep period (plant -> reference -> position -> allocation -> attitude -> joint
  tracker -> plant).

Usage (workspace venv, after ``source install/setup.bash``):
``python bench/bench_ros_stack.py [--duration S] [--no-baseline]``.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402
import ros_ring  # noqa: E402

HOPS = (
    # (name, output topics (the later arrival), input topics (the later arrival))
    ('reference (odom, clock -> reference)', ('reference',), ('odom',)),
    ('position_controller (odom, reference -> force)', ('force_command',),
     ('odom', 'reference')),
    ('flatness_allocation (force, reference -> setpoint)', ('attitude_setpoint',),
     ('force_command', 'reference')),
    ('attitude_controller (setpoint, odom -> both allocations)',
     ('allocation1', 'allocation2'), ('attitude_setpoint', 'odom')),
    ('joint_tracker1 (allocation1 -> command1)', ('command1',), ('allocation1',)),
    ('joint_tracker2 (allocation2 -> command2)', ('command2',), ('allocation2',)),
)
E2E = ('end to end (odom -> both commands)', ('command1', 'command2'), ('odom',))


def _env(domain):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def run_stack(executor, composed, duration, domain, work, probe, timeout, mode='lockstep'):
    """One stack run; returns (result dict, probe data or None)."""
    tag = (f'{executor}{"_composed" if composed else ""}{"_probe" if probe else ""}'
           f'_{mode}_d{domain}')
    out_dir = os.path.join(work, tag)
    log_path = os.path.join(work, f'{tag}.log')
    env = _env(domain)
    probe_proc = None
    probe_file = os.path.join(work, f'{tag}_probe.json')
    if probe:
        probe_proc = subprocess.Popen(
            [sys.executable, os.path.join(common.BENCH_DIR, 'ros_probe.py'), '--out',
             probe_file], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        line = probe_proc.stdout.readline()
        if 'ready' not in line:
            probe_proc.kill()
            return {'error': f'probe did not start: {line.strip()}'}, None
    argv = [sys.executable, '-m', 'paduav_control.nodes.stack', '--scenario', 'case1',
            '--duration', str(duration), '--executor', executor, '--no-plots',
            '--out', out_dir, '--domain-id', str(domain), '--command-timeout', '5',
            '--mode', mode, '--layout', 'composed' if composed else 'processes']
    t0 = time.perf_counter()
    code = common.run_logged(argv, env, log_path, timeout)
    wall = time.perf_counter() - t0
    data = None
    if probe_proc is not None:
        probe_proc.send_signal(signal.SIGINT)
        try:
            probe_proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            probe_proc.kill()
            probe_proc.wait()
        if os.path.isfile(probe_file):
            with open(probe_file, 'r', encoding='utf-8') as stream:
                data = json.load(stream)
    res = {'executor': executor, 'composed': composed, 'probe': probe, 'mode': mode,
           'exit_code': code,
           'process_wall_s': wall, 'log': log_path}
    summ = os.path.join(out_dir, 'summary.json')
    if os.path.isfile(summ):
        with open(summ, 'r', encoding='utf-8') as stream:
            s = json.load(stream)
        counters = s.get('stack_counters') or {}
        res.update(steps=s.get('control_steps'), steps_per_s=s.get('steps_per_s'),
                   loop_wall_s=s.get('wall_time'),
                   control_rate_hz=s.get('control_rate_hz'),
                   real_time_factor=s.get('real_time_factor'),
                   command_timeouts=counters.get('command_timeouts', 0),
                   commands_late=counters.get('commands_late', 0),
                   diverged=s.get('diverged'), aborted=s.get('aborted'))
    else:
        with open(log_path, 'r', encoding='utf-8', errors='replace') as stream:
            res['error'] = 'no summary.json; log tail: ' + stream.read()[-1500:]
    return res, data


def run_clean(executor, composed, duration, work, probe, timeout, tries=2, mode='lockstep'):
    """:func:`run_stack` on a fresh private domain; once more on another if it was disturbed.

    A run is disturbed when its plant saw commands of another stamp (``commands_late``) or
    timed out: another graph on the same ROS_DOMAIN_ID (the machine is shared).
    """
    for attempt in range(tries):
        domain = common.private_domain_id()
        res, data = run_stack(executor, composed, duration, domain, work, probe, timeout,
                              mode)
        res['domain_id'] = domain
        res['attempt'] = attempt + 1
        if not (res.get('commands_late') or res.get('command_timeouts') or res.get('error')):
            break
    return res, data


def latencies(data, lockstep=True):
    """Per-hop and end-to-end latencies [us] from the probe's arrival times.

    The plant step (both commands -> next odometry) only means something in lockstep: in
    realtime the plant steps on its timer, whatever has arrived.
    """
    arr = {name: {st: t for st, t in rows if st >= 0} for name, rows in data.items()}
    out = {}
    for name, outs, ins in HOPS + (E2E,):
        vals = []
        for st, t_in0 in arr.get(ins[0], {}).items():
            t_in = [arr[i].get(st) for i in ins]
            t_out = [arr[o].get(st) for o in outs]
            if None in t_in or None in t_out:
                continue
            vals.append(max(t_out) - max(t_in))
        out[name] = common.summary(vals, 1e-3)
    odom = sorted(arr.get('odom', {}).items())
    cyc = [b[1] - a[1] for a, b in zip(odom, odom[1:])]
    out['cycle (odom k -> odom k+1)'] = common.summary(cyc, 1e-3)
    plant = []
    for (st, _), (_, t_next) in zip(odom, odom[1:] if lockstep else []):
        c = [arr.get('command1', {}).get(st), arr.get('command2', {}).get(st)]
        if None not in c:
            plant.append(t_next - max(c))
    out['plant step (both commands -> next odom)'] = common.summary(plant, 1e-3)
    return out


def ring_ceiling(executor, laps, work, processes=6):
    """Laps/s and lap p50/p99 [us] of a bare ``processes``-node ring (:mod:`ros_ring`)."""
    domain = common.private_domain_id()
    r = ros_ring.run_ring(processes, executor, laps, _env(domain), work)
    if 'error' in r:
        return {'executor': executor, 'processes': processes, 'error': r['error']}
    lap = r.pop('lap_ns')
    total = sum(lap) * 1e-9
    return {**r, 'domain_id': domain, 'laps_per_s': len(lap) / total if total > 0 else None,
            'lap_us': common.summary(lap, 1e-3)}


def run(duration, baseline, composed, timeout, ring_laps=3000):
    work = tempfile.mkdtemp(prefix='paduav-bench-ros-')
    configs = [('single', False), ('events', False)]
    if composed:
        configs.append(('events', True))
    res = {'duration_s': duration, 'work_dir': work, 'runs': []}
    for executor, comp in configs:
        entry = {'executor': executor, 'composed': comp}
        if baseline:
            entry['baseline'], _ = run_clean(executor, comp, duration, work, False, timeout)
        entry['probed'], data = run_clean(executor, comp, duration, work, True, timeout)
        entry['latency_us'] = latencies(data) if data else None
        res['runs'].append(entry)
    # paced: the plant steps at the control rate on wall time (--mode realtime), so the loop
    # is not saturating the machine; the latency a flying system sees
    res['realtime'] = []
    for executor in ('single', 'events'):
        entry = {'executor': executor, 'composed': False, 'mode': 'realtime'}
        entry['probed'], data = run_clean(executor, False, duration, work, True, timeout,
                                          mode='realtime')
        entry['latency_us'] = latencies(data, lockstep=False) if data else None
        res['realtime'].append(entry)
    if ring_laps > 0:
        res['ring'] = [ring_ceiling(kind, ring_laps, work) for kind in ('single', 'events')]
    e2e = [r['latency_us'][E2E[0]]['p99'] for r in res['runs'] + res['realtime']
           if r['latency_us'] and not r['composed'] and r['latency_us'][E2E[0]]['n']]
    rates = [r.get('baseline', r['probed']).get('steps_per_s') or 0.0 for r in res['runs']
             if not r['composed']]
    res['target'] = {'loop_hz': 1000.0, 'e2e_p99_us': 2000.0}
    res['target_met'] = {'loop_1khz': any(x >= 1000.0 for x in rates),
                         'e2e_p99_within_2ms': any(x <= 2000.0 for x in e2e)}
    return res


def _label(r):
    name = {'single': 'SingleThreadedExecutor', 'events': 'EventsExecutor'}[r['executor']]
    return name + (', all nodes composed in 1 process' if r['composed'] else
                   ', 7 processes')


def render(res):
    rows = []
    for r in res['runs']:
        b = r.get('baseline') or {}
        p = r['probed']
        rows.append([_label(r), common.fmt(b.get('steps_per_s'), 0),
                     common.fmt(p.get('steps_per_s'), 0), p.get('steps', '-'),
                     p.get('command_timeouts', '-'), str(p.get('exit_code'))])
    text = common.table(['lockstep case 1', 'steps/s (no probe)', 'steps/s (probed)',
                         'steps', 'timeouts', 'exit'], rows)
    names = [h[0] for h in HOPS] + [E2E[0], 'cycle (odom k -> odom k+1)',
                                     'plant step (both commands -> next odom)']
    heads = ['latency [us], p50 / p99']
    cols = res['runs'] + res.get('realtime', [])
    for r in cols:
        heads.append(_label(r).replace(', 7 processes', '').replace(
            ', all nodes composed in 1 process', ', composed') +
            (', realtime 200 Hz' if r.get('mode') == 'realtime' else ', lockstep'))
    rows = []
    for n in names:
        row = [n]
        for r in cols:
            lat = (r.get('latency_us') or {}).get(n)
            if not lat or not lat.get('n'):
                row.append('-')
            else:
                row.append(f'{lat["median"]:.0f} / {lat["p99"]:.0f}')
        rows.append(row)
    text += '\n\n' + common.table(heads, rows)
    for r in cols:
        for key in ('baseline', 'probed'):
            if r.get(key, {}).get('error'):
                text += f'\n\n{_label(r)} ({key}) failed: {r[key]["error"][-600:]}'
    if res.get('ring'):
        rows = []
        for g in res['ring']:
            name = {'single': 'SingleThreadedExecutor', 'events': 'EventsExecutor'}[g['executor']]
            if g.get('error'):
                rows.append([f'{name}, {g["processes"]} processes', g['error'], '', ''])
                continue
            rows.append([f'{name}, {g["processes"]} processes', common.fmt(g['laps_per_s'], 0),
                         f'{g["lap_us"]["median"]:.0f} / {g["lap_us"]["p99"]:.0f}',
                         g['laps']])
        text += ('\n\nCeiling in the same run: a bare ring of relaying rclpy processes, no '
                 'computation (ros_ring.py; one lap = as many DDS deliveries in series as a '
                 'lockstep period of the stack)\n\n')
        text += common.table(['bare ring', 'laps/s', 'lap [us], p50 / p99', 'laps'], rows)
    met = res['target_met']
    text += (f'\n\nCase 1, {res["duration_s"]:g} s simulated (200 Hz control, 5 physics substeps'
             f' per step), lockstep (as fast as the loop goes) or realtime (the plant paced at '
             f'200 Hz on wall time, 7 processes), a private ROS_DOMAIN_ID per run. Latencies '
             f'from the probe (arrival times matched by stamp).\nTarget 1 kHz loop: '
             f'{"met" if met["loop_1khz"] else "NOT met"}; end-to-end p99 <= 2 ms: '
             f'{"met" if met["e2e_p99_within_2ms"] else "NOT met"} (separate processes).')
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=4.0, help='case 1 simulated time [s]')
    ap.add_argument('--no-baseline', action='store_true', help='skip the runs without probe')
    ap.add_argument('--no-composed', action='store_true', help='skip the composed run')
    ap.add_argument('--timeout', type=float, default=120.0, help='wall limit per run [s]')
    ap.add_argument('--ring-laps', type=int, default=3000,
                    help='laps of the bare-ring ceiling measurement (0 skips it)')
    args = ap.parse_args(argv)
    res = run(args.duration, not args.no_baseline, not args.no_composed, args.timeout,
              args.ring_laps)
    common.emit('ros_stack', 'ROS 2 stack, lockstep', render(res), res)
    return 0


if __name__ == '__main__':
    sys.exit(main())
