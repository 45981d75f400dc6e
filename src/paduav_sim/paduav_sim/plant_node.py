"""Plant simulator node: per-subplane commands in; odometry, joint states and ``/clock`` out.

Wraps :class:`paduav_sim.world.SimWorld` (full multibody dynamics, actuator limits, disturbance,
sensor noise). It is the clock of the graph: every node runs on the sim time it publishes.

Each control period (``sim.control_rate_hz``) at sim time t_k the plant publishes
``/paduav/odom`` and ``/paduav/joint_states`` (``SimWorld.sense()``: noisy, UNDELAYED, stamped
t_k; each subscriber applies its own configured delay), ``/clock`` = t_k and the true state on
``/paduav/sim/ground_truth/{odom,joint_states}`` (built and published only while the topic has
a subscriber, e.g. a recorder), and at ``nodes.plant.visualization_rate`` the 3-D view
(:mod:`paduav_sim.plant_visualization`: markers, ``/tf``, ``/robot_description``). Then:

- lockstep (``nodes.plant.mode: lockstep``, default): it waits until the commands of both
  subplanes stamped t_k have arrived, applies them, advances one control period (physics
  substeps at ``sim.physics_rate_hz``) and publishes t_{k+1}. If a command has not arrived
  within ``nodes.plant.command_timeout`` seconds of wall time, the timeout is logged, counted
  and shown on ``/diagnostics`` and the plant advances with the last valid command (or zero
  thrust and torque, ``nodes.plant.timeout_action``); after
  ``nodes.plant.max_consecutive_timeouts`` timeouts in a row the run is aborted (exit code 4).
- realtime (``nodes.plant.mode: realtime``): it advances paced by the wall clock, one control
  period per timer tick, and applies each step with the commands stamped with its own time
  when they arrive in time (:mod:`paduav_sim.plant_realtime`: deadline, grace, held commands;
  the deadline watch: end-to-end and per-stage latency, node work, deadline counts, WARN over
  ``nodes.plant.latency_budget``, ERROR on missed commands; in ``summary.json`` ``deadline``
  and in the summary printed at the end).

A heartbeat (``/paduav/sim/heartbeat``: the sim time of the current step, every
``nodes.plant.heartbeat_period`` of wall time from start-up on) tells the nodes that the plant
is alive, so that the lockstep graph waiting for the plant is never reported as stale inputs
(:mod:`paduav_control.nodes.liveness`).

Before t_0 the plant publishes one priming sample stamped ``PRIME_STAMP`` (-100 s): a delayed
subscription holds it until its delay has elapsed, exactly as the headless runner primes its
delay lines (``FeedbackDelays.prime``), so the node stack and ``scenario`` see the same
measurements for the same seed.

At the end (``nodes.plant.duration`` of sim time, divergence, abort or Ctrl-C) it writes
``trajectory.csv``, ``summary.json`` and the plots to ``nodes.plant.out_dir`` with the writer of
the headless runner (:func:`paduav_sim.scenario.write_outputs`).
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from paduav_control import cli
from paduav_control.core.params import params_from_tree
from paduav_control.core.schema import PARAMS_SCHEMA, validate
from paduav_control.core.types import SubplaneCommand
from paduav_control.nodes import local_bus
from paduav_control.nodes.base_node import PaduavNode
from paduav_control.nodes.conversions import msg_to_reference, msg_to_setpoint, msg_to_wrench
from paduav_control.nodes.executors import spin_nodes
from paduav_control.nodes.latency import LatencyStats, StageTimes
from paduav_control.nodes.parameters import tree_from_values, vehicle_specs
from paduav_control.nodes.timing import ns_to_stamp, sec_to_ns, steady_clock
from paduav_control.nodes.topics import data_qos, run_status_qos, TOPICS
from paduav_control.nodes.validation import Rejected
from paduav_msgs.msg import (
    AttitudeSetpoint as AttitudeSetpointMsg,
    FlatReference as FlatReferenceMsg,
    SubplaneCommand as SubplaneCommandMsg,
)

from . import scenario as headless
from .plant_lockstep import LockstepProtocol
from .plant_outputs import from_bag_main, PlantOutputs, summary_lines
from .plant_params import PLANT_SPECS, world_specs
from .plant_realtime import RealtimePacing, STAGES
from .plant_visualization import PlantVisualization
from .world import SimWorld

DRAIN_TIME = 0.3  # s (wall), wait for the last desired values before writing the outputs
EXIT_DIVERGED = cli.EXIT_DIVERGED      # 3
EXIT_ABORTED = cli.EXIT_ABORTED        # 4


class PlantNode(LockstepProtocol, RealtimePacing, PlantOutputs, PlantVisualization, PaduavNode):
    """The simulated PADUAV as a ROS node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('plant', vehicle_specs() + world_specs() + PLANT_SPECS, **kwargs)
        # the parameters as written (degrees in _deg keys), checked by the file's schema
        tree = validate(tree_from_values({
            **self.values('vehicle.'), **self.values('sim.'), **self.values('hinge.'),
            **self.values('delays.'), **self.values('noise.'),
            **self.values('disturbance.')}), PARAMS_SCHEMA, 'plant parameters', partial=True)
        self.mode = self.p('nodes.plant.mode')
        self.seed = int(self.p('nodes.plant.seed'))
        self.ideal = bool(self.p('nodes.plant.ideal'))
        # the scenario: its params: over these, its plant: (the true vehicle) and its events
        self.scn = headless.resolve(headless.load_scenario(self.p('nodes.plant.scenario')),
                                    params=params_from_tree(tree))
        self.params = self.scn.params
        duration = float(self.p('nodes.plant.duration'))
        self.duration = self.scn.duration if duration < 0.0 else duration
        self.world = SimWorld(self.params, seed=self.seed, ideal=self.ideal,
                              plant=self.scn.plant, events=self.scn.events)
        self.dt = self.world.control_period
        self.n_steps = int(round(self.duration / self.dt)) if self.duration > 0.0 else None
        self.bound = float(self.world.sim_cfg['divergence_position_error'])

        qos = data_qos(self.p('nodes.qos_depth'))
        self._pub_odom = self.create_publisher(Odometry, TOPICS['odom'], qos)
        self._pub_joints = self.create_publisher(JointState, TOPICS['joint_states'], qos)
        self._pub_gt_odom = self.create_publisher(Odometry, TOPICS['ground_truth_odom'], qos)
        self._pub_gt_joints = self.create_publisher(JointState, TOPICS['ground_truth_joints'],
                                                    qos)
        self._pub_clock = self.create_publisher(ClockMsg, TOPICS['clock'], qos)
        self._pub_finished = self.create_publisher(ClockMsg, TOPICS['run_finished'],
                                                   run_status_qos())
        self._pub_heartbeat = self.create_publisher(ClockMsg, TOPICS['heartbeat'], data_qos(1))
        self.direct = local_bus.current() is not None  # the loop is in-process (direct layout)
        for i in (1, 2):
            self.create_subscription(SubplaneCommandMsg, TOPICS['command'].format(i=i),
                                     lambda msg, i=i: self._on_command(i, msg), qos)
            if self.mode == 'realtime':
                self.watch_input(f'command{i}')
            else:  # lockstep: command_timeout and the re-sends watch the commands
                self.counters.update({f'command{i}.received': 0, f'command{i}.rejected': 0})
        self.create_subscription(FlatReferenceMsg, TOPICS['reference'], self._on_reference, qos)
        self.create_subscription(AttitudeSetpointMsg, TOPICS['attitude_setpoint'],
                                 self._on_setpoint, qos)
        self.create_subscription(WrenchStamped, TOPICS['force_command'], self._on_force, qos)
        self.create_subscription(WrenchStamped, TOPICS['body_wrench'], self._on_body_wrench, qos)
        self._init_visualization()   # markers, /tf, /robot_description (plant_visualization)
        # per-node work latency, as the nodes report it on /diagnostics (for the run summary)
        self.node_latency = {}
        self.create_subscription(DiagnosticArray, TOPICS['diagnostics'], self._on_diagnostics,
                                 data_qos())
        self.stage_times = StageTimes(STAGES, ('command1', 'command2'))
        self.tick_lateness = LatencyStats()  # realtime: timer tick after its scheduled time
        self._rt_waited = 0  # realtime: ticks the current step has waited for its commands
        self._rt_timer = None  # realtime: the pacing timer, from step 0's commands on

        # run state
        self.k = 0
        self.current_ns = None
        self.waiting = False
        self.fresh = {1: None, 2: None}     # commands stamped current_ns
        self._resent = False                # the current step was published a second time
        self.last_valid = {1: None, 2: None}  # newest valid command received
        self._applied = (SubplaneCommand(subplane=1), SubplaneCommand(subplane=2))
        self.latest = {1: None, 2: None}   # realtime: newest command per subplane
        self.consecutive_timeouts = 0
        self.records = []
        self.refs, self.setpoints, self.forces, self.wrenches = {}, {}, {}, {}
        self.diverged, self.diverged_at, self.reason = False, None, ''
        self.aborted, self.abort_reason = False, ''
        self.outputs_written = False
        self._finishing = False
        self.wall_start = None
        self.wall_end = None
        self._graph_ok_since = None
        self._startup_wall = time.monotonic()
        self._step_msgs, self._prime_msgs = [], []
        self._stepped_ns = None
        for key in ('steps', 'command_timeouts', 'stale_commands', 'commands_late',
                    'commands_applied'):
            self.counters[key] = 0
        if self.mode == 'realtime':
            for key in ('deadline.on_time', 'deadline.late', 'deadline.missed'):
                self.counters[key] = 0

        self.world.reset(self.scn.initial)
        self._prime = self.world.sense()
        # where the plant takes its actuator inputs from: the commands (direct) or two SITL
        # autopilots driven by the mavlink_bridge node (plant_sitl)
        self.sitl = None
        self._apply, self._advance = self.world.apply, self.world.advance
        if self.p('nodes.plant.actuation') == 'mavlink':
            from .plant_sitl import SitlPlantLink
            self.sitl = SitlPlantLink(self)
            self._apply, self._advance = self.sitl.apply, self.sitl.advance
        clock = steady_clock()
        self._start_timer = self.create_timer(0.05, self._try_start, clock=clock)
        # lockstep: command pairing, re-send and timeout; realtime: step 0's re-send until the
        # loop has answered once (the pacing starts then, plant_realtime)
        self._watchdog = self.create_timer(0.02, self._check_timeout, clock=clock)
        self._heartbeat_timer = self.create_timer(self.p('nodes.plant.heartbeat_period'),
                                                  self._heartbeat, clock=clock)
        self.get_logger().info(
            f'{self.mode} plant: scenario {self.scn.name}, seed {self.seed}, '
            f'{"ideal, " if self.ideal else ""}{self.duration:g} s at '
            f'{1.0 / self.dt:g} Hz control / {1.0 / self.world.h:g} Hz physics '
            f'({self.world.physics_backend})')

    def _heartbeat(self):
        msg = ClockMsg()
        msg.clock = ns_to_stamp(self.current_ns if self.current_ns is not None
                                else sec_to_ns(self.world.t))
        self._pub_heartbeat.publish(msg)

    # ---------------------------------------------------------------- inputs
    def _on_reference(self, msg):
        got = self.accept('reference', msg_to_reference, msg, mark_seen=False)
        if got is not None:
            self.stage_times.arrived('reference', got[0], time.monotonic())
            self.refs[got[0]] = got[1]

    def _on_setpoint(self, msg):
        got = self.accept('attitude_setpoint', msg_to_setpoint, msg, mark_seen=False)
        if got is not None:
            self.stage_times.arrived('attitude_setpoint', got[0], time.monotonic())
            self.setpoints[got[0]] = got[1].q_d

    def _on_force(self, msg):
        got = self.accept('force_command', msg_to_wrench, msg, mark_seen=False)
        if got is not None:
            self.stage_times.arrived('force_command', got[0], time.monotonic())
            self.forces[got[0]] = got[1]

    def _on_body_wrench(self, msg):
        try:
            ns, _, torque = msg_to_wrench(msg)
        except Rejected as exc:
            self.reject('body_wrench', exc)
            return
        self.stage_times.arrived('body_wrench', ns, time.monotonic())
        self.wrenches[ns] = torque

    def _on_diagnostics(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values
                      if kv.key.startswith('latency.work.')}
            if values and status.name != self.get_fully_qualified_name():
                self.node_latency[status.name.lstrip('/')] = {
                    k[len('latency.work.'):]: _number(v) for k, v in values.items()}

    # ---------------------------------------------------------------- stepping
    def _safe(self, i):
        """Command used when none is fresh: the last valid one received, or zero."""
        if self.p('nodes.plant.timeout_action') == 'hold_last' and \
                self.last_valid[i] is not None:
            return self.last_valid[i]
        return SubplaneCommand(subplane=i)

    def _step(self, cmd1, cmd2, fresh):
        """Apply the commands, log the row, check divergence, advance, publish the next state."""
        self.waiting = False
        ns = self.current_ns
        self._stepped_ns = ns
        if self._apply(cmd1, cmd2):
            self.count('commands_applied')
            applied = (cmd1, cmd2)
        else:  # never expected: the commands were validated on receipt
            self.count('commands_rejected_by_plant')
            applied = self._applied
        self._applied = applied
        truth = self.world.true_state()
        T1, T2, tau1, tau2 = self.world.commanded  # validated and clipped, as the runner logs
        self.records.append((self.world.t, ns, truth, applied,
                             (float(T1), float(T2), np.array(tau1, dtype=float),
                              np.array(tau2, dtype=float)), bool(fresh)))
        self.count('steps')
        ref = self.refs.get(ns)
        if ref is not None and self.p('nodes.plant.stop_on_divergence'):
            if float(np.linalg.norm(truth.p - ref.p)) > self.bound:
                self._diverge(self.world.t, f'position error above {self.bound} m')
                return
        if not self.world.is_finite():
            self._diverge(self.world.t, 'non-finite state')
            return
        self._advance(self.dt)
        self.k += 1
        if not self.world.is_finite():
            self._diverge(self.world.t, 'non-finite state')
            return
        if self.n_steps is not None and self.k >= self.n_steps:
            self.finish()
            return
        self._publish_step()

    def _diverge(self, t, reason):
        self.diverged, self.diverged_at, self.reason = True, t, reason
        self.get_logger().error(f'diverged at t = {t:.3f} s: {reason}')
        self.exit_code = EXIT_DIVERGED
        self.finish()

    def abort(self, reason):
        """End the run because the graph stopped answering (exit code 4)."""
        self.aborted, self.abort_reason = True, reason
        self.get_logger().error(f'run aborted: {reason}')
        self.set_status(2, f'aborted: {reason}')
        self.publish_diagnostics()
        self.exit_code = EXIT_ABORTED
        self.finish()

    def finish(self):
        """Stop stepping; write the outputs after a short drain and let ``spin_nodes`` return.

        The drain (``DRAIN_TIME`` of wall time) lets the desired values of the last steps
        (reference, attitude setpoint, force, torque), which travel on other topics than the
        commands, arrive before the table is written.
        """
        if self.finished or self._finishing:
            return
        self._finishing = True
        self.waiting = False
        self.wall_end = time.monotonic()
        self.get_logger().info(f'run finished at t = {self.world.t:.3f} s after {self.k} steps')
        if not self.aborted:  # an aborted run is a fault: let the others report it stale
            self.run_finished_at = self.world.t  # the plant knows: no need to hear itself
            done = ClockMsg()
            done.clock = ns_to_stamp(sec_to_ns(self.world.t))
            self._pub_finished.publish(done)
        self._drain_timer = self.create_timer(DRAIN_TIME, self._finish_now, clock=steady_clock())

    def _finish_now(self):
        self._drain_timer.cancel()
        summary = self.write_outputs()
        self.publish_diagnostics()
        for line in summary_lines(summary):
            self.get_logger().info(line)
        self.finished = True

    def close(self):
        """On shutdown (Ctrl-C): write what has run so far."""
        if not self.outputs_written and self.records:
            self.wall_end = self.wall_end or time.monotonic()
            self.abort_reason = self.abort_reason or 'interrupted'
            self.write_outputs()
        if self.sitl is not None:
            self.sitl.close()


