"""The base class of every PADUAV node: parameters, counters, re-sends, staleness, diagnostics.

Nothing here is control algorithm: :class:`PaduavNode` declares and validates the node's
parameters (:mod:`paduav_control.nodes.parameters`), builds the core objects from them, keeps the
outputs of the last stamp for a re-send, counts accepted and rejected messages, watches inputs
for staleness (:class:`paduav_control.nodes.liveness.InputWatch`: wall clock, against the
plant's heartbeat), times its work and publishes ``/diagnostics``. In a direct process
(:mod:`paduav_control.nodes.local_bus`) its publishers and subscriptions of the loop topics are
in-process.
"""

import time

from paduav_control.core.params import convert_degrees, params_from_tree
from paduav_control.nodes import local_bus
from paduav_control.nodes.latency import LatencyStats
from paduav_control.nodes.liveness import InputWatch
from paduav_control.nodes.node_config import check_overrides
from paduav_control.nodes.parameters import common_specs, tree_from_values, validate_values
from paduav_control.nodes.timing import NS_PER_S, stamp_to_ns, steady_clock
from paduav_control.nodes.topics import data_qos, run_status_qos, TOPICS
from paduav_control.nodes.validation import Rejected

try:  # ROS pieces are imported lazily: the module imports without rclpy (HAVE_RCLPY).
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock as ClockMsg
    HAVE_RCLPY = True
except ImportError:  # pragma: no cover - exercised only without a ROS environment
    HAVE_RCLPY = False
    Node = object


