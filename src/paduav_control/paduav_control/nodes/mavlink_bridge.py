"""ROS 2 node: the MAVLink bridge between the PADUAV controller and the two subplane autopilots.

Subscribes
    ``/paduav/subplane{1,2}/command`` (paduav_msgs/SubplaneCommand), ``/paduav/odom``
    (nav_msgs/Odometry: body attitude, for the joint-angle and heading-offset estimates and
    the rate feedback), with ``rate_feedback: true`` ``/paduav/joint_states``
    (sensor_msgs/JointState: the measured beta1, beta2): each ``rates_thrust`` command is
    shaped by :mod:`paduav_control.bridge.companion` with the measurement of its stamp.
Publishes
    ``/paduav/subplane{i}/bridge_status`` (paduav_msgs/BridgeStatus),
    ``/paduav/subplane{i}/battery`` (sensor_msgs/BatteryState), ``/diagnostics``
    (diagnostic_msgs/DiagnosticArray: message rates, drops, heartbeat age, safety state),
    ``/paduav/bridge/joint_states`` (sensor_msgs/JointState: estimated beta1, beta2).
Services (std_srvs/Trigger, both subplanes together, both or neither)
    ``~/arm``, ``~/disarm``, ``~/set_offboard`` (also the re-engage after a fault);
    std_srvs/SetBool, ``data: true`` is the confirmation (false: refused, nothing sent):
    ``~/emergency_disarm`` (forced disarm of both), ``~/emergency_terminate`` (flight
    termination of both).

Supervision faults (a subplane disarmed, out of offboard, rebooted, silent, ...) are reported
from the bridge's I/O thread the moment they are detected: an ERROR on ``/diagnostics`` and in
the log, and in the next ``bridge_status`` (``safe_reason`` starting with ``ERROR``).

Parameters
----------
    ``config_file`` (path of a bridge YAML, default: the installed ``config/bridge.yaml``) and
    every key of that file as a ROS parameter (``subplane1.url``, ``stream_rate_hz``, ...), which
    override the file. See ``docs/mavlink_bridge.md``.

All MAVLink work runs in the bridge's own I/O thread (``paduav_control.bridge``); timing is
steady (wall) time whatever ``use_sim_time`` says: the autopilots run in real time.
``main()`` spins the node with :class:`~paduav_control.nodes.bridge_runtime.BridgeExecutor`:
subscriptions and timers in one thread, the blocking services in worker threads.
"""

import math
import os
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: I100
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState, JointState
from std_srvs.srv import SetBool, Trigger

from paduav_control.bridge.bridge import Bridge
from paduav_control.bridge.companion import shaper_from_config
from paduav_control.bridge.config import config_from_tree, ConfigError, KNOWN_TOP_KEYS
from paduav_control.core.params import convert_degrees, read_parameter_tree
from paduav_control.core.types import SubplaneCommand
from paduav_control.nodes.bridge_runtime import (
    BridgeExecutor,
    default_bridge_config,
    LockstepClock,
    merge_trees,
    nest_parameters,
)
from paduav_control.nodes.conversions import joint_state_to_arrays
from paduav_control.nodes.timing import stamp_to_ns
from paduav_control.nodes.topics import TOPICS
from paduav_control.nodes.validation import Rejected
from paduav_msgs.msg import BridgeStatus, SubplaneCommand as SubplaneCommandMsg

JOINT_NAMES = ('beta1', 'beta2')


def msg_to_command(msg, subplane):
    """paduav_msgs/SubplaneCommand -> core.types.SubplaneCommand (values unchecked)."""
    q = msg.orientation_desired
    w = msg.angular_velocity_desired
    return SubplaneCommand(
        subplane=int(msg.subplane) if msg.subplane else subplane,
        thrust=float(msg.thrust),
        torque=np.array([msg.torque.x, msg.torque.y, msg.torque.z]),
        beta_d=float(msg.joint_angle_desired), beta_dot_d=float(msg.joint_rate_desired),
        q_d=np.array([q.x, q.y, q.z, q.w]), omega_d=np.array([w.x, w.y, w.z]),
        saturated=bool(msg.saturated),
        t=msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)


