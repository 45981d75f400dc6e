"""Headless scenario runner: the paper's Section 5 cases on the full dynamics, no ROS graph.

Usage::

    scenario --scenario case1 [--controller singularity_free|baseline] [--duration S]
             [--seed N] [--ideal] [--config PATH] [--scenario-dir DIR] [--no-plots]
             [--out DIR] [--ros-args -p NAME:=VALUE ...]

``--scenario`` is a name looked up in ``config/scenarios/NAME.yaml`` (or a path to a YAML file).
The scenario format, its schema and the campaign API are in ``docs/scenarios.md``:
:func:`load_scenario` reads a file into a plain mapping (as written), :func:`resolve` validates
a mapping (after any edits) into a :class:`Scenario` (the controller's parameters with the
scenario's ``params:`` merged over ``config/paduav.yaml``, the plant's true vehicle with its
``plant:`` merged over that model, the reference, the events), and :func:`run` flies it and
returns ``(summary, table)`` without writing files unless ``out_dir`` is given.

Each control step (``sim.control_rate_hz``, 200 Hz) at time t:

1. ``world.sense()`` draws a noisy undelayed sample stamped t, pushed into the per-stream
   :class:`paduav_sim.world.FeedbackDelays` (the same DelayLine the ROS subscriptions use);
2. the controller gets the delayed measurement and the flat reference at t;
3. its commands are applied (held) and the physics advances one control period
   (``sim.physics_rate_hz`` RKMK4 substeps, default 1 kHz).

Outputs in ``--out`` (default ``out/<scenario>-<controller>``; the previous outputs there are
removed first): ``trajectory.csv`` (one row per control step: TRUE state at t, reference, the
commands applied from t), ``summary.json``, ``params.yaml`` (the effective parameters) and the
plots of :mod:`paduav_sim.plots`. Divergence: the run stops at a non-finite state or command,
or when ``|p - p_d|`` exceeds ``sim.divergence_position_error``; ``summary.json`` records it.

Exit codes (:mod:`paduav_control.cli`): 0 done, 2 a user error (one line, no traceback),
3 diverged.
"""

import csv
from dataclasses import dataclass, field
import json
import math
import os
import sys
import time

import numpy as np

from paduav_control import cli
from paduav_control.core import so3
from paduav_control.core.errors import InvalidInput, NumericalError
from paduav_control.core.params import PaduavParams, params_from_tree, write_parameter_file
from paduav_control.core.scenarios import (  # noqa: F401 - the campaign API is re-exported
    build,
    find_scenario,
    load_scenario,
    parameter_layers,
    scenario_dir,
    ScenarioDoc,
    validate_scenario,
)
from paduav_control.core.schema import ConfigError
from paduav_control.core.types import BodyState

from .world import plant_model, PlantModel, SimWorld

COLUMNS = (
    't', 'px', 'py', 'pz', 'px_d', 'py_d', 'pz_d',
    'qx', 'qy', 'qz', 'qw', 'qx_d', 'qy_d', 'qz_d', 'qw_d',
    'beta1', 'beta2', 'beta1_d', 'beta2_d',
    'T1', 'T2', 'tau1_x', 'tau1_y', 'tau1_z', 'tau2_x', 'tau2_y', 'tau2_z',
    'vx', 'vy', 'vz', 'vx_d', 'vy_d', 'vz_d', 'wx', 'wy', 'wz', 'beta1_dot', 'beta2_dot',
    'theta_ref', 'psi_ref', 'F_x', 'F_y', 'F_z', 'taub_x', 'taub_y', 'taub_z',
    'att_err', 'x_axis_err', 'pos_err', 'valid',
)


@dataclass
class Scenario:
    """A validated run description (:func:`resolve`)."""

    name: str
    path: str
    duration: float                 # s
    initial: BodyState
    reference: object               # FlatTrajectory
    params: PaduavParams            # the controller's model and every section of paduav.yaml
    plant: PlantModel               # the plant's true vehicle
    events: list = field(default_factory=list)
    spec: dict = field(default_factory=dict)   # the validated mapping


def resolve(mapping, source=None, params=None, config=None, overrides=(), merge_params=True):
    """Validate a scenario mapping into a :class:`Scenario`.

    Parameters
    ----------
    mapping : dict
        From :func:`load_scenario` (possibly edited).
    source : str, optional
        Named in the messages (default: the file of ``mapping``).
    params : PaduavParams, optional
        The base parameters (default: ``config/paduav.yaml`` with ``config`` merged over).
    config : str, optional
        A partial parameter file merged over ``config/paduav.yaml`` (when ``params`` is None).
    overrides : list of (name, value)
        ``-p`` overrides, applied after the scenario's ``params:``.
    merge_params : bool
        Merge the scenario's ``params:`` (False when ``params`` already includes it).
    """
    source = source or getattr(mapping, 'path', '') or 'scenario'
    spec, model, traj = build(mapping, params, config, overrides, merge_params, source)
    return Scenario(name=spec['name'], path=getattr(mapping, 'path', '') or source,
                    duration=spec['duration'], initial=initial_state(spec), reference=traj,
                    params=model, plant=plant_model(model, spec.get('plant')),
                    events=list(spec.get('events') or []), spec=spec)


