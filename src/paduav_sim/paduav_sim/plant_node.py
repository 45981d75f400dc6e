"""Plant simulator node: per-subplane commands in; odometry, joint states and ``/clock`` out.

Wraps :class:`paduav_sim.world.SimWorld` (full multibody dynamics, actuator limits, disturbance,
sensor noise). It is the clock of the graph: every node runs on the sim time it publishes.

Each control period (``sim.control_rate_hz``) at sim time t_k the plant publishes
``/paduav/odom`` and ``/paduav/joint_states`` (``SimWorld.sense()``: noisy, UNDELAYED, stamped
t_k; each subscriber applies its own configured delay), ``/clock`` = t_k and the true state on
``/paduav/sim/ground_truth/{odom,joint_states}`` (built and published only while the topic has
a subscriber, e.g. a recorder). Then:

- lockstep (``nodes.plant.mode: lockstep``, default): it waits until the commands of both
  subplanes stamped t_k have arrived, applies them, advances one control period (physics
  substeps at ``sim.physics_rate_hz``) and publishes t_{k+1}. If a command has not arrived
  within ``nodes.plant.command_timeout`` seconds of wall time, the timeout is logged, counted
  and shown on ``/diagnostics`` and the plant advances with the last valid command (or zero
  thrust and torque, ``nodes.plant.timeout_action``); after
  ``nodes.plant.max_consecutive_timeouts`` timeouts in a row the run is aborted (exit code 3).
- realtime (``nodes.plant.mode: realtime``): it advances paced by the wall clock with the newest
  commands; a command older than ``nodes.plant.max_command_age`` (sim time) is stale, counted,
  and replaced by the timeout action.

Before t_0 the plant publishes one priming sample stamped ``PRIME_STAMP`` (-100 s): a delayed
subscription holds it until its delay has elapsed, exactly as the headless runner primes its
delay lines (``FeedbackDelays.prime``), so the node stack and ``scenario`` see the same
measurements for the same seed.

At the end (``nodes.plant.duration`` of sim time, divergence, abort or Ctrl-C) it writes
``trajectory.csv``, ``summary.json`` and the plots to ``nodes.plant.out_dir`` with the writer of
the headless runner (:func:`paduav_sim.scenario.write_outputs`).
"""

import math
import os
import sys
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from paduav_control.core import so3
from paduav_control.core.params import convert_degrees, params_from_tree
from paduav_control.core.types import SubplaneCommand
from paduav_control.nodes.common import (
    arrays_to_joint_state,
    data_qos,
    msg_to_command,
    msg_to_reference,
    msg_to_setpoint,
    msg_to_wrench,
    ns_to_stamp,
    PaduavNode,
    ParamSpec,
    Rejected,
    run_status_qos,
    sec_to_ns,
    spin_nodes,
    state_to_odom,
    steady_clock,
    TOPICS,
    tree_from_values,
    vehicle_specs,
)
from paduav_msgs.msg import (
    AttitudeSetpoint as AttitudeSetpointMsg,
    FlatReference as FlatReferenceMsg,
    SubplaneCommand as SubplaneCommandMsg,
)

from . import scenario as headless
from .world import (
    DELAY_DEFAULTS,
    DISTURBANCE_DEFAULTS,
    NOISE_DEFAULTS,
    PHYSICS_BACKENDS,
    SIM_DEFAULTS,
    SimWorld,
)

PRIME_STAMP = -100.0  # s, stamp of the priming sample ("held since -inf")
DRAIN_TIME = 0.3  # s (wall), wait for the last desired values before writing the outputs
EXIT_DIVERGED = 1
EXIT_ABORTED = 3

NOISE_DEG = ('attitude', 'joint_angle')  # noise keys written in degrees in config/paduav.yaml