class PaduavNode(Node):
    """Base class: parameters from :class:`ParamSpec`, counters, ``/diagnostics``, staleness.

    Subclasses call :meth:`declare_specs` once, register inputs with :meth:`watch_input`,
    count with :meth:`count` / :meth:`reject`. ``use_sim_time`` defaults to true.
    """

    def __init__(self, name, specs=(), **kwargs):
        super().__init__(name, **kwargs)
        if 'use_sim_time' not in getattr(self, '_parameter_overrides', {}):
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self._specs = list(common_specs()) + list(specs)
        # the file and -p values, checked against the schema of every runner (ints accepted)
        check_overrides(self._parameter_overrides, [s.name for s in self._specs])
        self._reconfigure = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        for spec in self._specs:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        self._reconfigure = False  # the declarations above are the initial configuration
        self.counters = {}
        self._watch = InputWatch(self.p('nodes.stale_timeout'))
        self.work = LatencyStats()  # wall time from a complete input set to the published output
        self._sent_ns, self._sent = None, []
        self._status_level = 0
        self._status_message = 'ok'
        self.finished = False
        self.exit_code = 0
        self._diag_pub = self.create_publisher(DiagnosticArray, TOPICS['diagnostics'],
                                               data_qos())
        self._diag_timer = self.create_timer(self.p('nodes.diagnostics_period'),
                                             self.publish_diagnostics, clock=steady_clock())
        # The plant announces the end of its run (latched): silent inputs are then expected,
        # not stale. A plant that dies without announcing it still makes them stale.
        self.run_finished_at = None
        self.create_subscription(ClockMsg, TOPICS['run_finished'], self._on_run_finished,
                                 run_status_qos())
        # The plant's heartbeat: while it is fresh, silence on an input that delivered the
        # plant's current step is the lockstep graph waiting, not staleness (InputWatch).
        self.create_subscription(ClockMsg, TOPICS['heartbeat'], self._on_heartbeat,
                                 data_qos(1))

    # in-process delivery (direct layout) ------------------------------------------------------
    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """``Node.create_publisher``; on a loop topic of a direct process, a bus publisher."""
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        bus = local_bus.current()
        if bus is not None and bus.carries(pub.topic_name):
            return bus.publisher(pub)
        return pub

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """``Node.create_subscription``; on a loop topic of a direct process, in-process.

        The time source's ``/clock`` subscription comes here too, so in the direct layout no
        node's clock costs a DDS delivery per step.
        """
        bus = local_bus.current()
        if bus is not None and not kwargs.get('raw', False):
            name = self.resolve_topic_name(topic)
            if bus.carries(name):
                return bus.subscribe(name, callback)
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    def _on_heartbeat(self, msg):
        self._watch.heartbeat(time.monotonic(), stamp_to_ns(msg.clock))

    def _on_run_finished(self, msg):
        if self.run_finished_at is None:
            self.run_finished_at = stamp_to_ns(msg.clock) / NS_PER_S
            self.get_logger().info(f'the plant finished its run at t = '
                                   f'{self.run_finished_at:.3f} s: inputs are no longer '
                                   'watched for staleness')
            self.publish_diagnostics()  # the final counters and latencies, for the summary

    # parameters -----------------------------------------------------------------------------
    def _on_set_parameters(self, params):
        err = validate_values(self._specs, [(p.name, p.value) for p in params])
        if err is None:
            err = self.validate_parameters({p.name: p.value for p in params})
        if err:
            self.get_logger().error(f'rejected parameter: {err}')
            return SetParametersResult(successful=False, reason=err)
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params):
        names = {s.name for s in self._specs}
        if any(p.name in names for p in params):
            self._reconfigure = True

    def validate_parameters(self, values):
        """Cross-parameter checks of a subclass: return an error naming the parameter or None."""
        return None

    def send(self, ns, publisher, msg):
        """Publish ``msg`` computed for stamp ``ns`` and keep it for :meth:`resend`."""
        if self._sent_ns != ns:
            self._sent_ns, self._sent = ns, []
        self._sent.append((publisher, msg))
        publisher.publish(msg)

    def resend(self, ns):
        """Publish again the outputs computed for stamp ``ns`` (a repeated input)."""
        if ns == self._sent_ns:
            for publisher, msg in self._sent:
                publisher.publish(msg)
            self.count('resent')

    def p(self, name):
        """Current value of parameter ``name``."""
        return self.get_parameter(name).value

    def values(self, prefix):
        """``{name: value}`` of every declared spec whose name starts with ``prefix``."""
        return {s.name: self.p(s.name) for s in self._specs if s.name.startswith(prefix)}

    def core_params(self):
        """:class:`PaduavParams` from this node's ``vehicle.*``, ``gains.*`` and ``control.*``.

        ``control.*`` keys the node does not declare (another node's extension) keep the
        defaults of ``config/paduav.yaml``; ``_deg`` values are converted as the file's are.
        """
        return params_from_tree(convert_degrees(tree_from_values(
            {**self.values('vehicle.'), **self.values('gains.'), **self.values('control.')})))

    def core_chain(self, allocation='singularity_free', thrust_method='min_dbeta'):
        """The core's :class:`PaduavController` built from this node's parameters.

        Each node uses only its own stage of it (``position``, ``integral``, ``allocator``,
        ``attitude``, ``thrust``, ``joint``, ``torque_max``, and ``options`` for the extensions
        beyond the paper), so the stages are constructed exactly as the headless runner
        constructs them.
        """
        from paduav_control.core.controller import PaduavController
        return PaduavController(self.core_params(), allocation=allocation,
                                thrust_method=thrust_method)

    def take_reconfigure(self):
        """True once after any parameter changed (rebuild the core objects then)."""
        flag, self._reconfigure = self._reconfigure, False
        return flag

    # counters and diagnostics ---------------------------------------------------------------
    def count(self, key, n=1):
        """Increment counter ``key``."""
        self.counters[key] = self.counters.get(key, 0) + n

    def watch_input(self, name, stale_timeout=None):
        """Register an input whose silence is reported as stale (:class:`InputWatch`)."""
        self._watch.add(name, stale_timeout)
        self.counters.setdefault(f'{name}.received', 0)
        self.counters.setdefault(f'{name}.rejected', 0)

    def seen(self, name, ns=None):
        """Record that input ``name`` delivered a valid message (stamped ``ns``)."""
        self.count(f'{name}.received')
        if self._watch.seen(name, time.monotonic(), ns):
            self.get_logger().info(f'input {name} is alive again')

    def reject(self, name, exc):
        """Count and log (throttled) a rejected message on input ``name``."""
        self.count(f'{name}.rejected')
        self.count(f'rejected.{exc.kind}')
        self.count('rejected')
        self.get_logger().warn(f'rejected message on {name}: {exc}',
                               throttle_duration_sec=1.0)

    def accept(self, name, convert, msg, *args, mark_seen=True):
        """Convert ``msg`` of input ``name`` with ``convert(msg, *args)``.

        A :class:`Rejected` message is counted and logged (:meth:`reject`) and gives None;
        otherwise the input is marked alive (:meth:`seen`, unless ``mark_seen`` is False; the
        stamp is the first item that every converter here returns) and the converted value is
        returned.
        """
        try:
            value = convert(msg, *args)
        except Rejected as exc:
            self.reject(name, exc)
            return None
        if mark_seen:
            self.seen(name, value[0] if isinstance(value, tuple) else None)
        return value

    def offer(self, sync, key, ns, value, name=None):
        """Hand ``value`` stamped ``ns`` to ``sync`` (a :class:`StampSynchronizer`) as ``key``.

        An input the synchroniser refuses (older than the pending stamps) is counted as
        ``<name>.late`` (``name`` defaults to ``key``). When this input completes a stamp, the
        wall time of the node's work (core update and publication) is added to ``work``.
        """
        fired = sync.last_fired
        start = time.monotonic()
        if not sync.add(key, ns, value):
            self.count(f'{name or key}.late')
        elif sync.last_fired != fired:
            self.work.add(time.monotonic() - start)

    def delayed(self, ns, *signals):
        """The values of the delayed inputs ``signals`` at stamp ``ns``, or None.

        None (counted as ``delayed_not_ready``) when one of them has no sample old enough yet:
        the node's ``_fire`` then returns False and the stamp waits (see
        :class:`~paduav_control.nodes.timing.StampSynchronizer`).
        """
        values = [signal.get(ns) for signal in signals]
        if any(value is None for value in values):
            self.count('delayed_not_ready')
            return None
        return [value[1] for value in values]

    def set_status(self, level, message):
        """Set the node's diagnostic level (0 OK, 1 WARN, 2 ERROR) and message."""
        self._status_level = int(level)
        self._status_message = str(message)

    def check_stale(self):
        """Mark inputs silent for longer than their timeout; returns their names.

        An input that never delivered anything yet is only "waiting" (see
        :meth:`waiting_inputs`), not stale: start-up order is not a fault. While the plant's
        heartbeat says it waits on a step an input already delivered, that input's silence is
        the lockstep graph waiting, not staleness (:class:`InputWatch`).
        """
        self._watch.finished = self.run_finished_at is not None
        self._watch.default_timeout = self.p('nodes.stale_timeout')
        newly, stale = self._watch.check(time.monotonic())
        for name, silence in newly:
            self.count(f'{name}.stale_events')
            self.count('stale_events')
            self.get_logger().warn(f'input {name} is stale: nothing for {silence:.1f} s '
                                   '(wall clock)')
        return stale

    def waiting_inputs(self):
        """Inputs that have not delivered a valid message yet."""
        return self._watch.waiting()

    def extra_status(self):
        """(level, message) a subclass adds to its status, or None (the higher level wins)."""
        return None

    def diagnostic_values(self):
        """``{key: value}`` published on ``/diagnostics``: counters and latencies."""
        values = dict(self.counters)
        if self.work.count:
            values.update(self.work.key_values('latency.work'))
        return values

    def publish_diagnostics(self):
        """Publish one ``diagnostic_msgs/DiagnosticArray`` with level, message and counters."""
        stale = self.check_stale()
        level, message = self._status_level, self._status_message
        extra = self.extra_status()
        if extra is not None and extra[0] > level:
            level, message = extra
        waiting = self.waiting_inputs()
        if stale:
            level = max(level, 1)
            message = 'stale input: ' + ', '.join(stale)
        elif level == 0 and waiting:
            message = 'waiting for: ' + ', '.join(waiting)
        elif level == 0 and self.counters.get('rejected', 0):
            message = f'ok; {self.counters["rejected"]} messages rejected'
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        status = DiagnosticStatus()
        status.level = bytes([level])
        status.name = self.get_fully_qualified_name()
        status.hardware_id = 'paduav'
        status.message = message
        status.values = [KeyValue(key=k, value=str(v))
                         for k, v in sorted(self.diagnostic_values().items())]
        msg.status = [status]
        self._diag_pub.publish(msg)

