"""Headless scenario runner: the paper's Section 5 cases on the full dynamics, no ROS graph.

Usage::

    scenario --scenario case1 --controller singularity_free [--duration S] [--seed N]
             [--ideal] [--config PATH] [--scenario-dir DIR] [--no-plots]
             [--fail-on-divergence] --out DIR

``--scenario`` is a name looked up in ``config/scenarios/NAME.yaml`` (or a path to a YAML file).
Each control step (``sim.control_rate_hz``, default 200 Hz) at time t:

1. ``world.sense()`` draws a noisy undelayed sample stamped t, pushed into the per-stream
   :class:`paduav_sim.world.FeedbackDelays` (the same DelayLine the ROS subscriptions use);
2. the controller gets the delayed measurement and the flat reference at t;
3. its commands are applied (held) and the physics advances one control period
   (``sim.physics_rate_hz`` RKMK4 substeps, default 1 kHz).

Outputs in ``--out``: ``trajectory.csv`` (one row per control step: TRUE state at t, reference,
the commands applied from t), ``summary.json`` and the plots of :mod:`paduav_sim.plots`.
Divergence: the run stops at a non-finite state or command, or when ``|p - p_d|`` exceeds
``sim.divergence_position_error``; ``summary.json`` records it.
"""

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np

from paduav_control.core import reference as refgen, so3
from paduav_control.core.errors import InvalidInput, NumericalError
from paduav_control.core.params import convert_degrees, default_config_path, load_params
from paduav_control.core.types import BodyState

from .world import SimWorld

COLUMNS = (
    't', 'px', 'py', 'pz', 'px_d', 'py_d', 'pz_d',
    'qx', 'qy', 'qz', 'qw', 'qx_d', 'qy_d', 'qz_d', 'qw_d',
    'beta1', 'beta2', 'beta1_d', 'beta2_d',
    'T1', 'T2', 'tau1_x', 'tau1_y', 'tau1_z', 'tau2_x', 'tau2_y', 'tau2_z',
    'vx', 'vy', 'vz', 'vx_d', 'vy_d', 'vz_d', 'wx', 'wy', 'wz', 'beta1_dot', 'beta2_dot',
    'theta_ref', 'psi_ref', 'F_x', 'F_y', 'F_z', 'taub_x', 'taub_y', 'taub_z',
    'att_err', 'x_axis_err', 'pos_err', 'valid',
)


def scenario_dir():
    """Directory of the scenario YAML files: $PADUAV_SCENARIOS, the share dir, or the repo."""
    env = os.environ.get('PADUAV_SCENARIOS')
    if env:
        return env
    try:
        return os.path.join(os.path.dirname(default_config_path()), 'scenarios')
    except Exception:  # noqa: BLE001 - fall back to the repository layout
        here = os.path.dirname(os.path.abspath(__file__))
        return os.path.abspath(os.path.join(here, '..', '..', '..', 'config', 'scenarios'))


def load_scenario(name_or_path, directory=None):
    """Load a scenario YAML (degrees converted) by name or path; returns a dict."""
    import yaml
    path = name_or_path
    if not os.path.isfile(path):
        path = os.path.join(directory or scenario_dir(), f'{name_or_path}.yaml')
    if not os.path.isfile(path):
        raise FileNotFoundError(f'scenario {name_or_path!r} not found (looked for {path})')
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            doc = yaml.safe_load(stream)
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: malformed YAML: {exc}') from exc
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: expected a mapping')
    doc = convert_degrees(doc)
    doc.setdefault('name', os.path.splitext(os.path.basename(path))[0])
    doc['path'] = path
    return doc


def initial_state(scn):
    """BodyState from a scenario's ``initial:`` mapping (radians, SI)."""
    ini = scn.get('initial', {}) or {}
    R = so3.euler_zyx_to_matrix(ini.get('roll', 0.0), ini.get('pitch', 0.0), ini.get('yaw', 0.0))
    return BodyState(p=np.asarray(ini.get('p', [0.0, 0.0, 0.0]), dtype=float),
                     v=np.asarray(ini.get('v', [0.0, 0.0, 0.0]), dtype=float),
                     q=so3.matrix_to_quat(R),
                     omega=np.asarray(ini.get('omega', [0.0, 0.0, 0.0]), dtype=float),
                     beta=np.asarray(ini.get('beta', [0.0, 0.0]), dtype=float),
                     beta_dot=np.asarray(ini.get('beta_dot', [0.0, 0.0]), dtype=float), t=0.0)


