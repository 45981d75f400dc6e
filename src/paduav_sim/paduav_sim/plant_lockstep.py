"""The plant's lockstep protocol: start on a complete graph, publish a step, wait for its commands.

Mixed into :class:`paduav_sim.plant_node.PlantNode` (whose state it uses). The start-up and the
publication of a step (priming sample, state, ``/clock``, ground truth) serve both modes; the
command pairing, the re-send of a step and the command timeout are lockstep only
(``docs/node_stack.md``).
"""

import time

from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from paduav_control.nodes.conversions import arrays_to_joint_state, msg_to_command, state_to_odom
from paduav_control.nodes.timing import ns_to_stamp, sec_to_ns
from paduav_control.nodes.topics import TOPICS

PRIME_STAMP = -100.0  # s, stamp of the priming sample ("held since -inf")

# Topics whose publishers and subscribers the lockstep start waits for: (topic, pubs, subs).
GRAPH = (
    (TOPICS['odom'], 1, 2), (TOPICS['joint_states'], 1, 3), (TOPICS['reference'], 1, 3),
    (TOPICS['force_command'], 1, 2), (TOPICS['attitude_setpoint'], 1, 2),
    (TOPICS['allocation'].format(i=1), 1, 1), (TOPICS['allocation'].format(i=2), 1, 1),
    (TOPICS['command'].format(i=1), 1, 1), (TOPICS['command'].format(i=2), 1, 1),
    (TOPICS['allocation_status'], 1, 1),
)


class LockstepProtocol:
    """Start-up, step publication, command pairing, re-send and timeout of the plant node."""

    # ---------------------------------------------------------------- start-up
    def graph_missing(self):
        """Topics of :data:`GRAPH` that lack a publisher or subscriber (empty when ready)."""
        missing = []
        extra = int(self.p('nodes.plant.extra_subscribers'))
        if self.direct:
            # the loop is in-process, complete by construction; only subscribers elsewhere (a
            # recorder) need DDS matching of the plant's own publishers
            for pub in (self._pub_odom, self._pub_joints, self._pub_clock):
                if extra and pub.dds_subscription_count() < extra:
                    missing.append(f'{pub.topic_name} matched by fewer than {extra} outside')
            return missing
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
        self._publish_step()   # realtime: paced once step 0 is answered (start_pacing)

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
        self.stage_times.published(ns, time.monotonic())
        self._publish_sample(sample, ns)
        if self.k == 0:
            # the priming sample again, after t_0's: a subscriber matched between the two
            # still holds the priming sample (DelayedSignal counts the oldest until it releases)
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
        self._publish_visualization(ns)   # markers and /tf, while subscribed
        self._published_wall = time.monotonic()
        self.waiting = True

    # ---------------------------------------------------------------- inputs
    def _on_command(self, i, msg):
        got = self.accept(f'command{i}', msg_to_command, msg, i)
        if got is None:
            return
        ns, cmd = got
        self.stage_times.arrived(f'command{i}', ns, time.monotonic())
        if self.latest[i] is None or ns >= self.latest[i][0]:
            self.latest[i] = (ns, cmd)
            self.last_valid[i] = cmd
        if self.mode != 'lockstep':
            if self._rt_timer is None:
                if self._commands_current():
                    self.start_pacing('step 0 answered')
            elif self._rt_waited and self._commands_current():
                self._realtime_step(late=True)  # a late command, still applied at its stamp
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
        if self.fresh[1] is not None and self.fresh[2] is not None and \
                (self.sitl is None or self.sitl.ready()):   # mavlink: and both setpoints
            self.consecutive_timeouts = 0
            self._step(self.fresh[1], self.fresh[2], True)

    def _check_timeout(self):
        if not self.waiting or self._finishing or self.wall_start is None:
            return
        now = time.monotonic()
        waited = now - self._published_wall
        timeout = self.p('nodes.plant.command_timeout')
        resend = self.p('nodes.plant.resend_after')
        missing = [i for i in (1, 2) if self.fresh[i] is None]
        starting = self.k == 0 and now - self.wall_start < self.p('nodes.plant.startup_timeout')
        if self.mode != 'lockstep':
            if self._rt_timer is not None:
                return                          # paced: plant_realtime holds or waits
            if not starting:
                self.count('startup_incomplete')
                self.get_logger().error(
                    f'no command for the first step after {now - self.wall_start:.1f} s '
                    '(wall): starting the realtime run anyway')
                self.start_pacing('startup timeout')
                return
        if starting:
            # First step: the graph is complete as the plant sees it, but a node's publisher
            # may not have matched its subscriber yet (discovery is not symmetric), and a
            # message published before that is lost. Send the same messages again every
            # resend_after (the nodes that already answered re-send their cached outputs), so
            # the run stays deterministic instead of losing step 0; never a timeout.
            if waited < (resend if resend > 0.0 else timeout):
                return
            self.count('startup_retries')
            self.get_logger().warn(f'no command for the first step yet (subplane '
                                   f'{" and ".join(str(i) for i in missing)}): sending it '
                                   'again', throttle_duration_sec=2.0)
            for publisher, msg in self._prime_msgs + self._step_msgs:  # prime, t_0, prime
                publisher.publish(msg)
            self._published_wall = now
            return
        if self.k > 0 and not self._resent and 0.0 < resend <= waited < timeout:
            # A lost message (e.g. a subscription queue overflowed while its node was
            # starved of CPU) would otherwise cost a timeout and a held command: publish the
            # same step again; the nodes that answered repeat their answer, the others
            # compute it now, so the run stays the deterministic one.
            self._resent = True
            self.count('step_resends')
            self.get_logger().warn(f't = {self.world.t:.3f} s: no command from subplane '
                                   f'{" and ".join(str(i) for i in missing)} after '
                                   f'{waited:.2f} s (wall): sending the step again')
            for publisher, msg in self._step_msgs:
                publisher.publish(msg)
            return
        if waited < timeout:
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
