"""Outputs of a plant run: the trajectory table, ``summary.json`` and plots, also from a bag.

The table has the columns of the headless runner (:data:`paduav_sim.scenario.COLUMNS`) and is
written by its writer (:func:`paduav_sim.scenario.write_outputs`); :func:`outputs_from_bag` builds
the same outputs from a bag of the stack (``plant_simulator --from-bag``).
"""

import os
import sys
import time

import numpy as np

from paduav_control import cli
from paduav_control.core import so3
from paduav_control.core.schema import ConfigError

from . import scenario as headless
from .world import SimWorld


def build_table(records, refs, setpoints, forces, wrenches, scn):
    """Trajectory table (:data:`paduav_sim.scenario.COLUMNS`) from per-step records.

    Parameters
    ----------
    records : list of (t, stamp ns, true BodyState, (cmd1, cmd2) applied, (T1, T2, tau1 (3,),
        tau2 (3,)) as held by the plant, fresh bool)
    refs, setpoints, forces, wrenches : dict stamp ns -> FlatReference, q_d (4,),
        F_ext,d (3,), tau_b (3,), as received on the topics (the last one is held when a stamp
        is missing; forces and torques are NaN then)
    scn : :class:`paduav_sim.scenario.Scenario` (its reference fills a missing first one)
    """
    rows = []
    last_ref, last_qd = None, np.full(4, np.nan)
    nan3 = np.full(3, np.nan)
    for t, ns, s, cmds, held, fresh in records:
        ref = refs.get(ns, last_ref)
        if ref is None:
            ref = scn.reference.sample(t)
        last_ref = ref
        q_d = setpoints.get(ns, last_qd)
        last_qd = q_d
        R = so3.quat_to_matrix(s.q)
        T1, T2, tau1, tau2 = held
        att = so3.geodesic_error(so3.quat_to_matrix(q_d), R) \
            if np.all(np.isfinite(q_d)) else np.nan
        rows.append(np.concatenate([
            [t], s.p, ref.p, s.q, q_d, s.beta, [cmds[0].beta_d, cmds[1].beta_d], [T1, T2],
            tau1, tau2, s.v, ref.v, s.omega, s.beta_dot, [ref.theta, ref.psi],
            forces.get(ns, nan3), wrenches.get(ns, nan3),
            [att, headless.x_axis_error(R, ref.theta, ref.psi),
             float(np.linalg.norm(s.p - ref.p)), float(fresh)]]))
    return {name: np.array([r[i] for r in rows]) for i, name in enumerate(headless.COLUMNS)}


class PlantOutputs:
    """Table, summary and output files of the plant node's run."""

    def table(self):
        """The trajectory table (columns of :data:`paduav_sim.scenario.COLUMNS`)."""
        return build_table(self.records, self.refs, self.setpoints, self.forces, self.wrenches,
                           self.scn)

    def summary(self, table):
        """``summary.json`` content: the headless runner's metrics plus the stack's counters."""
        wall = (self.wall_end or time.monotonic()) - (self.wall_start or time.monotonic())
        out = headless.summarize(table, self.scn, self.p('nodes.controller'), self.seed,
                                 self.ideal, self.duration, wall, self.world)
        out.update(diverged=self.diverged, diverged_at=self.diverged_at,
                   divergence_reason=self.reason,
                   controller_invalid_steps=int(sum(1 for r in self.records if not r[-1])),
                   controller_errors=0, runner='node_stack', mode=self.mode,
                   aborted=self.aborted, abort_reason=self.abort_reason,
                   steps_per_s=(len(self.records) / wall if wall > 0 else None),
                   stack_counters=dict(self.counters), deadline=self.deadline_report(),
                   **(self.sitl.summary() if getattr(self, 'sitl', None) else
                      {'actuation': 'direct'}))
        return out

    def write_outputs(self):
        """Write trajectory.csv, summary.json and plots (once) when ``out_dir`` is set.

        Returns the summary (also without ``out_dir``), or None when nothing has run.
        """
        if not self.records:
            return None
        table = self.table()
        summary = self.summary(table)
        out_dir = self.p('nodes.plant.out_dir')
        if not out_dir or self.outputs_written:
            return summary
        self.outputs_written = True
        headless.write_outputs(out_dir, table, summary, plots=self.p('nodes.plant.plots'))
        self.get_logger().info(f'wrote {out_dir}/trajectory.csv, summary.json'
                               + (' and plots' if self.p('nodes.plant.plots') else ''))
        return summary