_NAN2 = (math.nan, math.nan)
_NAN3 = (math.nan, math.nan, math.nan)


def _floats(x):
    """A vector (array or sequence) as a list of Python floats (float64 values unchanged)."""
    return x.tolist() if isinstance(x, np.ndarray) else [float(c) for c in x]


def _finite(x):
    """True when every entry of a sequence of floats is finite."""
    return all(map(math.isfinite, x))


def x_axis_error(R, theta, psi):
    """Angle [rad] between the body x axis and the reference one ``Rz(psi) Ry(theta) e1``.

    ``R``: the body-to-world rotation, (3, 3) or flat row-major (9,).
    """
    if isinstance(R, np.ndarray) and R.shape == (3, 3):
        x0, x1, x2 = R[0, 0], R[1, 0], R[2, 0]
    else:
        x0, x1, x2 = R[0], R[3], R[6]
    ct = math.cos(theta)
    dot = float(x0) * (math.cos(psi) * ct) + float(x1) * (math.sin(psi) * ct) - \
        float(x2) * math.sin(theta)
    return math.acos(max(-1.0, min(1.0, dot)))


def make_controller(params, name):
    """The control core's PaduavController with the chosen allocation."""
    from paduav_control.core.controller import PaduavController
    return PaduavController(params, allocation=name)


def run(scn, controller='singularity_free', params=None, duration=None, seed=0, ideal=False,
        out_dir=None, plots=True, actuation=None):
    """Run a scenario; returns ``(summary dict, table dict of arrays)``.

    Parameters
    ----------
    scn : dict from :func:`load_scenario`
    controller : 'singularity_free' or 'baseline'
    params : PaduavParams (default: :func:`load_params`)
    duration : simulated time [s] (default: the scenario's)
    seed : noise and disturbance seed
    ideal : no noise, delays, disturbance or rotor lag
    out_dir : write trajectory.csv, summary.json and plots there when given
    actuation : None (direct: the commands act on the plant) or a dict of
        :func:`paduav_sim.autopilot.chain.make_actuation` arguments (``kind``, ``profile``,
        ``tune``, ...): the commands then go through the bridge mapping to two simulated
        autopilots, whose rotors act on the plant
    """
    params = params or load_params()
    world = SimWorld(params, seed=seed, ideal=ideal)
    ctrl = make_controller(params, controller)
    if hasattr(ctrl, 'reset'):
        ctrl.reset()
    traj = refgen.from_config(scn.get('reference', {}))
    duration = float(scn.get('duration', 20.0) if duration is None else duration)
    dt = world.control_period
    substeps = world.control_period / world.h
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError('sim.physics_rate_hz must be a multiple of sim.control_rate_hz')
    bound = float(world.sim_cfg['divergence_position_error'])
    world.reset(initial_state(scn))
    delays = world.make_delays()
    delays.prime(world.sense())
    chain = None
    if actuation:   # the deploy chain instead of the direct path (paduav_sim.autopilot)
        from .autopilot.chain import make_actuation
        chain = make_actuation(world=world, seed=seed, **actuation)
        ctrl = chain.controller(ctrl)
    apply, advance = chain.bind() if chain else (world.apply, world.advance)
    n_steps = int(round(duration / dt))
    rows = []
    diverged, diverged_at, reason = False, None, ''
    last_cmds = None
    invalid = 0
    errors = 0
    wall0 = time.perf_counter()
    for _ in range(n_steps):
        t = world.t
        sample = world.sense()
        delays.push(sample)
        meas = delays.get(t)
        ref = traj.sample(t)
        try:
            out = ctrl.update(meas, ref, dt)
            cmds = tuple(out.commands)
            valid = bool(getattr(out, 'valid', True))
        except (InvalidInput, NumericalError, FloatingPointError, ZeroDivisionError):
            # keep the last command (as the nodes do) and count it
            errors += 1
            out, cmds, valid = None, last_cmds, False
        if not valid:
            invalid += 1
        if cmds is not None:
            apply(cmds[0], cmds[1])
            last_cmds = cmds
        sp, sv, sq, sw, sb, sbd = world.state_lists()    # the true state at t, floats
        T1, T2, tau1, tau2 = world.commanded_lists()  # as held by the plant (validated, clipped)
        # the row is built from Python floats (no per-step numpy work)
        if out is not None:
            q_d, F, tb = out.logged()
        else:
            q_d = [math.nan] * 4 if not rows else rows[-1][11:15]
            F = tb = _NAN3
        b_d = [c.beta_d for c in cmds] if cmds is not None else _NAN2
        att = so3.quat_geodesic_error(q_d, sq) if _finite(q_d) else math.nan
        rp = _floats(ref.p)
        d0, d1, d2 = sp[0] - rp[0], sp[1] - rp[1], sp[2] - rp[2]
        perr = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        rows.append((
            t, *sp, *rp, *sq, *q_d, *sb, *b_d, T1, T2, *tau1, *tau2, *sv, *_floats(ref.v), *sw,
            *sbd, ref.theta, ref.psi, *F, *tb,
            att, x_axis_error(so3.quat_to_matrix_flat(sq), ref.theta, ref.psi), perr,
            float(valid)))
        if not world.is_finite():
            diverged, diverged_at, reason = True, t, 'non-finite state'
            break
        if perr > bound:
            diverged, diverged_at, reason = True, t, f'position error above {bound} m'
            break
        advance(dt)
        if not world.is_finite():
            diverged, diverged_at, reason = True, world.t, 'non-finite state'
            break
    wall = time.perf_counter() - wall0
    cols = np.array(rows, dtype=float).reshape(-1, len(COLUMNS)).T.copy()
    table = {name: cols[i] for i, name in enumerate(COLUMNS)}
    summary = summarize(table, scn, controller, seed, ideal, duration, wall, world)
    summary.update(diverged=diverged, diverged_at=diverged_at, divergence_reason=reason,
                   controller_invalid_steps=invalid, controller_errors=errors,
                   **(chain.summary() if chain else {'actuation': 'direct'}))
    if out_dir:
        write_outputs(out_dir, table, summary, plots)
    return summary, table