def world_specs():
    """Typed parameters of the ``sim``, ``delays``, ``noise`` and ``disturbance`` sections."""
    specs = []
    for key, value in SIM_DEFAULTS.items():
        if key == 'physics_backend':
            specs.append(ParamSpec('sim.physics_backend', str(value),
                                   'plant simulator: RKMK4 substeps in the compiled kernel or '
                                   'the pure-Python reference (same bits; auto = compiled '
                                   'when built)', '', choices=PHYSICS_BACKENDS, read_only=True))
            continue
        default = bool(value) if isinstance(value, bool) else float(value)
        specs.append(ParamSpec(f'sim.{key}', default, f'plant simulator: {key}', '',
                               None if isinstance(value, bool) else 0.0, read_only=True))
    for key, value in DELAY_DEFAULTS.items():
        specs.append(ParamSpec(f'delays.{key}', float(value), f'feedback delay of {key} '
                               '(recorded in the summary; applied by the subscribers)', 's',
                               0.0, 10.0, read_only=True))
    for key, value in NOISE_DEFAULTS.items():
        if key in NOISE_DEG:
            specs.append(ParamSpec(f'noise.{key}_deg', math.degrees(value),
                                   f'measurement noise std of {key}', 'deg', 0.0,
                                   read_only=True))
        else:
            specs.append(ParamSpec(f'noise.{key}', float(value),
                                   f'measurement noise std of {key}', 'SI', 0.0,
                                   read_only=True))
    for key, value in DISTURBANCE_DEFAULTS.items():
        if isinstance(value, list):
            specs.append(ParamSpec(f'disturbance.{key}', [float(v) for v in value],
                                   f'disturbance {key}', 'N or N m', length=3, read_only=True))
        else:
            specs.append(ParamSpec(f'disturbance.{key}', float(value), f'disturbance {key}',
                                   'SI', 0.0, read_only=True))
    return specs