def _number(text):
    """A diagnostic value back to a number (None when it is not one)."""
    try:
        return float(text)
    except ValueError:
        return None


def main(args=None):
    """Run the plant node; exit code 3 when diverged, 4 when aborted, 2 on a bad configuration.

    ``--composed`` also runs every control node in this process and executor
    (:func:`paduav_control.nodes.composed.factories`; ``--record BAG`` adds the recorder;
    ``--direct`` delivers the loop topics in-process, :mod:`paduav_control.nodes.local_bus`);
    ``--from-bag BAG --out DIR`` only writes the scenario outputs of a recorded bag.
    """
    argv = list(sys.argv if args is None else args)
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '--from-bag' in head:
        return from_bag_main(head[1:])
    if '--composed' in head:
        from paduav_control.nodes import composed
        argv.remove('--composed')
        direct = '--direct' in head
        if direct:
            argv.remove('--direct')
        record, storage = composed.take_composed_args(argv)
        return spin_nodes(composed.factories(record, storage) + [PlantNode], args=argv,
                          until_finished=True, help_text=__doc__ + (main.__doc__ or ''),
                          direct=direct)
    return spin_nodes([PlantNode], args=argv, help_text=__doc__ + (main.__doc__ or ''))


if __name__ == '__main__':
    raise SystemExit(main())