def summarize(table, scn, controller, seed, ideal, duration, wall, world):
    """Summary metrics of a run (see the module docstring)."""
    t = table['t']
    n = int(t.size)
    sim_time = n * world.control_period
    e = table['pos_err']
    out = {
        'scenario': scn.get('name'), 'controller': controller, 'seed': int(seed),
        'ideal': bool(ideal), 'duration_requested': duration, 'duration_simulated': sim_time,
        'control_steps': n, 'physics_rate_hz': 1.0 / world.h,
        'control_rate_hz': 1.0 / world.control_period,
        'wall_time': wall, 'real_time_factor': sim_time / wall if wall > 0 else None,
        'physics_steps_per_s': (sim_time / world.h) / wall if wall > 0 else None,
        'commands_rejected': world.rejected, 'thrust_saturations': world.saturated,
    }
    if n == 0:
        return out
    fin = np.isfinite(e)
    half = t >= 0.5 * t[-1]

    def _f(x):
        x = float(x)
        return x if math.isfinite(x) else None

    out.update({
        'rms_position_error': _f(np.sqrt(np.mean(e[fin] ** 2))) if fin.any() else None,
        'max_position_error': _f(np.max(e[fin])) if fin.any() else None,
        'final_position_error': _f(e[-1]),
        'rms_position_error_second_half': _f(np.sqrt(np.mean(e[half] ** 2))),
        'final_attitude_error_deg': _f(math.degrees(table['att_err'][-1])),
        'max_attitude_error_deg': _f(math.degrees(np.nanmax(table['att_err']))),
        'final_x_axis_error_deg': _f(math.degrees(table['x_axis_err'][-1])),
        'max_x_axis_error_deg': _f(math.degrees(np.nanmax(table['x_axis_err']))),
        'final_pitch_deg': _f(math.degrees(so3.matrix_to_euler_zyx(so3.quat_to_matrix(
            [table['q' + c][-1] for c in 'xyzw']))[1])),
        'final_body_x_axis_world': [float(v) for v in so3.quat_to_matrix(
            [table['q' + c][-1] for c in 'xyzw'])[:, 0]],
        'max_thrust': _f(np.nanmax(np.maximum(table['T1'], table['T2']))),
        'min_thrust': _f(np.nanmin(np.minimum(table['T1'], table['T2']))),
        'max_abs_torque': _f(np.nanmax(np.abs(np.stack([table[f'tau{k}_{c}'] for k in (1, 2)
                                                         for c in 'xyz'])))),
        'final_beta': [_f(table['beta1'][-1]), _f(table['beta2'][-1])],
        'max_joint_error_deg': _f(math.degrees(np.nanmax(np.abs(np.concatenate([
            table['beta1'] - table['beta1_d'], table['beta2'] - table['beta2_d']]))))),
        'delays': dict(world.delays), 'noise': dict(world.noise),
        'disturbance': dict(world.dist_cfg) if not ideal else None,
    })
    return out


