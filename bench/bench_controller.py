"""Benchmark 1: cost of one PADUAV control step beside RotorPy's ``SE3Control.update``.

The state stream is realistic: the headless case 1 loop (noise, delays, disturbance on) is run
once with the real controller, and every (delayed measurement, reference, dt) it fed the
controller is recorded. That stream is then replayed ``--passes`` times (controller reset at the
start of each pass). Within one loop iteration, in the same process and interleaved:

1. ``PaduavController.update`` (the full step, as the headless runner calls it);
2. the same chain stage by stage on a second controller (position controller, allocation,
   attitude controller, thrust allocation, both joint trackers), each stage timed alone;
3. RotorPy's ``SE3Control.update`` (hummingbird parameters) on the same state and reference.

Times are ``time.perf_counter_ns`` around each call (its own cost is measured and reported).

Usage: ``python bench/bench_controller.py [--passes N] [--duration S]`` with the bench venv's
Python and ``src/paduav_control:src/paduav_sim`` on PYTHONPATH (``bench/run`` does this).
"""

import argparse
import gc
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402
import numpy as np  # noqa: E402

from paduav_control.core.controller import PaduavController  # noqa: E402
from paduav_control.core.errors import finite_floats  # noqa: E402
from paduav_control.core.params import load_params  # noqa: E402
from paduav_control.core.so3 import _quat_to_mat  # noqa: E402
from paduav_sim import scenario  # noqa: E402
from paduav_sim.world import SimWorld  # noqa: E402

STAGES = ('position', 'allocation', 'attitude', 'thrust_allocation', 'joint_trackers')


def record_stream(params, duration, seed=0):
    """Run case 1 headless (closed loop) and return [(meas, ref, dt)] fed to the controller."""
    scn = scenario.resolve(scenario.load_scenario('case1'), params=params)
    world = SimWorld(params, seed=seed, ideal=False)
    ctrl = PaduavController(params)
    traj = scn.reference
    dt = world.control_period
    world.reset(scn.initial)
    delays = world.make_delays()
    delays.prime(world.sense())
    stream = []
    for _ in range(int(round(duration / dt))):
        t = world.t
        delays.push(world.sense())
        meas = delays.get(t)
        ref = traj.sample(t)
        out = ctrl.update(meas, ref, dt)
        stream.append((meas, ref, dt))
        world.apply(out.commands[0], out.commands[1])
        world.advance(dt)
    return stream


def rotorpy_inputs(stream):
    """The same stream as RotorPy's state / flat-output dicts (built before timing)."""
    out = []
    z3 = np.zeros(3)
    for meas, ref, _ in stream:
        state = {'x': np.array(meas.p, dtype=float), 'v': np.array(meas.v, dtype=float),
                 'q': np.array(meas.q, dtype=float), 'w': np.array(meas.omega, dtype=float)}
        flat = {'x': np.array(ref.p, dtype=float), 'x_dot': np.array(ref.v, dtype=float),
                'x_ddot': np.array(ref.a, dtype=float),
                'x_dddot': np.array(getattr(ref, 'j', z3), dtype=float), 'x_ddddot': z3,
                'yaw': float(ref.psi), 'yaw_dot': float(getattr(ref, 'psi_dot', 0.0)),
                'yaw_ddot': 0.0}
        out.append((float(meas.t), state, flat))
    return out


class StagedChain:
    """The chain of ``PaduavController.update`` called stage by stage, each stage timed.

    The stages are the modules' float forms that ``PaduavController.update`` chains; the input
    conversion (``finite_floats``) is done before the first clock read.
    """

    def __init__(self, ctrl):
        self.c = ctrl

    def step(self, meas, ref, dt, clock, acc):
        c = self.c
        p, v, q, om, beta, bdot = (finite_floats(f, getattr(meas, f), n) for f, n in (
            ('p', 3), ('v', 3), ('q', 4), ('omega', 3), ('beta', 2), ('beta_dot', 2)))
        pd, vd, ad = (finite_floats(f, getattr(ref, f), 3) for f in ('p', 'v', 'a'))
        theta, psi = float(ref.theta), float(ref.psi)

        t0 = clock()
        F = c.position.force(p, v, pd, vd, ad)
        t1 = clock()
        R0d, F0, amem = c.allocator.allocate(F, theta, psi, c.alloc_memory, dt)
        t2 = clock()
        tau, attmem = c.attitude.torque(_quat_to_mat(q), om, R0d, amem.omega_d,
                                        amem.omega_dot_d, c.att_memory)
        t3 = clock()
        tmem = c.thrust_memory or c.thrust.initial_memory(beta)
        split, tmem = c.thrust.allocate(F0[0], F0[2], tau, tmem, dt)
        t4 = clock()
        for i in (0, 1):
            c.joint.torque(beta[i], bdot[i], split.beta_d[i], split.beta_dot_d[i])
        t5 = clock()
        c.alloc_memory, c.att_memory, c.thrust_memory = amem, attmem, tmem
        acc[0].append(t1 - t0)
        acc[1].append(t2 - t1)
        acc[2].append(t3 - t2)
        acc[3].append(t4 - t3)
        acc[4].append(t5 - t4)