def initial_state(scn):
    """BodyState from a validated scenario's ``initial:`` mapping (radians, SI)."""
    ini = scn['initial']
    R = so3.euler_zyx_to_matrix(ini['roll'], ini['pitch'], ini['yaw'])
    return BodyState(p=np.asarray(ini['p'], dtype=float), v=np.asarray(ini['v'], dtype=float),
                     q=so3.matrix_to_quat(R), omega=np.asarray(ini['omega'], dtype=float),
                     beta=np.asarray(ini['beta'], dtype=float),
                     beta_dot=np.asarray(ini['beta_dot'], dtype=float), t=0.0)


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


def make_controller(params, name, thrust_method=None):
    """The control core's PaduavController with the chosen allocation and thrust split."""
    from paduav_control.core.controller import PaduavController
    method = thrust_method or params.raw['nodes']['thrust_method']
    return PaduavController(params, allocation=name, thrust_method=method)


def run(scn, controller=None, params=None, duration=None, seed=0, ideal=False, out_dir=None,
        plots=True, actuation=None):
    """Fly a scenario headless; returns ``(summary dict, table dict of arrays)``.

    Parameters
    ----------
    scn : Scenario from :func:`resolve`, or a mapping from :func:`load_scenario` (resolved
        here over ``params``)
    controller : 'singularity_free' or 'baseline' (default: ``nodes.controller``)
    params : PaduavParams, the base parameters of a mapping ``scn`` (default:
        ``config/paduav.yaml``); ignored for a resolved :class:`Scenario`
    duration : simulated time [s] (default: the scenario's)
    seed : noise and disturbance seed
    ideal : no noise, delays, disturbance or rotor lag
    out_dir : write trajectory.csv, summary.json, params.yaml and plots there when given
    actuation : None (direct: the commands act on the plant) or a dict of
        :func:`paduav_sim.autopilot.chain.make_actuation` arguments (``kind``, ``profile``,
        ``tune``, ...): the commands then go through the bridge mapping to two simulated
        autopilots, whose rotors act on the plant
    """
    if not isinstance(scn, Scenario):
        scn = resolve(scn, params=params)
    params = scn.params
    controller = controller or params.raw['nodes']['controller']
    world = SimWorld(params, seed=seed, ideal=ideal, plant=scn.plant, events=scn.events)
    ctrl = make_controller(params, controller)
    if hasattr(ctrl, 'reset'):
        ctrl.reset()
    traj = scn.reference
    duration = float(scn.duration if duration is None else duration)
    dt = world.control_period
    substeps = world.control_period / world.h
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError('sim.physics_rate_hz must be a multiple of sim.control_rate_hz')
    bound = float(world.sim_cfg['divergence_position_error'])
    world.reset(scn.initial)
    delays = world.make_delays()
    delays.prime(world.sense())
    chain = None
    if actuation:   # the deploy chain instead of the direct path (paduav_sim.autopilot)
        from .autopilot.chain import make_actuation
        chain = make_actuation(world=world, seed=seed, **actuation)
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
        if chain is not None:   # the companion computer reads the undelayed topics
            chain.observe(sample)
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
        write_outputs(out_dir, table, summary, plots, params=params.raw)
    return summary, table


INPUT_COLUMNS = ('T1', 'T2', 'tau1_x', 'tau1_y', 'tau1_z', 'tau2_x', 'tau2_y', 'tau2_z')


def saturation_masks(table, thrust_max, torque_max):
    """Per input column of :data:`INPUT_COLUMNS`, a bool (N,) mask of the steps at a limit.

    A thrust is at a limit at ``T <= 0`` or ``T >= thrust_max`` [N]; a torque at
    ``|tau_ik| >= torque_max[k]`` [N m] (the table holds the commands as the plant clipped
    them, so a clipped command sits exactly on its limit). NaN entries are not saturated.
    """
    out = {}
    with np.errstate(invalid='ignore'):
        for k in (1, 2):
            T = table[f'T{k}']
            out[f'T{k}'] = (T <= 0.0) | (T >= float(thrust_max))
            for j, c in enumerate('xyz'):
                out[f'tau{k}_{c}'] = np.abs(table[f'tau{k}_{c}']) >= float(torque_max[j])
    return out


