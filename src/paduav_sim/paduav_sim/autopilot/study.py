"""The deploy-path study: every profile x tune x case through the in-process autopilot chain.

Usage::

    python3 -m paduav_sim.autopilot.study --out out/deploy_path [--jobs 2] [--duration S]
        [--cases case1 case2] [--profiles ...] [--tunes stock hinged] [--config FILE]

Each run is ``scenario.run(..., actuation={'kind': 'autopilot', ...})`` (seed 0, paper
conditions); ``results.json`` keeps every summary and ``results.md`` the table of
docs/deploy_path.md. The bounds are the direct path's case 1 bounds of issue 15: final body-x
error <= 5 deg, position error <= 0.5 m throughout and <= 0.2 m at the end.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import os
import sys

BOUNDS = {'final_x_axis_error_deg': 5.0, 'max_position_error': 0.5,
          'final_position_error': 0.2}


def holds_vertical(summary):
    """True when the run did not diverge and ends within 5 deg of the body-x reference."""
    x = summary.get('final_x_axis_error_deg')
    return not summary.get('diverged') and x is not None and \
        x <= BOUNDS['final_x_axis_error_deg']


def holds(summary):
    """True when a run stays within :data:`BOUNDS` and did not diverge."""
    if summary.get('diverged'):
        return False
    return all(summary.get(k) is not None and summary[k] <= v for k, v in BOUNDS.items())


def run_one(case, profile, tune, duration=None, seed=0, out_dir=None, config=None):
    """One run; returns its summary (``profile`` 'direct' runs today's path).

    ``config``: a (partial) parameter file over ``config/paduav.yaml`` (None: the shipped file).
    """
    import warnings

    from paduav_control.core.params import load_params
    from paduav_sim import scenario
    warnings.simplefilter('ignore', RuntimeWarning)
    scn = scenario.load_scenario(case)
    act = None if profile == 'direct' else {'kind': 'autopilot', 'profile': profile,
                                            'tune': tune}
    summary, _ = scenario.run(scn, params=load_params(config) if config else None,
                              duration=duration, seed=seed, plots=False, actuation=act,
                              out_dir=out_dir)
    summary['holds'] = holds(summary)
    return summary


def row(s):
    """One markdown table row of a summary."""
    def f(key, fmt='{:.3f}'):
        v = s.get(key)
        return '-' if v is None else fmt.format(v)
    if s.get('diverged'):
        vertical = '**no, diverged at %.1f s**' % s['diverged_at']
    else:
        vertical = 'yes' if holds_vertical(s) else '**no**'
    within = 'yes' if holds(s) else '**no**'
    return (f"| {s['scenario']} | {s.get('profile', 'direct')} | {s.get('tune', '-')} "
            f"| {vertical} | {within} "
            f"| {f('rms_position_error')} / {f('max_position_error')} / "
            f"{f('final_position_error')} | {f('final_x_axis_error_deg', '{:.2f}')} "
            f"| {f('final_attitude_error_deg', '{:.2f}')} "
            f"| {f('torque_saturation_pct', '{:.1f}')} |")


HEADER = ('| case | profile | tune | holds the vertical | within the bounds '
          '| RMS / max / final position error [m] | final body-x error [deg] '
          '| final attitude error [deg] | torque saturation [%] |\n'
          '| --- | --- | --- | --- | --- | --- | --- | --- | --- |')


def table(results):
    """The markdown table of a list of summaries."""
    return '\n'.join([HEADER] + [row(s) for s in results])


def main(argv=None):
    """Run the study and write ``results.json`` and ``results.md`` into ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', required=True)
    ap.add_argument('--cases', nargs='+', default=['case1', 'case2'])
    ap.add_argument('--profiles', nargs='+',
                    default=['attitude_thrust', 'rates_thrust', 'actuator_controls'])
    ap.add_argument('--tunes', nargs='+', default=['stock', 'hinged'])
    ap.add_argument('--duration', type=float, default=None)
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--config', default=None,
                    help='parameter file over config/paduav.yaml (the docs: the paper profile)')
    ap.add_argument('--trajectories', action='store_true',
                    help="also write each run's trajectory.csv and summary.json")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    runs = [(c, p, t) for c in args.cases for p in args.profiles for t in args.tunes]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futs = [pool.submit(run_one, c, p, t, args.duration, 0,
                            os.path.join(args.out, f'{c}_{p}_{t}') if args.trajectories
                            else None, args.config) for c, p, t in runs]
        results = [f.result() for f in futs]
    with open(os.path.join(args.out, 'results.json'), 'w', encoding='utf-8') as stream:
        json.dump(results, stream, indent=1, default=str)
    text = table(results)
    with open(os.path.join(args.out, 'results.md'), 'w', encoding='utf-8') as stream:
        stream.write(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