def write_outputs(out_dir, table, summary, plots=True):
    """Write ``trajectory.csv``, ``summary.json`` and (optionally) the plots."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, 'trajectory.csv'), 'w', encoding='utf-8',
              newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        n = len(table['t'])
        cols = [table[c] for c in COLUMNS]
        for i in range(n):
            writer.writerow([repr(float(c[i])) for c in cols])
    if plots:
        from .plots import plot_all
        title = f"{summary.get('scenario')}, {summary.get('controller')}"
        summary['plots'] = [os.path.basename(p) for p in plot_all(table, out_dir, title)]
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, default=_json_default)


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return str(x)


def main(argv=None):
    """Entry point of the ``scenario`` executable.

    Returns 0 when the run completed (a divergence is a result, recorded in summary.json), or
    1 for a diverged run with ``--fail-on-divergence``.
    """
    parser = argparse.ArgumentParser(description='Run a PADUAV scenario headless.')
    parser.add_argument('--scenario', required=True, help='name in config/scenarios or a path')
    parser.add_argument('--controller', default='singularity_free',
                        choices=('singularity_free', 'baseline'))
    parser.add_argument('--duration', type=float, default=None, help='simulated time [s]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--ideal', action='store_true',
                        help='no noise, delays, disturbance or rotor lag')
    parser.add_argument('--config', default=None, help='paduav.yaml (default: located)')
    parser.add_argument('--scenario-dir', default=None)
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--fail-on-divergence', action='store_true',
                        help='exit with status 1 when the run diverged')
    parser.add_argument('--out', required=True, help='output directory')
    parser.add_argument('--actuation', default='direct', choices=('direct', 'autopilot'),
                        help='direct: commands act on the plant; autopilot: through the bridge '
                             'mapping and two simulated flight controllers')
    parser.add_argument('--profile', default='attitude_thrust',
                        choices=('attitude_thrust', 'rates_thrust', 'actuator_controls'),
                        help='bridge output profile (with --actuation autopilot)')
    parser.add_argument('--tune', default='stock', help='tune in config/autopilot.yaml')
    parser.add_argument('--autopilot-config', default=None, help='autopilot.yaml')
    args = parser.parse_args(argv)
    actuation = None if args.actuation == 'direct' else {
        'kind': args.actuation, 'profile': args.profile, 'tune': args.tune,
        'config': args.autopilot_config}
    try:  # a bad configuration is reported in one line (exit 2), not as a traceback
        params = load_params(args.config)
        scn = load_scenario(args.scenario, args.scenario_dir)
        refgen.from_config(scn.get('reference', {}))
        initial_state(scn)
        if actuation:   # a bad autopilot configuration is reported the same way
            from .autopilot.params import load_autopilot_params
            load_autopilot_params(args.autopilot_config).tune(args.tune)
    except (OSError, KeyError, TypeError, ValueError) as exc:   # ParamsError is a ValueError
        print(f'scenario: error: {exc}', file=sys.stderr)
        return 2
    summary, _ = run(scn, args.controller, params, args.duration, args.seed, args.ideal,
                     args.out, plots=not args.no_plots, actuation=actuation)
    keys = ('scenario', 'controller', 'actuation', 'profile', 'tune', 'duration_simulated',
            'diverged', 'diverged_at', 'torque_saturation_pct',
            'rms_position_error', 'max_position_error', 'final_x_axis_error_deg',
            'final_attitude_error_deg', 'max_thrust', 'real_time_factor')
    print(json.dumps({k: summary.get(k) for k in keys}, default=_json_default))
    return 1 if (args.fail_on_divergence and summary.get('diverged')) else 0


if __name__ == '__main__':
    sys.exit(main())
