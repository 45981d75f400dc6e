"""The plant's realtime pacing and deadline watch.

Mixed into :class:`paduav_sim.plant_node.PlantNode` (``nodes.plant.mode: realtime``). A timer of
one control period (steady clock; rcl keeps its ticks on the grid wall_start + n dt) paces the
plant. The command computed from the state at t_k drives [t_k, t_k+1], as in lockstep and as
the headless runner applies it, so the deadline of the commands stamped t_k is the tick that
ends the period:

- both arrived by the tick: the step is taken (``deadline.on_time``);
- not yet: the step waits for them up to ``nodes.plant.realtime_grace_periods`` more ticks and is
  taken when they arrive (``deadline.late``; the plant's clock slips by the wait and catches up
  on the next ticks);
- still missing after the grace: the step is taken with the newest commands held
  (``deadline.missed``, ``command<i>.missing``; the row is marked invalid); a held command older
  than ``nodes.plant.max_command_age`` (sim time) is stale and replaced by the timeout action.

The deadline watch (both modes; levels in realtime only, lockstep has no deadline): end-to-end
latency from the odometry's publication to the later of both commands back at the plant, the
latency of every stage's output back at the plant (:data:`STAGES`), the timer ticks' lateness,
the nodes' own work (their ``latency.work.*`` on ``/diagnostics``); ERROR when a step missed its
commands, WARN when the end-to-end p99 exceeds ``nodes.plant.latency_budget``.
"""

import math
import time

from paduav_control.nodes.timing import steady_clock

# Outputs of the loop timed from the state's publication (StageTimes), in the order of the
# chain: reference node, position_controller, flatness_allocation, attitude_controller (its
# body wrench is published after both allocations), joint trackers.
STAGES = ('reference', 'force_command', 'attitude_setpoint', 'body_wrench', 'command1',
          'command2')
LEVELS = {'ok': 0, 'warn': 1, 'error': 2}


class RealtimePacing:
    """The realtime tick and the deadline watch of the plant node."""

    def _commands_current(self):
        """True when the newest command of both subplanes is stamped with the current step."""
        return all(self.latest[i] is not None and self.latest[i][0] == self.current_ns
                   for i in (1, 2))

    def start_pacing(self, why):
        """Start the realtime timer: from here on the plant keeps the control period.

        Step 0 is published like a lockstep step and sent again until both of its commands are
        back (discovery on a loaded machine can lose the first messages; a run that started
        its clock before the loop had answered once held no command at all and fell). The
        clock starts then, so step 0 is taken at the first tick; ``startup_timeout`` bounds
        the wait (then it starts anyway, reported).
        """
        self.wall_start = time.monotonic()
        self._rt_timer = self.create_timer(self.dt, self._realtime_tick, clock=steady_clock())
        self.get_logger().info(f'realtime pacing at {1.0 / self.dt:g} Hz ({why})')

    def _realtime_tick(self):
        """Timer tick: apply the current step with its own commands, or wait, or hold."""
        if self._finishing:
            return
        self.tick_lateness.add((time.monotonic() - self.wall_start) % self.dt)
        if self._commands_current():
            self._realtime_step(late=self._rt_waited > 0)
        elif self._rt_waited < self.p('nodes.plant.realtime_grace_periods'):
            self._rt_waited += 1  # wait: _on_command applies the step when they arrive
        else:
            self._realtime_step(missed=True)

    def _realtime_step(self, late=False, missed=False):
        """Apply the current step: its own commands, or (missed) the newest ones held."""
        self._rt_waited = 0
        self.count('deadline.missed' if missed else 'deadline.late' if late
                   else 'deadline.on_time')
        now_ns = self.current_ns
        cmds = []
        for i in (1, 2):
            item = self.latest[i]
            if not missed:
                cmds.append(item[1])
                continue
            if item is None or item[0] != now_ns:
                self.count(f'command{i}.missing')
            age = (now_ns - item[0]) / 1e9 if item is not None else math.inf
            if age > self.p('nodes.plant.max_command_age'):
                self.count('stale_commands')
                self.count(f'command{i}.stale')
                self.get_logger().warn(f'command{i} stale (age {age:.3f} s sim)',
                                       throttle_duration_sec=1.0)
                cmds.append(self._safe(i))
            else:
                cmds.append(item[1])
        if missed:
            self.get_logger().warn(f't = {self.world.t:.3f} s: the commands missed the '
                                   'deadline; holding the newest ones',
                                   throttle_duration_sec=1.0)
        self._step(cmds[0], cmds[1], not missed)

    # ---------------------------------------------------------------- deadline watch
    def deadline_report(self):
        """The deadline watch of the run (``summary.json`` ``deadline``), see the module doc."""
        lat = self.stage_times.summary()
        budget = float(self.p('nodes.plant.latency_budget'))
        p99 = lat['end_to_end']['p99_s']
        missed = self.counters.get('deadline.missed', 0)
        level, message = 'ok', 'no deadline in lockstep' if self.mode == 'lockstep' else 'ok'
        if self.mode == 'realtime' and missed:
            level, message = 'error', (f'{missed} steps missed their commands (held the '
                                       'newest ones)')
        elif self.mode == 'realtime' and p99 is not None and p99 > budget:
            level, message = 'warn', (f'end-to-end latency p99 {p99 * 1e3:.2f} ms above the '
                                      f'budget {budget * 1e3:.2f} ms')
        out = {'mode': self.mode, 'level': level, 'message': message, 'budget_s': budget,
               'steps': self.counters.get('steps', 0),
               'end_to_end': lat['end_to_end'], 'stages': lat['stages'],
               'node_work': dict(sorted(self.node_latency.items()))}
        if self.mode == 'realtime':
            out.update(grace_periods=int(self.p('nodes.plant.realtime_grace_periods')),
                       on_time=self.counters.get('deadline.on_time', 0),
                       late=self.counters.get('deadline.late', 0), missed=missed,
                       missing={f'command{i}': self.counters.get(f'command{i}.missing', 0)
                                for i in (1, 2)},
                       tick_lateness=self.tick_lateness.summary())
        return out

    def extra_status(self):
        """The deadline watch's level and message on ``/diagnostics`` (see the base class)."""
        report = self.deadline_report()
        return LEVELS[report['level']], report['message']

    def diagnostic_values(self):
        """Counters plus the end-to-end, per-stage and (realtime) timer-tick latencies."""
        values = super().diagnostic_values()
        values.update(self.stage_times.e2e.key_values('latency.e2e'))
        for name, stats in self.stage_times.stages.items():
            values.update(stats.key_values(f'latency.stage.{name}'))
        if self.mode == 'realtime':
            values.update(self.tick_lateness.key_values('latency.tick'))
            values['latency.budget_ms'] = round(self.p('nodes.plant.latency_budget') * 1e3, 3)
        return values
