"""Benchmark 2: speed of the headless case 1 run beside RotorPy's ``simulate()`` of a hover.

PADUAV: ``paduav_sim.scenario.run`` of case 1 (1 kHz RKMK4 physics, 200 Hz control, noise,
feedback delays, disturbance and rotor lag on, no files written), the whole loop as the
``scenario`` executable runs it. Reported as real-time factor (simulated time / wall time) and
physics steps per second, by wall time and by process CPU time (the machine is shared: the CPU
figure is less disturbed by other load).

RotorPy: ``rotorpy.simulate.simulate`` of the hummingbird hovering (``HoverTraj``), its default
``Multirotor`` (aerodynamics on, ``solve_ivp`` RK45 each step), ``SE3Control``, IMU and motion
capture, at ``t_step`` = 1 ms, i.e. the same physics rate. RotorPy takes seconds per simulated
second, so the comparison uses a common simulated time ``--compare-duration`` (default 3 s) for
both simulators: PADUAV case 1's first seconds are run just before and just after RotorPy (the
two runs bracket it under the same load) and the ratio of physics steps per second is taken
against their mean. The full 25 s case 1 run gives the real-time factor against the target.

Both physics backends are run (``sim.physics_backend``): the compiled kernel
``paduav_sim._physics`` (the default, and every row not marked otherwise) and the pure-Python
reference, full run and physics alone, so the speed-up is measured in the same run.

Usage: ``python bench/bench_simulator.py [--duration S] [--compare-duration S]`` with the bench
venv's Python and ``src/paduav_control:src/paduav_sim`` plus the installed paduav_sim (for the
compiled kernel) on PYTHONPATH (``bench/run``).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402
import numpy as np  # noqa: E402

from paduav_control.core.params import load_params  # noqa: E402
from paduav_sim import scenario  # noqa: E402

RATE_HZ = 1000.0


def with_backend(backend):
    """Parameters (config/paduav.yaml) with ``sim.physics_backend`` set."""
    params = load_params()
    params.raw.setdefault('sim', {})['physics_backend'] = backend
    return params


def run_paduav(params, duration):
    scn = scenario.load_scenario('case1')
    with common.Stopwatch() as sw:
        summary, _ = scenario.run(scn, 'singularity_free', params, duration=duration, seed=0,
                                  ideal=False, out_dir=None, plots=False)
    sim_time = summary['duration_simulated']
    steps = sim_time * summary['physics_rate_hz']
    return {
        'sim_time': sim_time, 'physics_steps': int(round(steps)),
        'physics_rate_hz': summary['physics_rate_hz'],
        'control_rate_hz': summary['control_rate_hz'],
        'wall': sw.wall, 'cpu': sw.cpu,
        'loop_wall': summary['wall_time'],
        'rtf_wall': sim_time / sw.wall, 'rtf_cpu': sim_time / sw.cpu,
        'steps_per_s_wall': steps / sw.wall, 'steps_per_s_cpu': steps / sw.cpu,
        'diverged': summary.get('diverged'),
        'rms_position_error': summary.get('rms_position_error'),
        'physics_backend': params.raw['sim']['physics_backend'],
    }


def run_physics_only(params, duration):
    """``SimWorld.advance`` alone (held hover command, no controller, sensing or logging)."""
    from paduav_control.core.types import SubplaneCommand
    from paduav_sim.world import SimWorld
    scn = scenario.resolve(scenario.load_scenario('case1'), params=params)
    world = SimWorld(params, seed=0, ideal=False)
    world.reset(scn.initial)
    hover = 0.5 * float(params.vehicle.mass_total) * float(params.vehicle.gravity)
    world.apply(SubplaneCommand(subplane=1, thrust=hover), SubplaneCommand(subplane=2,
                                                                             thrust=hover))
    dt = world.control_period
    n = int(round(duration / dt))
    with common.Stopwatch() as sw:
        for _ in range(n):
            world.advance(dt)
    sim_time = n * dt
    steps = sim_time / world.h
    return {
        'sim_time': sim_time, 'physics_steps': int(round(steps)),
        'physics_rate_hz': 1.0 / world.h, 'wall': sw.wall, 'cpu': sw.cpu,
        'rtf_wall': sim_time / sw.wall, 'rtf_cpu': sim_time / sw.cpu,
        'steps_per_s_wall': steps / sw.wall, 'steps_per_s_cpu': steps / sw.cpu,
        'us_per_physics_step_cpu': 1e6 * sw.cpu / steps,
        'physics_backend': world.physics_backend,
    }


def run_rotorpy(duration):
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World

    vehicle = Multirotor(quad_params)
    ctrl = SE3Control(quad_params)
    imu = Imu(p_BS=np.zeros(3), R_BS=np.eye(3), sampling_rate=RATE_HZ)
    # RotorPy's Environment defaults for the motion capture
    mocap_params = {'pos_noise_density': 0.0005 * np.ones(3),
                    'vel_noise_density': 0.0010 * np.ones(3),
                    'att_noise_density': 0.0005 * np.ones(3),
                    'rate_noise_density': 0.0005 * np.ones(3),
                    'vel_artifact_max': 5, 'vel_artifact_prob': 0.001,
                    'rate_artifact_max': 1, 'rate_artifact_prob': 0.0002}
    mocap = MotionCapture(sampling_rate=RATE_HZ, mocap_params=mocap_params,
                          with_artifacts=False)
    world = World.empty((-3, 3, -3, 3, -3, 3))
    x0 = dict(vehicle.initial_state)
    with common.Stopwatch() as sw:
        out = simulate(world, x0, vehicle, ctrl, HoverTraj(), NoWind(), imu, mocap,
                       NullEstimator(), duration, 1.0 / RATE_HZ, 0.25, use_mocap=False,
                       terminate=False)
    steps = len(out[0]) - 1
    sim_time = steps / RATE_HZ
    return {
        'sim_time': sim_time, 'physics_steps': steps, 'physics_rate_hz': RATE_HZ,
        'control_rate_hz': RATE_HZ, 'wall': sw.wall, 'cpu': sw.cpu,
        'rtf_wall': sim_time / sw.wall, 'rtf_cpu': sim_time / sw.cpu,
        'steps_per_s_wall': steps / sw.wall, 'steps_per_s_cpu': steps / sw.cpu,
        'exit_status': str(out[8]),
        'final_position': [float(x) for x in out[1]['x'][-1]],
    }


def run(duration, compare_duration):
    params = with_backend('compiled')   # fails clearly when the kernel is not built
    python = with_backend('python')
    run_paduav(params, 0.5)     # warm-up: imports, caches
    res = {'rate_hz': RATE_HZ, 'compare_duration': compare_duration}
    res['paduav_case1_full'] = run_paduav(params, duration)
    res['paduav_case1_full_python_physics'] = run_paduav(python, duration)
    res['same_result_both_backends'] = (
        res['paduav_case1_full']['rms_position_error'] ==
        res['paduav_case1_full_python_physics']['rms_position_error'])
    before = run_paduav(params, compare_duration)
    try:
        import rotorpy  # noqa: F401
        rot = run_rotorpy(compare_duration)
    except ImportError as exc:
        rot = {'error': f'rotorpy not installed: {exc}'}
    after = run_paduav(params, compare_duration)
    res['paduav_physics_only'] = run_physics_only(params, compare_duration)
    res['paduav_physics_only_python'] = run_physics_only(python, compare_duration)
    res['physics_speedup_compiled_vs_python_cpu'] = (
        res['paduav_physics_only_python']['us_per_physics_step_cpu'] /
        res['paduav_physics_only']['us_per_physics_step_cpu'])
    res['full_run_speedup_compiled_vs_python_cpu'] = (
        res['paduav_case1_full_python_physics']['cpu'] / res['paduav_case1_full']['cpu'])
    res['paduav_case1_compare_before'] = before
    res['paduav_case1_compare_after'] = after
    res['rotorpy_hover'] = rot
    if 'error' not in rot:
        for kind in ('wall', 'cpu'):
            key = f'steps_per_s_{kind}'
            mean = 0.5 * (before[key] + after[key])
            res[f'ratio_steps_per_s_{kind}'] = mean / rot[key]
    res['target'] = {'real_time_factor': 200.0}
    res['target_met'] = res['paduav_case1_full']['rtf_wall'] >= 200.0
    return res


def render(res):
    full = res['paduav_case1_full']
    b, a = res['paduav_case1_compare_before'], res['paduav_case1_compare_after']
    rot = res['rotorpy_hover']
    rows = []

    def row(name, r):
        rows.append([name, common.fmt(r['sim_time'], 2), r['physics_steps'],
                     common.fmt(r['wall'], 2), common.fmt(r['rtf_wall'], 2),
                     common.fmt(r['steps_per_s_wall'], 0), common.fmt(r['rtf_cpu'], 2),
                     common.fmt(r['steps_per_s_cpu'], 0)])

    row('PADUAV case 1, full run', full)
    row('PADUAV case 1, full run, Python physics', res['paduav_case1_full_python_physics'])
    row('PADUAV case 1, compare window (before)', b)
    if 'error' in rot:
        rows.append(['RotorPy hover', rot['error'], '', '', '', '', '', ''])
    else:
        row('RotorPy simulate() hover', rot)
    row('PADUAV case 1, compare window (after)', a)
    row('PADUAV physics only (SimWorld.advance, held command)', res['paduav_physics_only'])
    row('PADUAV physics only, Python physics', res['paduav_physics_only_python'])
    if 'ratio_steps_per_s_wall' in res:
        rows.append(['ratio PADUAV / RotorPy (steps/s)', '', '', '', '',
                     common.fmt(res['ratio_steps_per_s_wall'], 1), '',
                     common.fmt(res['ratio_steps_per_s_cpu'], 1)])
    text = common.table(['simulator (1 kHz physics)', 'sim [s]', 'steps', 'wall [s]',
                         'RTF wall', 'steps/s wall', 'RTF cpu', 'steps/s cpu'], rows)
    text += (f'\n\nPADUAV rows use the compiled physics kernel (sim.physics_backend: compiled) '
             f'unless marked "Python physics" (the pure-Python reference; same result bit for '
             f'bit: {res["same_result_both_backends"]}). Compiled / Python speed-up, CPU time: '
             f'physics alone {res["physics_speedup_compiled_vs_python_cpu"]:.1f}x, full run '
             f'{res["full_run_speedup_compiled_vs_python_cpu"]:.1f}x.'
             f'\nPADUAV: headless case 1 (200 Hz control, noise, delays, disturbance, rotor '
             f'lag on). RotorPy: hummingbird hover, RK45 solve_ivp per 1 ms step, SE3Control, '
             f'IMU and mocap every step. Same simulated time for both in the comparison: '
             f'{res["compare_duration"]:g} s (RotorPy needs about 2-3 s of wall time per '
             f'simulated second here; --compare-duration 25 compares the whole case).'
             f'\nTarget real-time factor >= 200: '
             f'{"met" if res["target_met"] else "NOT met"} '
             f'(full run RTF {full["rtf_wall"]:.1f} wall, {full["rtf_cpu"]:.1f} CPU).')
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=25.0, help='case 1 full run [s]')
    ap.add_argument('--compare-duration', type=float, default=3.0,
                    help='simulated time of the RotorPy comparison [s]')
    args = ap.parse_args(argv)
    res = run(args.duration, args.compare_duration)
    common.emit('simulator', 'Simulator speed', render(res), res)
    return 0


if __name__ == '__main__':
    sys.exit(main())
