"""Profile of the controller step and the simulator step (pyinstrument, bench venv only).

Two profiled workloads, each in this process:

- ``controller``: ``PaduavController.update`` replayed over the recorded case 1 stream (the
  same stream as ``bench_controller.py``);
- ``simulator``: the headless case 1 run (``paduav_sim.scenario.run``, files off).

For each, the functions with the largest self time (time spent in the function's own code, not
in its callees) and the largest total time are listed; the full call trees are written as text
to ``results/profile_<name>.txt``.

Usage: ``python bench/bench_profile.py [--duration S]`` (``bench/run`` does this).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

TOP = 12


def _walk(frame, acc, stack):
    if frame.is_synthetic:
        return
    key = (frame.function, frame.file_path or '', frame.line_no)
    entry = acc.setdefault(key, [0.0, 0.0])
    entry[0] += frame.time - sum(c.time for c in frame.children if not c.is_synthetic)
    if key not in stack:        # recursion: count the total time once
        entry[1] += frame.time
    stack.add(key)
    for child in frame.children:
        _walk(child, acc, stack)
    stack.discard(key)


def hot_spots(session, top=TOP):
    """``(by self time, by total time)`` lists of dicts from a pyinstrument session."""
    root = session.root_frame()
    acc = {}
    if root is not None:
        _walk(root, acc, set())
    total = session.duration or 1.0

    def rows(idx):
        items = sorted(((k, v) for k, v in acc.items() if not k[1].startswith(common.BENCH_DIR)),
                       key=lambda kv: -kv[1][idx])[:top]
        return [{'function': k[0], 'file': _short(k[1]), 'line': k[2],
                 'self_s': v[0], 'total_s': v[1], 'self_pct': 100.0 * v[0] / total,
                 'total_pct': 100.0 * v[1] / total} for k, v in items]
    return rows(0), rows(1)


def _short(path):
    for marker in ('site-packages/', 'src/paduav_control/', 'src/paduav_sim/', 'lib/python3'):
        if marker in path:
            return path.split(marker, 1)[1]
    return path


def profile(fn, interval):
    from pyinstrument import Profiler
    prof = Profiler(interval=interval)
    prof.start()
    fn()
    prof.stop()
    return prof


def controller_workload(duration, passes):
    from bench_controller import record_stream

    from paduav_control.core.controller import PaduavController
    from paduav_control.core.params import load_params
    params = load_params()
    stream = record_stream(params, duration)
    ctrl = PaduavController(params)

    def work():
        for _ in range(passes):
            ctrl.reset()
            for meas, ref, dt in stream:
                ctrl.update(meas, ref, dt)
    return work, len(stream) * passes


def simulator_workload(duration):
    from paduav_control.core.params import load_params
    from paduav_sim import scenario
    params = load_params()
    scn = scenario.load_scenario('case1')

    def work():
        scenario.run(scn, 'singularity_free', params, duration=duration, seed=0, ideal=False,
                     out_dir=None, plots=False)
    return work, int(round(duration * 1000))


def render(res):
    parts = []
    for name in ('controller', 'simulator'):
        r = res[name]
        rows = [[f'{h["function"]}', f'{h["file"]}:{h["line"]}', common.fmt(h['self_pct']),
                 common.fmt(h['total_pct'])] for h in r['by_self']]
        parts.append(f'### {name}: {r["what"]}, {r["duration_s"]:.2f} s profiled\n\n'
                     'Top by self time:\n\n'
                     + common.table(['function', 'where', 'self %', 'total %'], rows))
        rows = [[f'{h["function"]}', f'{h["file"]}:{h["line"]}', common.fmt(h['total_pct'])]
                for h in r['by_total']]
        parts.append('Top by total time:\n\n'
                     + common.table(['function', 'where', 'total %'], rows))
    return '\n\n'.join(parts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=10.0, help='case 1 simulated time [s]')
    ap.add_argument('--interval', type=float, default=0.0002, help='sampling interval [s]')
    args = ap.parse_args(argv)
    res = {'interval_s': args.interval}
    work, n = controller_workload(25.0, 2)
    prof = profile(work, args.interval)
    by_self, by_total = hot_spots(prof.last_session)
    res['controller'] = {'what': f'PaduavController.update x {n}', 'steps': n,
                         'duration_s': prof.last_session.duration,
                         'by_self': by_self, 'by_total': by_total}
    with open(os.path.join(common.RESULTS_DIR, 'profile_controller.txt'), 'w',
              encoding='utf-8') as stream:
        stream.write(prof.output_text(unicode=False, color=False))
    work, n = simulator_workload(args.duration)
    prof = profile(work, args.interval)
    by_self, by_total = hot_spots(prof.last_session)
    res['simulator'] = {'what': f'scenario.run case 1, {args.duration:g} s ({n} physics steps)',
                        'steps': n, 'duration_s': prof.last_session.duration,
                        'by_self': by_self, 'by_total': by_total}
    with open(os.path.join(common.RESULTS_DIR, 'profile_simulator.txt'), 'w',
              encoding='utf-8') as stream:
        stream.write(prof.output_text(unicode=False, color=False))
    common.emit('profile', 'Profile hot spots (pyinstrument)', render(res), res)
    return 0


if __name__ == '__main__':
    sys.exit(main())