def timer_overhead_ns(clock, n=20000):
    """Median cost of one back-to-back pair of clock reads [ns]."""
    d = []
    for _ in range(n):
        a = clock()
        b = clock()
        d.append(b - a)
    d.sort()
    return d[len(d) // 2]


def run(passes, duration, warmup=500):
    params = load_params()
    t_rec = time.perf_counter()
    stream = record_stream(params, duration)
    t_rec = time.perf_counter() - t_rec
    try:
        import rotorpy
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.hummingbird_params import quad_params
        rp = SE3Control(quad_params)
        rp_in = rotorpy_inputs(stream)
        rp_version = getattr(rotorpy, '__version__', None)
        if rp_version is None:
            from importlib.metadata import version
            rp_version = version('rotorpy')
    except ImportError as exc:
        rp, rp_in, rp_version = None, None, f'not installed ({exc})'

    full_ctrl = PaduavController(params)
    staged = StagedChain(PaduavController(params))
    # 'wall': time.perf_counter_ns (what a loop sees, preemption included);
    # 'cpu': time.thread_time_ns (this thread's CPU time: time preempted by other jobs of the
    # shared machine is not counted). Passes alternate between the two clocks.
    clocks = {'wall': time.perf_counter_ns, 'cpu': time.thread_time_ns}
    acc = {k: {'full': [], 'rot': [], 'alone': [], 'stages': [[] for _ in STAGES]}
           for k in clocks}
    staged_ok = True

    # warm-up (not recorded)
    for i in range(min(warmup, len(stream))):
        meas, ref, dt = stream[i]
        full_ctrl.update(meas, ref, dt)
        if rp is not None:
            rp.update(*rp_in[i])
    try:
        staged.step(*stream[0], time.perf_counter_ns, [[] for _ in STAGES])
    except Exception as exc:  # noqa: BLE001 - the core API may change under us
        staged_ok = f'stage-by-stage timing failed: {type(exc).__name__}: {exc}'

    wall0 = time.perf_counter()
    for k in range(4 * passes):
        kind = 'wall' if k % 2 == 0 else 'cpu'
        clock = clocks[kind]
        full, rot, stage_acc = acc[kind]['full'], acc[kind]['rot'], acc[kind]['stages']
        full_ctrl.reset()
        staged.c.reset()
        if k % 4 >= 2:
            # PADUAV alone, back to back (no other code between the steps)
            alone = acc[kind]['alone']
            for meas, ref, dt in stream:
                a = clock()
                full_ctrl.update(meas, ref, dt)
                b = clock()
                alone.append(b - a)
            continue
        for i, (meas, ref, dt) in enumerate(stream):
            a = clock()
            full_ctrl.update(meas, ref, dt)
            b = clock()
            full.append(b - a)
            if staged_ok is True:
                staged.step(meas, ref, dt, clock, stage_acc)
            if rp is not None:
                t_, st, fl = rp_in[i]
                a = clock()
                rp.update(t_, st, fl)
                b = clock()
                rot.append(b - a)
    wall = time.perf_counter() - wall0

    us = 1e-3
    res = {
        'steps': len(acc['wall']['full']), 'passes_per_clock': passes,
        'stream_steps': len(stream),
        'stream': f'case1 headless closed loop, {duration:g} s at '
                  f'{1.0 / stream[0][2]:g} Hz, noise/delays/disturbance on, seed 0',
        'record_seconds': t_rec, 'loop_wall_seconds': wall,
        'timer_overhead_ns': {k: timer_overhead_ns(c) for k, c in clocks.items()},
        'gc_enabled': gc.isenabled(), 'rotorpy_version': rp_version,
    }
    for kind in clocks:
        a = acc[kind]
        res[kind] = {
            'paduav_full_us': common.summary(a['full'], us),
            'paduav_full_alone_us': common.summary(a['alone'], us),
            'rotorpy_se3_us': common.summary(a['rot'], us) if a['rot'] else None,
            'stages_us': ({name: common.summary(a['stages'][j], us)
                           for j, name in enumerate(STAGES)} if staged_ok is True else staged_ok),
        }
        if a['rot']:
            f, r = res[kind]['paduav_full_us'], res[kind]['rotorpy_se3_us']
            res[kind]['ratio_paduav_over_rotorpy_median'] = f['median'] / r['median']
            res[kind]['ratio_paduav_over_rotorpy_p99'] = f['p99'] / r['p99']
    f = res['wall']['paduav_full_us']
    r = res['wall']['rotorpy_se3_us']
    rot = r is not None
    res['target'] = {'full_step_us': 50.0, 'not_slower_than_rotorpy': True}
    res['target_met'] = {
        'median_within_50us': f['median'] <= 50.0,
        'p99_within_50us': f['p99'] <= 50.0,
        'cpu_median_within_50us': res['cpu']['paduav_full_us']['median'] <= 50.0,
        'cpu_p99_within_50us': res['cpu']['paduav_full_us']['p99'] <= 50.0,
        'alone_cpu_median_within_50us': res['cpu']['paduav_full_alone_us']['median'] <= 50.0,
        'not_slower_than_rotorpy_median': rot and f['median'] <= r['median'],
    }
    return res


def render(res):
    w, c = res['wall'], res['cpu']

    def cells(x, y):
        return [common.fmt(x['median']), common.fmt(x['p99']), common.fmt(y['median']),
                common.fmt(y['p99']), x['n']]
    rows = [['PADUAV full step (PaduavController.update)']
            + cells(w['paduav_full_us'], c['paduav_full_us']),
            ['PADUAV full step, alone (back-to-back passes)']
            + cells(w['paduav_full_alone_us'], c['paduav_full_alone_us'])]
    if isinstance(w['stages_us'], dict):
        tw = tc = 0.0
        for name in STAGES:
            tw += w['stages_us'][name]['median']
            tc += c['stages_us'][name]['median']
            rows.append([f'  stage: {name}'] + cells(w['stages_us'][name], c['stages_us'][name]))
        rows.append(['  sum of stage medians', common.fmt(tw), '', common.fmt(tc), '', ''])
        rows.append(['  rest of update (input checks, output packing)',
                     common.fmt(w['paduav_full_us']['median'] - tw), '',
                     common.fmt(c['paduav_full_us']['median'] - tc), '', ''])
    else:
        rows.append([w['stages_us'], '', '', '', '', ''])
    if w['rotorpy_se3_us']:
        rows.append([f'RotorPy {res["rotorpy_version"]} SE3Control.update']
                    + cells(w['rotorpy_se3_us'], c['rotorpy_se3_us']))
        rows.append(['ratio PADUAV / RotorPy',
                     common.fmt(w['ratio_paduav_over_rotorpy_median'], 2),
                     common.fmt(w['ratio_paduav_over_rotorpy_p99'], 2),
                     common.fmt(c['ratio_paduav_over_rotorpy_median'], 2),
                     common.fmt(c['ratio_paduav_over_rotorpy_p99'], 2), ''])
    text = common.table(['controller step', 'wall median [us]', 'wall p99 [us]',
                         'CPU median [us]', 'CPU p99 [us]', 'steps per clock'], rows)
    met = res['target_met']
    ovh = res['timer_overhead_ns']

    def word(ok):
        return 'met' if ok else 'NOT met'
    text += (f'\n\nStream: {res["stream"]}; {res["passes_per_clock"]} passes per clock, '
             'passes alternating between the wall clock (perf_counter_ns) and the thread CPU '
             'clock (thread_time_ns, excludes time preempted by other jobs), PADUAV, its stages '
             'and RotorPy interleaved per step, then PADUAV alone. Clock-pair overhead '
             f'(included): wall {ovh["wall"]} ns, CPU '
             f'{ovh["cpu"]} ns.\nTarget full step <= 50 us (wall): median '
             f'{word(met["median_within_50us"])}, p99 {word(met["p99_within_50us"])}; CPU median '
             f'{word(met["cpu_median_within_50us"])}, CPU p99 {word(met["cpu_p99_within_50us"])}'
             f', alone CPU median {word(met["alone_cpu_median_within_50us"])}; not slower '
             f'than RotorPy (median): {word(met["not_slower_than_rotorpy_median"])}.')
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--passes', type=int, default=2, help='passes per clock (wall, CPU)')
    ap.add_argument('--duration', type=float, default=25.0, help='case 1 stream length [s]')
    args = ap.parse_args(argv)
    res = run(args.passes, args.duration)
    if not math.isfinite(res['wall']['paduav_full_us'].get('median', float('nan'))):
        return 1
    common.emit('controller', 'Controller step', render(res), res)
    return 0


if __name__ == '__main__':
    sys.exit(main())