def _ms(stats, key):
    value = stats.get(key)
    return '-' if value is None else f'{value * 1e3:.2f}'


def summary_lines(summary):
    """The run summary printed at the end: tracking, and the deadline watch."""
    if not summary:
        return ['run summary: no step was run']
    lines = [f'run summary: {summary.get("control_steps")} steps ({summary.get("mode")}), '
             f'RMS position error {summary.get("rms_position_error", float("nan")):.4f} m, '
             f'max {summary.get("max_position_error", float("nan")):.4f} m, diverged: '
             f'{"yes" if summary.get("diverged") else "no"}, real-time factor '
             f'{summary.get("real_time_factor") or 0.0:.2f}']
    dl = summary.get('deadline') or {}
    e2e = dl.get('end_to_end') or {}
    text = (f'deadline: end-to-end latency (odometry published -> both commands) p50 '
            f'{_ms(e2e, "p50_s")} / p99 {_ms(e2e, "p99_s")} / max {_ms(e2e, "max_s")} ms '
            f'over {e2e.get("n", 0)} steps')
    if dl.get('mode') == 'realtime':
        text += (f'; on time {dl.get("on_time")}, late {dl.get("late")}, missed '
                 f'{dl.get("missed")}; budget {dl.get("budget_s", 0.0) * 1e3:.2f} ms: '
                 f'{dl.get("level", "").upper()} {dl.get("message", "")}')
    lines.append(text)
    stages = dl.get('stages') or {}
    if stages:
        lines.append('deadline: stage outputs back at the plant, p50 / p99 ms: ' + ', '.join(
            f'{name} {_ms(st, "p50_s")} / {_ms(st, "p99_s")}' for name, st in stages.items()))
    work = dl.get('node_work') or {}
    if work:
        lines.append('deadline: node work (input set complete -> published), p50 / p99 ms: '
                     + ', '.join(f'{name} {w.get("p50_ms")} / {w.get("p99_ms")}'
                                 for name, w in work.items()))
    return lines



def outputs_from_bag(bag, out_dir, config=None, scenario=None, controller='singularity_free',
                     plots=True, seed=0):
    """Write ``trajectory.csv``, ``summary.json`` and plots from a bag of the stack.

    The bag is one written by :class:`paduav_control.nodes.recording.RecorderNode`. Rows are
    the stamps that have the true state and both commands (the commands stamped t_k are the ones
    the lockstep plant applied at t_k). Returns the summary dict.
    """
    from paduav_control.nodes.recording import read_bag
    data = read_bag(bag)
    c1, c2 = data['commands'][1], data['commands'][2]
    records = []
    for ns in sorted(data['truth']):
        if ns < 0 or ns not in c1 or ns not in c2:
            continue
        held = (c1[ns].thrust, c2[ns].thrust, c1[ns].torque, c2[ns].torque)
        records.append((ns / 1e9, ns, data['truth'][ns], (c1[ns], c2[ns]), held, True))
    scn = headless.resolve(headless.load_scenario(scenario or 'case1'), config=config)
    table = build_table(records, data['refs'], data['setpoints'], data['forces'],
                        data['wrenches'], scn)
    world = SimWorld(scn.params, seed=seed, plant=scn.plant, events=scn.events)
    duration = len(records) * world.control_period
    summary = headless.summarize(table, scn, controller, seed, False, duration, 0.0, world)
    summary.update(runner='rosbag', bag=os.path.abspath(str(bag)),
                   messages_rejected=data['rejected'])
    headless.write_outputs(out_dir, table, summary, plots)
    return summary


def from_bag_main(argv):
    import argparse
    ap = argparse.ArgumentParser(prog='plant_simulator --from-bag',
                                 description='scenario outputs from a recorded bag')
    ap.add_argument('--from-bag', required=True, metavar='BAG')
    ap.add_argument('--out', required=True)
    ap.add_argument('--scenario', default='case1')
    ap.add_argument('--controller', default='singularity_free')
    ap.add_argument('--config', default=None)
    ap.add_argument('--no-plots', action='store_true')
    opts = ap.parse_args(argv)
    try:
        summary = outputs_from_bag(opts.from_bag, opts.out, opts.config, opts.scenario,
                                   opts.controller, not opts.no_plots)
    except (ConfigError, OSError) as exc:
        print(f'plant_simulator --from-bag: error: {exc}', file=sys.stderr)
        return cli.EXIT_USER
    print(f'from {opts.from_bag}: {summary.get("control_steps")} steps')
    cli.report(opts.out, summary)
    return 0