class MavlinkBridgeNode(Node):
    """The bridge node; see the module docstring.

    Parameters
    ----------
    bridge : paduav_control.bridge.bridge.Bridge, optional
        A ready bridge (tests); by default one is built from the parameters.
    **kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    def __init__(self, bridge=None, **kwargs):
        kwargs.setdefault('automatically_declare_parameters_from_overrides', True)
        super().__init__('mavlink_bridge', **kwargs)
        if not self.has_parameter('config_file'):
            self.declare_parameter('config_file', default_bridge_config())
        self.cfg = self._load_config() if bridge is None else bridge.cfg
        self.bridge = bridge or Bridge(self.cfg, **(
            {'clock': LockstepClock(self.get_clock())} if self.cfg.clock == 'lockstep' else {}))
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        data_group = MutuallyExclusiveCallbackGroup()
        self.service_group = ReentrantCallbackGroup()
        self.status_pubs, self.battery_pubs = {}, {}
        for i in (1, 2):
            self.create_subscription(
                SubplaneCommandMsg, f'/paduav/subplane{i}/command',
                lambda msg, i=i: self._on_command(msg, i), qos, callback_group=data_group)
            self.status_pubs[i] = self.create_publisher(
                BridgeStatus, f'/paduav/subplane{i}/bridge_status', qos)
            self.battery_pubs[i] = self.create_publisher(
                BatteryState, f'/paduav/subplane{i}/battery', qos)
        self.create_subscription(Odometry, TOPICS['odom'], self._on_odom, qos,
                                 callback_group=data_group)
        # rate_feedback (bridge.companion): the commands of rates_thrust subplanes are shaped
        # with the odometry and joint angles of their stamp
        self.shaper = shaper_from_config(self.cfg)
        if self.shaper.active:
            self.create_subscription(JointState, TOPICS['joint_states'], self._on_joints, qos,
                                     callback_group=data_group)
        self.joint_pub = self.create_publisher(JointState, '/paduav/bridge/joint_states', qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        for name, fn in (('~/arm', self.bridge.arm), ('~/disarm', self.bridge.disarm),
                         ('~/set_offboard', self.bridge.set_offboard)):
            self.create_service(Trigger, name, lambda req, res, fn=fn, name=name:
                                self._on_trigger(fn, name, res),
                                callback_group=self.service_group)
        for action in ('disarm', 'terminate'):
            self.create_service(SetBool, f'~/emergency_{action}', lambda req, res, a=action:
                                self._on_emergency(a, req, res),
                                callback_group=self.service_group)
        self.create_timer(1.0 / self.cfg.status_rate_hz, self._publish_status,
                          callback_group=data_group, clock=self.steady)
        self.create_timer(1.0, self._publish_diagnostics, callback_group=data_group,
                          clock=self.steady)
        self._last_counts = {}
        self._last_diag_t = None
        self._last_safe = {1: None, 2: None}
        self._command_stamp = {1: -math.inf, 2: -math.inf}
        self.commands_out_of_order = {1: 0, 2: 0}
        self._diag_lock = threading.Lock()
        self.bridge.fault_listeners.append(self._on_fault)
        self.bridge.start()
        for link in self.bridge.links:
            c = link.cfg
            self.get_logger().info(
                f'subplane {c.index}: {c.url} -> system {c.target_system}/{c.target_component}'
                f' ({c.autopilot}, {c.profile}, safe action {c.safe_action}'
                f'{", signed" if c.signing_key else ""})')

    # ----------------------------------------------------------------- configuration
    def _load_config(self):
        path = self.get_parameter('config_file').value
        tree = {}
        if path:
            tree = read_parameter_tree(path)
        flat = {name: p.value for name, p in self.get_parameters_by_prefix('').items()
                if name not in ('config_file', 'use_sim_time')}
        overrides = convert_degrees(nest_parameters(flat))
        unknown = [k for k in overrides if k not in KNOWN_TOP_KEYS]
        for key in unknown:
            overrides.pop(key)   # e.g. vehicle.* from a shared /** parameter file
        tree = merge_trees(tree, overrides)
        tree.pop('config_file', None)
        tree.pop('use_sim_time', None)
        try:
            return config_from_tree(tree, base_dir=os.path.dirname(path) if path else None)
        except ConfigError as exc:
            raise ConfigError(f'{path or "parameters"}: {exc}') from exc

    # ----------------------------------------------------------------- inputs
    def _now(self):
        return self.bridge.clock()

    def _on_command(self, msg, i):
        cmd = msg_to_command(msg, i)
        if cmd.t < self._command_stamp[i]:
            # Stamped before the newest command: a late duplicate (a step the controllers
            # answered again), never a newer command, so it must not replace it.
            self.commands_out_of_order[i] += 1
            self.get_logger().warn(f'subplane {i}: command stamped {cmd.t:.3f} s dropped '
                                   f'(newest {self._command_stamp[i]:.3f} s)',
                                   throttle_duration_sec=1.0)
            return
        self._command_stamp[i] = cmd.t
        self._submit(self.shaper.command(i, stamp_to_ns(msg.header.stamp), cmd))

    def _submit(self, commands):
        """Hand the (shaped) commands that may go out now to their links."""
        for i, cmd in commands:
            reason = self.bridge.link(i).submit_command(cmd, self._now())
            if reason is not None:
                self.get_logger().warn(f'subplane {i}: command rejected: {reason}',
                                       throttle_duration_sec=1.0)

    def _on_odom(self, msg):
        q = msg.pose.pose.orientation
        q = [q.x, q.y, q.z, q.w]
        if self.bridge.set_body_attitude(q, self._now()):
            self._submit(self.shaper.attitude(stamp_to_ns(msg.header.stamp), q))

    def _on_joints(self, msg):
        try:
            ns, beta, _ = joint_state_to_arrays(msg)
        except Rejected as exc:
            self.get_logger().warn(f'joint_states rejected: {exc}', throttle_duration_sec=1.0)
            return
        self._submit(self.shaper.joints(ns, beta))

    def _on_trigger(self, fn, name, response):
        self.get_logger().info(f'{name} requested')
        try:
            ok, message = fn()
        except Exception as exc:  # noqa: BLE001 - a service must answer
            ok, message = False, f'internal error: {exc!r}'
        response.success, response.message = bool(ok), message
        # one call site per severity: rclpy refuses another severity at a call site it has
        # seen (ValueError), which a refused and then accepted service call would hit
        if ok:
            self.get_logger().info(f'{name}: {message}')
        else:
            self.get_logger().error(f'{name}: {message}')
        return response

    def _on_emergency(self, action, request, response):
        self.get_logger().error(f'emergency {action} requested (confirmed={request.data})')
        try:
            ok, message = self.bridge.emergency(action, bool(request.data))
        except Exception as exc:  # noqa: BLE001 - a service must answer
            ok, message = False, f'internal error: {exc!r}'
        response.success, response.message = bool(ok), message
        self.get_logger().error(f'emergency {action}: {message}')
        return response

    def _on_fault(self, subplane, fault):
        """Bridge I/O thread: a supervision fault was latched; report it at once."""
        self.get_logger().error(f'subplane {subplane}: ERROR {fault.kind}: {fault.text}')
        self._publish_diagnostics(rates=False)

    # ----------------------------------------------------------------- outputs
    def _publish_status(self):
        now = self._now()
        stamp = self.get_clock().now().to_msg()
        betas = []
        for i in (1, 2):
            st = self.bridge.status(i, now)
            m = BridgeStatus()
            m.header.stamp = stamp
            m.header.frame_id = f'subplane{i}'
            m.subplane = i
            m.link_up = st.link_up
            m.heartbeat_age = st.heartbeat_age if math.isfinite(st.heartbeat_age) else -1.0
            m.armed = st.armed
            m.mode = st.mode
            m.custom_mode = st.custom_mode & 0xFFFFFFFF
            m.system_status = st.system_status & 0xFF
            m.autopilot = st.autopilot
            m.profile = st.profile
            m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (
                float(v) for v in st.orientation)
            (m.angular_velocity.x, m.angular_velocity.y,
             m.angular_velocity.z) = (float(v) for v in st.angular_velocity)
            m.joint_angle_estimate = float(st.joint_angle_estimate)
            m.streaming = st.streaming
            m.safe_action_active = st.safe_action_active
            m.safe_reason = st.safe_reason
            m.commands_received = st.commands_received & 0xFFFFFFFF
            m.commands_rejected = st.commands_rejected & 0xFFFFFFFF
            m.setpoints_sent = st.setpoints_sent & 0xFFFFFFFF
            m.saturations = st.saturations & 0xFFFFFFFF
            m.last_statustext = st.last_statustext
            self.status_pubs[i].publish(m)
            if self._last_safe[i] != (st.safe_action_active, st.safe_reason):
                self._last_safe[i] = (st.safe_action_active, st.safe_reason)
                if st.safe_action_active:
                    self.get_logger().warn(
                        f'subplane {i}: safe action {self.cfg.subplanes[i - 1].safe_action}: '
                        f'{st.safe_reason}')
                else:
                    self.get_logger().info(f'subplane {i}: streaming setpoints')
            b = BatteryState()
            b.header.stamp = stamp
            b.header.frame_id = f'subplane{i}'
            b.voltage = float(st.voltage)
            b.current = -float(st.current) if math.isfinite(st.current) else math.nan
            b.percentage = float(st.remaining)
            b.charge = b.capacity = b.design_capacity = math.nan
            b.temperature = math.nan
            b.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
            b.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
            b.present = math.isfinite(st.voltage)
            self.battery_pubs[i].publish(b)
            betas.append(float(st.joint_angle_estimate))
        js = JointState()
        js.header.stamp = stamp
        js.name = list(JOINT_NAMES)
        js.position = betas
        self.joint_pub.publish(js)

    def _publish_diagnostics(self, rates=True):
        with self._diag_lock:
            self._publish_diagnostics_locked(rates)

    def _publish_diagnostics_locked(self, rates):
        now = self._now()
        dt = None if self._last_diag_t is None else now - self._last_diag_t
        if rates:
            self._last_diag_t = now
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for i in (1, 2):
            st = self.bridge.status(i, now)
            s = DiagnosticStatus()
            s.name = f'mavlink_bridge: subplane{i}'
            s.hardware_id = self.cfg.subplanes[i - 1].url
            level, text = 0, 'streaming' if st.streaming else 'idle'
            if st.fault:
                level, text = 2, st.fault
            elif not st.link_up:
                level, text = 2, 'link down'
            elif st.autopilot_ok is False:
                level, text = 2, f'HEARTBEAT.autopilot is not {st.autopilot}: no mode commands'
            elif st.safe_action_active and st.setpoints_sent:
                level, text = 1, 'safe action: ' + st.safe_reason
            if st.clock_problem:
                level = max(level, 1)
                text += '; ' + st.clock_problem
            if math.isfinite(st.joint_off_axis) and st.joint_off_axis > self.cfg.max_off_axis:
                level = max(level, 1)
                text += f'; joint estimate off-axis {math.degrees(st.joint_off_axis):.1f} deg'
            s.level = bytes([level])
            s.message = text
            values = {
                'heartbeat_age_s': f'{st.heartbeat_age:.3f}', 'armed': st.armed,
                'mode': st.mode, 'safe_action_active': st.safe_action_active,
                'safe_reason': st.safe_reason, 'drops': st.drops, 'rx_foreign': st.rx_foreign,
                'rx_bad': st.rx_bad, 'rx_errors': st.rx_errors,
                'commands_received': st.commands_received,
                'commands_rejected': st.commands_rejected,
                'commands_out_of_order': self.commands_out_of_order[i],
                'setpoints_sent': st.setpoints_sent, 'saturations': st.saturations,
                'link_down_events': st.link_down_events,
                'joint_angle_estimate': st.joint_angle_estimate,
                'joint_off_axis': st.joint_off_axis,
                'loop_errors': self.bridge.loop_errors,
                'fault': st.fault, 'duplicates': st.duplicates, 'reordered': st.reordered,
                'heading_offset_deg': f'{math.degrees(st.heading_offset):.2f}',
                'heading_known': st.heading_known, 'autopilot_ok': st.autopilot_ok,
                'rx_bad_signature': st.rx_bad_signature, 'clock_problem': st.clock_problem,
                'rate_feedback': i in self.shaper.subplanes,
                'rate_feedback_held': self.shaper.held_total,
                'rate_feedback_superseded': self.shaper.superseded,
            }
            values.update({f'param.{k}': v for k, v in st.params.items()})
            counts = {f'rx.{k}': v for k, v in st.rx_counts.items()}
            counts.update({f'tx.{k}': v for k, v in st.tx_counts.items()})
            for key, total in counts.items() if rates else ():
                prev = self._last_counts.get((i, key))
                if dt and prev is not None:
                    values[f'{key}.rate_hz'] = f'{(total - prev) / dt:.1f}'
                self._last_counts[(i, key)] = total
            s.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(values.items())]
            arr.status.append(s)
        self.diag_pub.publish(arr)

    def close(self):
        """Stop the bridge's I/O thread and close the links."""
        self.bridge.stop()


HELP = """usage: ros2 run paduav_control mavlink_bridge [--ros-args -p config_file:=PATH ...]

MAVLink 2 bridge: streams each subplane's SubplaneCommand to its PX4 or ArduPilot autopilot
(profiles actuator_controls, attitude_thrust, rates_thrust), publishes bridge_status, battery,
/diagnostics and the estimated joint states; services ~/arm, ~/disarm, ~/set_offboard act on
both subplanes together. Configuration: config/bridge.yaml (docs/mavlink_bridge.md)."""


def main(args=None):
    """Entry point: ``ros2 run paduav_control mavlink_bridge --ros-args --params-file ...``."""
    argv = sys.argv[1:] if args is None else list(args)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    if '-h' in argv or '--help' in argv:
        print(HELP)
        return 0
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError, e.g. a malformed --params-file
        print(f'mavlink_bridge: error: cannot start the node: {exc}', file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = MavlinkBridgeNode()
        executor = BridgeExecutor(node.service_group)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - start-up errors (bad config, busy port) exit 1
        print(f'mavlink_bridge: error: {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        code = 1
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