def summarize(table, scn, controller, seed, ideal, duration, wall, world):
    """Summary metrics of a run (see the module docstring)."""
    t = table['t']
    n = int(t.size)
    sim_time = n * world.control_period
    e = table['pos_err']
    name = scn.name if isinstance(scn, Scenario) else scn.get('name')
    out = {
        'scenario': name, 'controller': controller, 'seed': int(seed),
        'ideal': bool(ideal), 'duration_requested': duration, 'duration_simulated': sim_time,
        'control_steps': n, 'physics_rate_hz': 1.0 / world.h,
        'control_rate_hz': 1.0 / world.control_period,
        'wall_time': wall, 'real_time_factor': sim_time / wall if wall > 0 else None,
        'physics_steps_per_s': (sim_time / world.h) / wall if wall > 0 else None,
        'commands_rejected': world.rejected, 'thrust_saturations': world.saturated,
        'plant': {'thrust_max': world.t_max, 'torque_max': list(world.tau_max),
                  'clip_torque': bool(world.sim_cfg['clip_torque']),
                  'arm_length': float(world.vehicle.arm_length),
                  'mass_total': float(world.vehicle.mass_total),
                  'gravity': float(world.vehicle.gravity)},
        'saturated_steps': {k: int(np.count_nonzero(m)) for k, m in saturation_masks(
            table, world.t_max, world.tau_max).items()},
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
        'model_mass_total': world.params.vehicle.mass_total,
        'plant_mass_total': world.vehicle.mass_total,
        'events': len(world.events),
        'hinge_stop_time': _stop_time(table, world),
    })
    return out


def _stop_time(table, world):
    """Time [s] either joint spent beyond the plant's hinge range (on its end stop)."""
    rng = (world.plant.hinge or {}).get('range')
    if rng is None:
        return 0.0
    out = np.zeros(table['t'].size, dtype=bool)
    for name in ('beta1', 'beta2'):
        b = table[name]
        out |= (b < rng[0]) | (b > rng[1])
    return float(np.count_nonzero(out) * world.control_period)


def write_outputs(out_dir, table, summary, plots=True, params=None):
    """Write ``trajectory.csv``, ``summary.json``, ``params.yaml`` and (optionally) the plots.

    ``params``: the validated parameter tree of the run, written as ``params.yaml`` (a ROS 2
    parameter file that reproduces it with ``--config``).
    """
    os.makedirs(out_dir, exist_ok=True)
    if params is not None:
        write_parameter_file(params, os.path.join(out_dir, 'params.yaml'),
                             f'effective parameters of {summary.get("scenario")}, '
                             f'{summary.get("controller")}')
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
        summary['plots'] = [os.path.basename(p) for p in plot_all(table, out_dir, title,
                                                                  summary)]
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, default=_json_default)


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return str(x)


def build_parser():
    """The command line of ``scenario`` (errors are one line, exit 2)."""
    ap = cli.Parser(prog='scenario', description='Run a PADUAV scenario headless.')
    cli.add_run_arguments(
        ap, actuation='autopilot', actuation_help='direct: commands act on the plant; autopilot: '
        'through the bridge mapping and two simulated flight controllers')
    ap.add_argument('--scenario-dir', default=None)
    ap.add_argument('--autopilot-config', default=None, help='autopilot.yaml')
    return ap


def prepare(args, ros_overrides):
    """Resolve the command line into ``(Scenario, controller, out_dir)``; raise on an error."""
    tree = parameter_layers(args.config, ros_overrides)
    base = params_from_tree(tree)
    scn = resolve(load_scenario(args.scenario, args.scenario_dir), params=base)
    controller = args.controller or scn.params.raw['nodes']['controller']
    out = args.out or cli.default_out_dir(scn.name, controller)
    return scn, controller, cli.prepare_out_dir(out)


def actuation_of(args):
    """The ``actuation`` argument of :func:`run` from the command line (validated), or None."""
    if args.actuation == 'direct':
        return None
    from .autopilot.params import load_autopilot_params
    load_autopilot_params(args.autopilot_config).tune(args.tune)   # a bad file: ConfigError
    return {'kind': args.actuation, 'profile': args.profile, 'tune': args.tune,
            'config': args.autopilot_config}


def main(argv=None):
    """Entry point of the ``scenario`` executable; returns the exit code.

    0 when the run completed, 2 on a user error (one line on stderr), 3 when it diverged.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        own, ros_overrides, other = cli.split_ros_args(argv)
        if other:
            raise cli.UserError(f'--ros-args: the headless runner takes only -p NAME:=VALUE '
                                f'and --params-file FILE, got {" ".join(other)}')
        args = build_parser().parse_args(own)
        scn, controller, out = prepare(args, ros_overrides)
        actuation = actuation_of(args)
    except (ConfigError, cli.UserError) as exc:
        print(f'scenario: error: {exc}', file=sys.stderr)
        return cli.EXIT_USER
    summary, _ = run(scn, controller, duration=args.duration, seed=args.seed, ideal=args.ideal,
                     out_dir=out, plots=not args.no_plots, actuation=actuation)
    cli.report(out, summary)
    return cli.exit_code_of(summary)


if __name__ == '__main__':
    sys.exit(main())