PLANT_SPECS = [
    ParamSpec('nodes.plant.mode', 'lockstep', 'lockstep (deterministic) or realtime (wall '
              'clock pacing)', '', choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('nodes.plant.scenario', 'case1', 'scenario name or YAML path (initial state, '
              'duration, summary)', read_only=True),
    ParamSpec('nodes.plant.seed', 0, 'seed of the noise and disturbance generators', '',
              0, 2 ** 31 - 1, read_only=True),
    ParamSpec('nodes.plant.ideal', False, 'no noise, delays, disturbance or rotor lag',
              read_only=True),
    ParamSpec('nodes.plant.duration', -1.0, "simulated time to run; < 0: the scenario's; "
              '0: until stopped', 's', -1.0, 1e6, read_only=True),
    ParamSpec('nodes.plant.out_dir', '', 'write trajectory.csv, summary.json and plots here '
              'at the end (empty: nothing)', read_only=True),
    ParamSpec('nodes.plant.plots', True, 'also write the plots', read_only=True),
    ParamSpec('nodes.controller', 'singularity_free', 'controller name, for the summary', '',
              choices=('singularity_free', 'baseline'), read_only=True),
    ParamSpec('nodes.plant.command_timeout', 2.0, 'lockstep: wall time to wait for the '
              'commands of a step before reporting a timeout', 's', 0.0, 3600.0,
              low_open=True),
    ParamSpec('nodes.plant.resend_after', 0.5, 'lockstep: wall time after which a step whose '
              'commands have not all arrived is published once more (a message lost from a '
              'full queue; nodes that already answered repeat their answer); 0 disables',
              's', 0.0, 3600.0),
    ParamSpec('nodes.plant.timeout_action', 'hold_last', 'command used after a timeout or '
              'for a stale command', '', choices=('hold_last', 'zero')),
    ParamSpec('nodes.plant.max_consecutive_timeouts', 5, 'abort the run after this many '
              'timeouts in a row (0: never)', '', 0, 1000000),
    ParamSpec('nodes.plant.max_command_age', 0.05, 'realtime: a command older than this (sim '
              'time) is stale', 's', 0.0, 10.0, low_open=True),
    ParamSpec('nodes.plant.wait_for_graph', True, 'start only when every node of the stack '
              'is connected', read_only=True),
    ParamSpec('nodes.plant.extra_subscribers', 0, "subscribers besides the stack's that every "
              'topic must have before the start (1 with a recorder)', '', 0, 100,
              read_only=True),
    ParamSpec('nodes.plant.startup_timeout', 60.0, 'wall time to wait for the graph before '
              'starting anyway (reported)', 's', 0.0, 3600.0, read_only=True),
    ParamSpec('nodes.plant.startup_settle', 0.5, 'wall time between the graph being complete '
              'and the first step (endpoint matching)', 's', 0.0, 60.0, read_only=True),
    ParamSpec('nodes.plant.stop_on_divergence', True, 'end the run on divergence like the '
              'headless runner', read_only=True),
]

# Topics whose publishers and subscribers the lockstep start waits for: (topic, pubs, subs).
GRAPH = (
    (TOPICS['odom'], 1, 2), (TOPICS['joint_states'], 1, 3), (TOPICS['reference'], 1, 3),
    (TOPICS['force_command'], 1, 2), (TOPICS['attitude_setpoint'], 1, 2),
    (TOPICS['allocation'].format(i=1), 1, 1), (TOPICS['allocation'].format(i=2), 1, 1),
    (TOPICS['command'].format(i=1), 1, 1), (TOPICS['command'].format(i=2), 1, 1),
)


def build_table(records, refs, setpoints, forces, wrenches, scn):
    """Trajectory table (:data:`paduav_sim.scenario.COLUMNS`) from per-step records.

    Parameters
    ----------
    records : list of (t, stamp ns, true BodyState, (cmd1, cmd2) applied, (T1, T2, tau1 (3,),
        tau2 (3,)) as held by the plant, fresh bool)
    refs, setpoints, forces, wrenches : dict stamp ns -> FlatReference, q_d (4,),
        F_ext,d (3,), tau_b (3,), as received on the topics (the last one is held when a stamp
        is missing; forces and torques are NaN then)
    scn : scenario dict (its reference fills a missing first reference)
    """
    rows = []
    last_ref, last_qd = None, np.full(4, np.nan)
    nan3 = np.full(3, np.nan)
    for t, ns, s, cmds, held, fresh in records:
        ref = refs.get(ns, last_ref)
        if ref is None:
            ref = headless.refgen.from_config(scn.get('reference', {})).sample(t)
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


class PlantNode(PaduavNode):
    """The simulated PADUAV as a ROS node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('plant', vehicle_specs() + world_specs() + PLANT_SPECS, **kwargs)
        tree = convert_degrees(tree_from_values({
            **self.values('vehicle.'), **self.values('sim.'), **self.values('delays.'),
            **self.values('noise.'), **self.values('disturbance.')}))
        self.params = params_from_tree(tree)
        self.mode = self.p('nodes.plant.mode')
        self.seed = int(self.p('nodes.plant.seed'))
        self.ideal = bool(self.p('nodes.plant.ideal'))
        self.scn = headless.load_scenario(self.p('nodes.plant.scenario'))
        duration = float(self.p('nodes.plant.duration'))
        self.duration = float(self.scn.get('duration', 20.0)) if duration < 0.0 else duration
        self.world = SimWorld(self.params, seed=self.seed, ideal=self.ideal)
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
        for i in (1, 2):
            self.create_subscription(SubplaneCommandMsg, TOPICS['command'].format(i=i),
                                     lambda msg, i=i: self._on_command(i, msg), qos)
            self.watch_input(f'command{i}')
        self.create_subscription(FlatReferenceMsg, TOPICS['reference'], self._on_reference, qos)
        self.create_subscription(AttitudeSetpointMsg, TOPICS['attitude_setpoint'],
                                 self._on_setpoint, qos)
        self.create_subscription(WrenchStamped, TOPICS['force_command'], self._on_force, qos)
        self.create_subscription(WrenchStamped, TOPICS['body_wrench'], self._on_body_wrench, qos)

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

        self.world.reset(headless.initial_state(self.scn))
        self._prime = self.world.sense()
        clock = steady_clock()
        self._start_timer = self.create_timer(0.05, self._try_start, clock=clock)
        if self.mode == 'lockstep':
            self._watchdog = self.create_timer(0.02, self._check_timeout, clock=clock)
        self.get_logger().info(
            f'{self.mode} plant: scenario {self.scn.get("name")}, seed {self.seed}, '
            f'{"ideal, " if self.ideal else ""}{self.duration:g} s at '
            f'{1.0 / self.dt:g} Hz control / {1.0 / self.world.h:g} Hz physics '
            f'({self.world.physics_backend})')

    # ---------------------------------------------------------------- start-up
    def graph_missing(self):
        """Topics of :data:`GRAPH` that lack a publisher or subscriber (empty when ready)."""
        missing = []
        extra = int(self.p('nodes.plant.extra_subscribers'))
        for topic, pubs, subs in GRAPH:
            subs += extra
            n_pub = self.count_publishers(topic)
            n_sub = self.count_subscribers(topic)
            if n_pub < pubs or n_sub < subs:
                missing.append(f'{topic} ({n_pub}/{pubs} pub, {n_sub}/{subs} sub)')
        # the plant's own endpoints must also be matched (not only discovered)
        for pub, need in ((self._pub_odom, 2), (self._pub_joints, 3), (self._pub_clock, 1),
                          (self._pub_gt_odom, 0), (self._pub_gt_joints, 0)):
            need += extra
            if pub.get_subscription_count() < need:
                missing.append(f'{pub.topic_name} matched by {pub.get_subscription_count()}/'
                               f'{need}')
        return missing

    def _try_start(self):
        now = time.monotonic()
        missing = self.graph_missing() if self.p('nodes.plant.wait_for_graph') else []
        if missing and now - self._startup_wall < self.p('nodes.plant.startup_timeout'):
            self.set_status(0, 'waiting for the graph: ' + '; '.join(missing))
            self._graph_ok_since = None
            return
        if missing:
            self.count('startup_incomplete')
            self.get_logger().error('starting with an incomplete graph: ' + '; '.join(missing))
        elif self._graph_ok_since is None:
            self._graph_ok_since = now
            return
        elif now - self._graph_ok_since < self.p('nodes.plant.startup_settle'):
            return
        self._start_timer.cancel()
        self.set_status(0, 'running')
        self.get_logger().info(f'graph complete: starting the {self.mode} run')
        self.wall_start = time.monotonic()
        self._publish_prime()
        self._publish_step()
        if self.mode == 'realtime':
            self._rt_timer = self.create_timer(self.dt, self._realtime_tick,
                                               clock=steady_clock())

    # ---------------------------------------------------------------- publishing
    def _publish(self, publisher, msg):
        publisher.publish(msg)
        self._step_msgs.append((publisher, msg))

    def _publish_sample(self, sample, ns):
        self._publish(self._pub_odom, state_to_odom(sample, ns, Odometry))
        self._publish(self._pub_joints, arrays_to_joint_state(ns, sample.beta,
                                                              sample.beta_dot, JointState))

    def _publish_prime(self):
        self._step_msgs = []
        self._publish_sample(self._prime, sec_to_ns(PRIME_STAMP))
        self._prime_msgs = self._step_msgs

    def _publish_step(self):
        """Publish the state at the current time and wait for its commands."""
        t = self.world.t
        ns = sec_to_ns(t)
        self.current_ns = ns
        self.fresh = {1: None, 2: None}
        self._resent = False
        sample = self.world.sense()
        self._step_msgs = []
        self._publish_sample(sample, ns)
        if self.k == 0:
            # the priming sample again, after t_0's: a subscriber matched between the two
            # still holds the priming sample (DelayedSignal keeps the oldest one)
            for publisher, msg in self._prime_msgs:
                self._publish(publisher, msg)
        clock = ClockMsg()
        clock.clock = ns_to_stamp(ns)
        self._publish(self._pub_clock, clock)
        # The ground truth is for recorders only: published after /clock, off the loop's
        # critical path, and only built when something subscribes to it (a message nobody
        # subscribes to reaches no one: VOLATILE durability).
        gt_odom = self._pub_gt_odom.get_subscription_count() > 0
        gt_joints = self._pub_gt_joints.get_subscription_count() > 0
        if gt_odom or gt_joints:
            truth = self.world.true_state()
            if gt_odom:
                self._publish(self._pub_gt_odom, state_to_odom(truth, ns, Odometry))
            if gt_joints:
                self._publish(self._pub_gt_joints, arrays_to_joint_state(
                    ns, truth.beta, truth.beta_dot, JointState))
        self._published_wall = time.monotonic()
        self.waiting = True

    # ---------------------------------------------------------------- inputs
    def _on_command(self, i, msg):
        got = self.accept(f'command{i}', msg_to_command, msg, i)
        if got is None:
            return
        ns, cmd = got
        self.latest[i] = (ns, cmd)
        self.last_valid[i] = cmd
        if self.mode != 'lockstep':
            return
        if ns == self._stepped_ns:
            self.count('commands_repeated')  # an answer to a re-sent step: already applied
            return
        if not self.waiting or ns != self.current_ns:
            self.count('commands_late')
            self.get_logger().warn(f'command{i} stamped {ns / 1e9:.3f} s ignored (waiting for '
                                   f'{(self.current_ns or 0) / 1e9:.3f} s)',
                                   throttle_duration_sec=1.0)
            return
        self.fresh[i] = cmd
        if self.fresh[1] is not None and self.fresh[2] is not None:
            self.consecutive_timeouts = 0
            self._step(self.fresh[1], self.fresh[2], True)

    def _on_reference(self, msg):
        got = self.accept('reference', msg_to_reference, msg, mark_seen=False)
        if got is not None:
            self.refs[got[0]] = got[1]

    def _on_setpoint(self, msg):
        got = self.accept('attitude_setpoint', msg_to_setpoint, msg, mark_seen=False)
        if got is not None:
            self.setpoints[got[0]] = got[1].q_d

    def _on_force(self, msg):
        got = self.accept('force_command', msg_to_wrench, msg, mark_seen=False)
        if got is not None:
            self.forces[got[0]] = got[1]

    def _on_body_wrench(self, msg):
        try:
            ns, _, torque = msg_to_wrench(msg)
        except Rejected as exc:
            self.reject('body_wrench', exc)
            return
        self.wrenches[ns] = torque

    # ---------------------------------------------------------------- stepping
    def _safe(self, i):
        """Command used when none is fresh: the last valid one received, or zero."""
        if self.p('nodes.plant.timeout_action') == 'hold_last' and \
                self.last_valid[i] is not None:
            return self.last_valid[i]
        return SubplaneCommand(subplane=i)

    def _check_timeout(self):
        if not self.waiting or self._finishing or self.wall_start is None:
            return
        now = time.monotonic()
        waited = now - self._published_wall
        timeout = self.p('nodes.plant.command_timeout')
        resend = self.p('nodes.plant.resend_after')
        if self.k > 0 and not self._resent and 0.0 < resend <= waited < timeout:
            # A lost message (e.g. a subscription queue overflowed while its node was
            # starved of CPU) would otherwise cost a timeout and a held command: publish the
            # same step again; the nodes that answered repeat their answer, the others
            # compute it now, so the run stays the deterministic one.
            self._resent = True
            missing = [i for i in (1, 2) if self.fresh[i] is None]
            self.count('step_resends')
            self.get_logger().warn(f't = {self.world.t:.3f} s: no command from subplane '
                                   f'{" and ".join(str(i) for i in missing)} after '
                                   f'{waited:.2f} s (wall): sending the step again')
            for publisher, msg in self._step_msgs:
                publisher.publish(msg)
            return
        if waited < timeout:
            return
        missing = [i for i in (1, 2) if self.fresh[i] is None]
        if self.k == 0 and now - self.wall_start < self.p('nodes.plant.startup_timeout'):
            # First step: DDS endpoints may still be matching although the graph is complete.
            # Send the same messages again (the nodes that already answered re-send their
            # cached outputs), so the run stays deterministic instead of losing step 0.
            self.count('startup_retries')
            self.get_logger().warn(f'no command for the first step yet (subplane '
                                   f'{" and ".join(str(i) for i in missing)}): sending it '
                                   'again')
            for publisher, msg in self._prime_msgs + self._step_msgs:  # prime, t_0, prime
                publisher.publish(msg)
            self._published_wall = now
            return
        self.count('command_timeouts')
        for i in missing:
            self.count(f'command{i}.timeouts')
        self.consecutive_timeouts += 1
        text = (f't = {self.world.t:.3f} s: no command from subplane '
                f'{" and ".join(str(i) for i in missing)} within {waited:.2f} s (wall); '
                f'using {self.p("nodes.plant.timeout_action")}')
        self.get_logger().error(text)
        self.set_status(2, 'command timeout: ' + text)
        self.publish_diagnostics()
        limit = self.p('nodes.plant.max_consecutive_timeouts')
        if limit and self.consecutive_timeouts >= limit:
            self.abort(f'{self.consecutive_timeouts} consecutive command timeouts (subplane '
                       f'{" and ".join(str(i) for i in missing)} silent)')
            return
        cmds = [self.fresh[i] if self.fresh[i] is not None else self._safe(i) for i in (1, 2)]
        self._step(cmds[0], cmds[1], False)

    def _realtime_tick(self):
        if self._finishing:
            return
        now_ns = self.current_ns
        cmds, fresh = [], True
        for i in (1, 2):
            item = self.latest[i]
            age = (now_ns - item[0]) / 1e9 if item is not None else math.inf
            if age > self.p('nodes.plant.max_command_age'):
                fresh = False
                self.count('stale_commands')
                self.count(f'command{i}.stale')
                self.get_logger().warn(f'command{i} stale (age {age:.3f} s sim)',
                                       throttle_duration_sec=1.0)
                cmds.append(self._safe(i))
            else:
                cmds.append(item[1])
        self._step(cmds[0], cmds[1], fresh)

    def _step(self, cmd1, cmd2, fresh):
        """Apply the commands, log the row, check divergence, advance, publish the next state."""
        self.waiting = False
        ns = self.current_ns
        self._stepped_ns = ns
        if self.world.apply(cmd1, cmd2):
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
        self.world.advance(self.dt)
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
        """End the run because the graph stopped answering (exit code 3)."""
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
        self.write_outputs()
        self.publish_diagnostics()
        self.finished = True

    def close(self):
        """On shutdown (Ctrl-C): write what has run so far."""
        if not self.outputs_written and self.records:
            self.wall_end = self.wall_end or time.monotonic()
            self.abort_reason = self.abort_reason or 'interrupted'
            self.write_outputs()

    # ---------------------------------------------------------------- outputs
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
                   stack_counters=dict(self.counters))
        return out

    def write_outputs(self):
        """Write trajectory.csv, summary.json and plots (once) when ``out_dir`` is set."""
        out_dir = self.p('nodes.plant.out_dir')
        if not out_dir or self.outputs_written:
            return
        self.outputs_written = True
        table = self.table()
        summary = self.summary(table)
        headless.write_outputs(out_dir, table, summary, plots=self.p('nodes.plant.plots'))
        self.get_logger().info(f'wrote {out_dir}/trajectory.csv, summary.json'
                               + (' and plots' if self.p('nodes.plant.plots') else ''))


def outputs_from_bag(bag, out_dir, config=None, scenario=None, controller='singularity_free',
                     plots=True, seed=0):
    """Write ``trajectory.csv``, ``summary.json`` and plots from a bag of the stack.

    The bag is one written by :class:`paduav_control.nodes.recording.RecorderNode`. Rows are
    the stamps that have the true state and both commands (the commands stamped t_k are the ones
    the lockstep plant applied at t_k). Returns the summary dict.
    """
    from paduav_control.core.params import load_params
    from paduav_control.nodes.recording import read_bag
    data = read_bag(bag)
    c1, c2 = data['commands'][1], data['commands'][2]
    records = []
    for ns in sorted(data['truth']):
        if ns < 0 or ns not in c1 or ns not in c2:
            continue
        held = (c1[ns].thrust, c2[ns].thrust, c1[ns].torque, c2[ns].torque)
        records.append((ns / 1e9, ns, data['truth'][ns], (c1[ns], c2[ns]), held, True))
    scn = headless.load_scenario(scenario or 'case1')
    table = build_table(records, data['refs'], data['setpoints'], data['forces'],
                        data['wrenches'], scn)
    world = SimWorld(load_params(config), seed=seed)
    duration = len(records) * world.control_period
    summary = headless.summarize(table, scn, controller, seed, False, duration, 0.0, world)
    summary.update(runner='rosbag', bag=os.path.abspath(str(bag)),
                   messages_rejected=data['rejected'])
    headless.write_outputs(out_dir, table, summary, plots)
    return summary


def _from_bag_main(argv):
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
    summary = outputs_from_bag(opts.from_bag, opts.out, opts.config, opts.scenario,
                               opts.controller, not opts.no_plots)
    print(f'wrote {opts.out} from {opts.from_bag}: {summary.get("control_steps")} steps')
    return 0


def main(args=None):
    """Run the plant node; exit code 1 when diverged, 3 when aborted.

    ``--composed`` also runs every control node in this process and executor
    (:func:`paduav_control.nodes.composed.factories`; ``--record BAG`` adds the recorder);
    ``--from-bag BAG --out DIR`` only writes the scenario outputs of a recorded bag.
    """
    argv = list(sys.argv if args is None else args)
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '--from-bag' in head:
        return _from_bag_main(head[1:])
    if '--composed' in head:
        from paduav_control.nodes import composed
        argv.remove('--composed')
        record, storage = composed.take_composed_args(argv)
        return spin_nodes(composed.factories(record, storage) + [PlantNode], args=argv,
                          until_finished=True, help_text=__doc__ + (main.__doc__ or ''))
    return spin_nodes([PlantNode], args=argv, help_text=__doc__ + (main.__doc__ or ''))


if __name__ == '__main__':
    raise SystemExit(main())
