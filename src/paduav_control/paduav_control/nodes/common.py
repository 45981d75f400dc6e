"""Shared glue of the PADUAV nodes: parameters, QoS, time stamps, message conversion, lockstep.

Nothing here is control algorithm: it converts ROS messages to the core dataclasses of
``paduav_control.core.types`` (and back), declares and validates parameters, pairs inputs that
carry the same stamp (the lockstep protocol, ``docs/node_stack.md``), applies the configured
subscription delays with :class:`paduav_control.core.delay.DelayLine`, counts rejected messages
and publishes ``/diagnostics``.

Conventions (``docs/conventions.md``): world ENU, body ``base_link`` FLU, quaternions
(x, y, z, w) body-to-world, SI units. ``nav_msgs/Odometry`` carries the twist in the child frame
(REP-105): linear velocity in ``base_link``; it is rotated to the world frame here.
"""

from dataclasses import dataclass, fields
import math
import sys
import time

import numpy as np

from paduav_control.core.delay import DelayLine
from paduav_control.core.params import Gains, params_from_tree
from paduav_control.core.so3 import quat_to_matrix, quat_to_matrix_flat
from paduav_control.core.types import AttitudeSetpoint, BodyState, FlatReference, SubplaneCommand

try:  # ROS pieces are imported lazily so the pure helpers stay testable without rclpy.
    from builtin_interfaces.msg import Time as TimeMsg
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock as ClockMsg
    HAVE_RCLPY = True
except ImportError:  # pragma: no cover - exercised only without a ROS environment
    HAVE_RCLPY = False
    Node = object

NS_PER_S = 1_000_000_000
JOINT_NAMES = ('beta1', 'beta2')
WORLD_FRAME = 'world'
BODY_FRAME = 'base_link'

# Default topic names (absolute, remappable with ``--ros-args -r /paduav/odom:=/x``).
TOPICS = {
    'clock': '/clock',
    'odom': '/paduav/odom',
    'joint_states': '/paduav/joint_states',
    'reference': '/paduav/reference',
    'reference_in': '/paduav/reference_in',
    'force_command': '/paduav/force_command',
    'attitude_setpoint': '/paduav/attitude_setpoint',
    'allocation': '/paduav/subplane{i}/allocation',
    'command': '/paduav/subplane{i}/command',
    'body_wrench': '/paduav/body_wrench',
    'ground_truth_odom': '/paduav/sim/ground_truth/odom',
    'ground_truth_joints': '/paduav/sim/ground_truth/joint_states',
    'diagnostics': '/diagnostics',
    'run_finished': '/paduav/sim/run_finished',
}

QOS_DEPTH = 10


# --------------------------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------------------------
def data_qos(depth=QOS_DEPTH):
    """QoS of every PADUAV data topic: RELIABLE, KEEP_LAST ``depth``, VOLATILE.

    Lockstep loses no sample (at most one message per topic is in flight per control period);
    a realtime consumer always sees the newest one.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)


def run_status_qos():
    """QoS of ``/paduav/sim/run_finished``: RELIABLE, TRANSIENT_LOCAL (latched), depth 1."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


# --------------------------------------------------------------------------------------------
# Time stamps: integer nanoseconds are the lockstep keys (exact, no float comparison).
# --------------------------------------------------------------------------------------------
def sec_to_ns(t):
    """Seconds (float) to integer nanoseconds, rounded to the nearest."""
    return int(round(float(t) * NS_PER_S))


def ns_to_sec(ns):
    """Integer nanoseconds to float seconds."""
    return ns / NS_PER_S


def stamp_to_ns(stamp):
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns):
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    msg = TimeMsg()
    msg.sec = int(ns // NS_PER_S)
    msg.nanosec = int(ns % NS_PER_S)
    return msg


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------
class Rejected(ValueError):
    """An input message is malformed: ``kind`` is 'nonfinite', 'size', 'name', or 'value'."""

    def __init__(self, kind, detail):
        super().__init__(f'{kind}: {detail}')
        self.kind = kind
        self.detail = detail


def _finite_list(values, n, what):
    """``values`` (a list or tuple of numbers) as a list of ``n`` finite floats.

    The checks of :func:`finite_vector` in plain Python (a NumPy call on 3-4 floats costs more
    than the check): raises :class:`Rejected` on a wrong size or a NaN/Inf, and returns None
    when ``values`` is not a flat list or tuple of numbers, for the NumPy path to decide.
    """
    if not isinstance(values, (list, tuple)):
        return None
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        return None
    if len(out) != n:
        raise Rejected('size', f'{what}: expected {n} values, got {len(out)}')
    # NaN and +-Inf propagate into the sum; a finite sum proves every value finite (a sum that
    # overflows is rechecked value by value, so large finite values pass as with NumPy).
    total = sum(out)
    if total - total != 0.0 and not all(map(math.isfinite, out)):
        raise Rejected('nonfinite', f'{what}: NaN or Inf in {out}')
    return out


def finite_vector(values, n, what):
    """Return ``values`` as a float (n,) array or raise :class:`Rejected`."""
    out = _finite_list(values, n, what)
    if out is not None:
        return np.array(out)
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise Rejected('value', f'{what}: not numeric ({exc})') from exc
    if arr.shape != (n,):
        raise Rejected('size', f'{what}: expected {n} values, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise Rejected('nonfinite', f'{what}: NaN or Inf in {arr.tolist()}')
    return arr


def finite_scalar(value, what):
    """Return ``value`` as a finite float or raise :class:`Rejected`."""
    out = _finite_list([value], 1, what)
    return out[0] if out is not None else float(finite_vector([value], 1, what)[0])


def unit_quaternion(values, what='orientation'):
    """Validate and normalise a quaternion (x, y, z, w); reject norms far from 1."""
    q = finite_vector(values, 4, what)
    norm = math.sqrt(q.dot(q))  # np.linalg.norm's own computation, without its overhead
    if not 0.9 < norm < 1.1:
        raise Rejected('value', f'{what}: quaternion norm {norm:.3g} is not 1')
    return q / norm


def clip_symmetric(x, limit):
    """Clip ``x`` to ``[-limit, limit]`` (an actuator limit); returns (value, clipped)."""
    if x > limit:
        return limit, True
    if x < -limit:
        return -limit, True
    return x, False


# --------------------------------------------------------------------------------------------
# Message <-> core dataclass conversion
# --------------------------------------------------------------------------------------------
def _xyz(vec):
    return [vec.x, vec.y, vec.z]


def _set_xyz(vec, values):
    x, y, z = values
    vec.x, vec.y, vec.z = float(x), float(y), float(z)


def _quat(msg):
    return [msg.x, msg.y, msg.z, msg.w]


def _set_quat(msg, q):
    x, y, z, w = q
    msg.x, msg.y, msg.z, msg.w = float(x), float(y), float(z), float(w)


def odom_to_state(msg):
    """``nav_msgs/Odometry`` -> (stamp ns, :class:`BodyState` with p, v (world), q, omega).

    The twist is in ``child_frame_id`` (body FLU, REP-105); the linear part is rotated to the
    world frame. Raises :class:`Rejected` on NaN/Inf or a non-unit quaternion.
    """
    ns = stamp_to_ns(msg.header.stamp)
    pose, twist = msg.pose.pose, msg.twist.twist
    p = finite_vector(_xyz(pose.position), 3, 'odom.pose.position')
    q = unit_quaternion(_quat(pose.orientation), 'odom.pose.orientation')
    v_body = finite_vector(_xyz(twist.linear), 3, 'odom.twist.linear')
    omega = finite_vector(_xyz(twist.angular), 3, 'odom.twist.angular')
    # the same NumPy product as always (BLAS rounding), on the rotation of the core's helper
    v = np.array(quat_to_matrix_flat(tuple(q.tolist()))).reshape(3, 3) @ v_body
    return ns, BodyState(p=p, v=v, q=q, omega=omega, t=ns_to_sec(ns))


def state_to_odom(state, ns, msg_type, frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME):
    """:class:`BodyState` -> ``nav_msgs/Odometry`` (twist in the body frame, REP-105)."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    q = np.asarray(state.q, dtype=float)
    _set_xyz(msg.pose.pose.position, state.p)
    _set_quat(msg.pose.pose.orientation, q)
    _set_xyz(msg.twist.twist.linear, quat_to_matrix(q).T @ np.asarray(state.v, dtype=float))
    _set_xyz(msg.twist.twist.angular, state.omega)
    return msg


def joint_state_to_arrays(msg, names=JOINT_NAMES):
    """``sensor_msgs/JointState`` -> (stamp ns, beta (2,), beta_dot (2,)).

    With names, each joint is found by name (any order, extra joints ignored); without names the
    message must hold exactly two positions and two velocities in the order beta1, beta2.
    """
    ns = stamp_to_ns(msg.header.stamp)
    pos = list(msg.position)
    vel = list(msg.velocity)
    if msg.name:
        if len(pos) != len(msg.name) or len(vel) != len(msg.name):
            raise Rejected('size', f'joint_states: {len(msg.name)} names, {len(pos)} positions, '
                                   f'{len(vel)} velocities')
        try:
            idx = [list(msg.name).index(n) for n in names]
        except ValueError:
            raise Rejected('name', f'joint_states: names {list(msg.name)} lack {list(names)}')
        pos = [pos[i] for i in idx]
        vel = [vel[i] for i in idx]
    beta = finite_vector(pos, len(names), 'joint_states.position')
    beta_dot = finite_vector(vel, len(names), 'joint_states.velocity')
    return ns, beta, beta_dot


def arrays_to_joint_state(ns, beta, beta_dot, msg_type, effort=None, names=JOINT_NAMES):
    """(beta, beta_dot) -> ``sensor_msgs/JointState`` named ``beta1``, ``beta2``."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = BODY_FRAME
    msg.name = list(names)
    msg.position = [float(b) for b in beta]
    msg.velocity = [float(b) for b in beta_dot]
    if effort is not None:
        msg.effort = [float(e) for e in effort]
    return msg


def reference_to_msg(ref, ns, msg_type):
    """:class:`FlatReference` -> ``paduav_msgs/FlatReference``."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = WORLD_FRAME
    _set_xyz(msg.position, ref.p)
    _set_xyz(msg.velocity, ref.v)
    _set_xyz(msg.acceleration, ref.a)
    _set_xyz(msg.jerk, ref.j)
    msg.has_jerk = True
    msg.pitch = float(ref.theta)
    msg.pitch_rate = float(ref.theta_dot)
    msg.pitch_accel = float(ref.theta_ddot)
    msg.yaw = float(ref.psi)
    msg.yaw_rate = float(ref.psi_dot)
    msg.yaw_accel = float(ref.psi_ddot)
    return msg


def msg_to_reference(msg):
    """``paduav_msgs/FlatReference`` -> (stamp ns, :class:`FlatReference`); jerk 0 if absent."""
    ns = stamp_to_ns(msg.header.stamp)
    scal = finite_vector([msg.pitch, msg.pitch_rate, msg.pitch_accel,
                          msg.yaw, msg.yaw_rate, msg.yaw_accel], 6, 'reference.pitch/yaw')
    ref = FlatReference(
        p=finite_vector(_xyz(msg.position), 3, 'reference.position'),
        v=finite_vector(_xyz(msg.velocity), 3, 'reference.velocity'),
        a=finite_vector(_xyz(msg.acceleration), 3, 'reference.acceleration'),
        j=(finite_vector(_xyz(msg.jerk), 3, 'reference.jerk') if msg.has_jerk
           else np.zeros(3)),
        theta=scal[0], theta_dot=scal[1], theta_ddot=scal[2],
        psi=scal[3], psi_dot=scal[4], psi_ddot=scal[5], t=ns_to_sec(ns))
    return ns, ref


def setpoint_to_msg(sp, ns, msg_type):
    """:class:`AttitudeSetpoint` -> ``paduav_msgs/AttitudeSetpoint``."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = WORLD_FRAME
    _set_quat(msg.orientation, sp.q_d)
    _set_xyz(msg.angular_velocity, sp.omega_d)
    _set_xyz(msg.angular_acceleration, sp.omega_dot_d)
    msg.force_x = float(sp.force_body[0])
    msg.force_z = float(sp.force_body[2])
    return msg


def msg_to_setpoint(msg):
    """``paduav_msgs/AttitudeSetpoint`` -> (stamp ns, :class:`AttitudeSetpoint`)."""
    ns = stamp_to_ns(msg.header.stamp)
    force = finite_vector([msg.force_x, 0.0, msg.force_z], 3, 'attitude_setpoint.force')
    sp = AttitudeSetpoint(
        q_d=unit_quaternion(_quat(msg.orientation), 'attitude_setpoint.orientation'),
        omega_d=finite_vector(_xyz(msg.angular_velocity), 3, 'attitude_setpoint.angular_velocity'),
        omega_dot_d=finite_vector(_xyz(msg.angular_acceleration), 3,
                                  'attitude_setpoint.angular_acceleration'),
        force_body=force, t=ns_to_sec(ns))
    return ns, sp


def command_to_msg(cmd, ns, msg_type):
    """:class:`SubplaneCommand` -> ``paduav_msgs/SubplaneCommand`` (frame ``subplane<i>``)."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = f'subplane{int(cmd.subplane)}'
    msg.subplane = int(cmd.subplane)
    msg.thrust = float(cmd.thrust)
    _set_xyz(msg.torque, cmd.torque)
    msg.joint_angle_desired = float(cmd.beta_d)
    msg.joint_rate_desired = float(cmd.beta_dot_d)
    _set_quat(msg.orientation_desired, cmd.q_d)
    _set_xyz(msg.angular_velocity_desired, cmd.omega_d)
    msg.saturated = bool(cmd.saturated)
    return msg


def msg_to_command(msg, subplane=None):
    """``paduav_msgs/SubplaneCommand`` -> (stamp ns, :class:`SubplaneCommand`).

    ``subplane`` (1 or 2), when given, must match the message's field.
    """
    ns = stamp_to_ns(msg.header.stamp)
    if subplane is not None and int(msg.subplane) != int(subplane):
        raise Rejected('value', f'command.subplane is {msg.subplane}, expected {subplane}')
    thrust = finite_scalar(msg.thrust, 'command.thrust')
    if thrust < 0.0:
        raise Rejected('value', f'command.thrust {thrust} < 0')
    beta = finite_vector([msg.joint_angle_desired, msg.joint_rate_desired], 2,
                         'command.joint_desired')
    q = _quat(msg.orientation_desired)
    if not (all(map(math.isfinite, q)) and math.sqrt(np.dot(q, q)) > 0.5):
        q = [0.0, 0.0, 0.0, 1.0]  # informative field only: never used to actuate
    omega_d = _xyz(msg.angular_velocity_desired)
    if not all(map(math.isfinite, omega_d)):
        omega_d = np.nan_to_num(np.array(omega_d, dtype=float))
    cmd = SubplaneCommand(
        subplane=int(msg.subplane), thrust=thrust,
        torque=finite_vector(_xyz(msg.torque), 3, 'command.torque'),
        beta_d=beta[0], beta_dot_d=beta[1], q_d=np.array(q, dtype=float),
        omega_d=np.array(omega_d, dtype=float), saturated=bool(msg.saturated),
        t=ns_to_sec(ns))
    return ns, cmd


def wrench_to_msg(force, torque, ns, frame_id, msg_type):
    """(force (3,), torque (3,)) -> ``geometry_msgs/WrenchStamped``."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    _set_xyz(msg.wrench.force, force)
    _set_xyz(msg.wrench.torque, torque)
    return msg


def msg_to_wrench(msg):
    """``geometry_msgs/WrenchStamped`` -> (stamp ns, force (3,), torque (3,))."""
    ns = stamp_to_ns(msg.header.stamp)
    force = finite_vector(_xyz(msg.wrench.force), 3, 'wrench.force')
    torque = finite_vector(_xyz(msg.wrench.torque), 3, 'wrench.torque')
    return ns, force, torque


# --------------------------------------------------------------------------------------------
# Lockstep pairing and delays
# --------------------------------------------------------------------------------------------
class StampSynchronizer:
    """Fire ``callback(ns, values)`` once every named input has a sample with stamp ``ns``.

    Stamps at or before the last fired one are refused (``add`` returns False: a late or
    duplicate sample); a repeated sample of the last fired stamp calls ``on_repeat(ns)``
    instead (the node re-sends the outputs it computed for it: a plant retrying a step gets the
    same answer, nothing is computed twice). At most ``max_pending`` incomplete stamps are kept
    (oldest dropped, counted in ``dropped``).
    """

    def __init__(self, names, callback, max_pending=50, on_repeat=None):
        self.names = tuple(names)
        self._callback = callback
        self._on_repeat = on_repeat
        self._max_pending = int(max_pending)
        self._pending = {}
        self.last_fired = None
        self.dropped = 0

    def add(self, name, ns, value):
        """Offer one input sample; returns False when it is late or a duplicate."""
        if name not in self.names:
            raise KeyError(name)
        if self.last_fired is not None and ns <= self.last_fired:
            if ns == self.last_fired and self._on_repeat is not None:
                self._on_repeat(ns)
                return True
            return False
        slot = self._pending.setdefault(ns, {})
        slot[name] = value
        if len(slot) == len(self.names):
            for key in [k for k in self._pending if k <= ns]:
                del self._pending[key]
            self.last_fired = ns
            self._callback(ns, slot)
        elif len(self._pending) > self._max_pending:
            del self._pending[min(self._pending)]
            self.dropped += 1
        return True

    @property
    def pending(self):
        """Number of incomplete stamps waiting for an input."""
        return len(self._pending)


class DelayedSignal:
    """A :class:`DelayLine` on integer-nanosecond stamps that holds its oldest sample.

    Until the line releases its first sample, the OLDEST sample received is returned (the
    vehicle was at that state before the run started), so a delayed input never blocks the
    first steps. The lockstep plant sends a priming sample stamped -100 s before t_0, as the
    headless runner primes its delay lines; a priming sample that arrives after the t_0 sample
    (a subscriber matched in between) still becomes the held one.
    """

    def __init__(self, delay):
        self.line = DelayLine(delay)
        self._first = None
        self._released = False

    @property
    def delay(self):
        """Delay [s]."""
        return self.line.delay

    def push(self, ns, value):
        """Add a sample stamped ``ns``; returns False when older than the newest one."""
        if self._first is None or (ns < self._first[0] and not self._released):
            self._first = (ns, value)
        return self.line.push(ns_to_sec(ns), value)

    def get(self, ns):
        """Return ``(stamp s, value)`` seen at time ``ns``, or None before any sample."""
        out = self.line.get(ns_to_sec(ns))
        if out is None:
            if self._first is not None:
                return ns_to_sec(self._first[0]), self._first[1]
            return None
        self._released = True
        return out


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParamSpec:
    """A typed node parameter with its documentation and validation rule.

    Parameters
    ----------
    name : str
        Parameter name (dotted for YAML sections, e.g. ``gains.k_p``).
    default : bool, int, float, str or list of float
        Default value; its Python type fixes the ROS parameter type (write 4.0, not 4).
    description : str
        What the parameter does.
    unit : str
        SI unit ('' for none), appended to the description.
    low, high : float, optional
        Inclusive bounds (every element of a list); ``low_open`` makes ``low`` exclusive.
    choices : tuple of str
        Allowed values of a string parameter.
    length : int, optional
        Required length of a list parameter.
    read_only : bool
        Settable only at start-up (parameter file or ``-p``).
    """

    name: str
    default: object
    description: str
    unit: str = ''
    low: float = None
    high: float = None
    low_open: bool = False
    choices: tuple = ()
    length: int = None
    read_only: bool = False

    def descriptor(self):
        """``rcl_interfaces/ParameterDescriptor`` with unit, range and constraints."""
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        constraints = []
        if self.low is not None:
            constraints.append(f'{">" if self.low_open else ">="} {self.low}')
        if self.high is not None:
            constraints.append(f'<= {self.high}')
        if self.choices:
            constraints.append('one of ' + ', '.join(self.choices))
        if self.length is not None:
            constraints.append(f'{self.length} values')
        desc.additional_constraints = '; '.join(constraints)
        both = self.low is not None and self.high is not None and not self.low_open
        if both and isinstance(self.default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]
        elif both and isinstance(self.default, int) and not isinstance(self.default, bool):
            desc.integer_range = [IntegerRange(
                from_value=int(self.low), to_value=int(self.high), step=0)]
        return desc

    def check(self, value):
        """Return None when ``value`` is valid, else a message naming the parameter."""
        if isinstance(self.default, str):
            if not isinstance(value, str):
                return f'{self.name}: expected a string, got {value!r}'
            if self.choices and value not in self.choices:
                return f'{self.name}: {value!r} is not one of {", ".join(self.choices)}'
            return None
        if isinstance(self.default, bool):
            return None if isinstance(value, bool) else f'{self.name}: expected true or false'
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        if isinstance(self.default, list):
            if self.length is not None and len(values) != self.length:
                return f'{self.name}: expected {self.length} values, got {len(values)}'
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return f'{self.name}: expected a number, got {v!r}'
            if not math.isfinite(v):
                return f'{self.name}: must be finite, got {v!r}'
            if self.low is not None and (v <= self.low if self.low_open else v < self.low):
                op = '>' if self.low_open else '>='
                return f'{self.name}: must be {op} {self.low}, got {v!r}'
            if self.high is not None and v > self.high:
                return f'{self.name}: must be <= {self.high}, got {v!r}'
        return None


def validate_values(specs, items):
    """Check ``(name, value)`` pairs against ``specs``; return the first error or None."""
    by_name = {s.name: s for s in specs}
    for name, value in items:
        spec = by_name.get(name)
        if spec is not None:
            err = spec.check(value)
            if err:
                return err
    return None


def tree_from_values(values):
    """Nest a flat ``{'a.b': v}`` dict into ``{'a': {'b': v}}``."""
    tree = {}
    for name, value in values.items():
        parts = name.split('.')
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, (list, tuple, np.ndarray)) else value
    return tree


def vehicle_specs():
    """Parameters ``vehicle.*`` (paper Table 1), defaults from ``core.params.VehicleParams``."""
    return [
        ParamSpec('vehicle.mass_subplane', 1.251, 'mass of each sub-quadrotor m_i', 'kg',
                  0.0, 100.0, low_open=True),
        ParamSpec('vehicle.mass_body', 1.251, 'mass of the central body m_b', 'kg',
                  0.0, 100.0, low_open=True),
        ParamSpec('vehicle.inertia_subplane', [0.0167, 0.021, 0.0167],
                  'diagonal inertia J_i of each sub-quadrotor', 'kg m^2', 0.0, 10.0,
                  low_open=True, length=3),
        ParamSpec('vehicle.inertia_body', [0.019, 0.021, 0.039],
                  'diagonal inertia J_b of the central body', 'kg m^2', 0.0, 10.0,
                  low_open=True, length=3),
        ParamSpec('vehicle.arm_length', 0.4, 'distance p_ix of each quadrotor centre to the '
                  'body centre', 'm', 0.0, 10.0, low_open=True),
        ParamSpec('vehicle.thrust_max', 40.0, 'maximum thrust T_max per quadrotor', 'N',
                  0.0, 1000.0, low_open=True),
        ParamSpec('vehicle.torque_max', [2.0, 2.0, 0.5], 'torque limit per subplane axis',
                  'N m', 0.0, 100.0, low_open=True, length=3),
        ParamSpec('vehicle.gravity', 9.81, 'gravitational acceleration', 'm/s^2',
                  0.0, 100.0, low_open=True),
    ]


GAIN_DOCS = {
    'k_p': ('position gain (scaled by m_L, eq. 55)', '1/s^2'),
    'k_v': ('velocity gain (eq. 55)', '1/s'),
    'k_xi': ('attitude gain (scaled by M_res, eq. 55)', '1/s^2'),
    'k_omega': ('angular-rate gain (eq. 55)', '1/s'),
    'k_p_beta': ('joint angle gain (eq. 64)', 'N m/rad'),
    'k_d_beta': ('joint rate gain (eq. 64)', 'N m s/rad'),
    'hysteresis_delta': ('hysteresis width delta of the hybrid jump set (eqs. 27-28)', 'rad'),
    'force_eps': ('allocation projection / zero-force threshold', 'N'),
    'omega_filter_tau': ('low-pass time constant of the filtered omega_d', 's'),
    'omega_dot_filter_tau': ('low-pass time constant of the filtered omega_dot_d', 's'),
    'omega_d_max': ('norm clip of the feed-forward omega_d', 'rad/s'),
    'omega_dot_d_max': ('norm clip of the feed-forward omega_dot_d', 'rad/s^2'),
    'beta_dot_filter_tau': ('low-pass time constant of the filtered beta_dot_d', 's'),
    'thrust_reg_weight': ('Tikhonov weight of the min-dbeta thrust split', ''),
}


def gain_specs(names=None):
    """Parameters ``gains.*`` (paper Table 2 and the core's additions); ``names`` selects some.

    Generated from the fields of :class:`paduav_control.core.params.Gains`, so a gain added to
    the core is a parameter of the nodes with the same default; every gain must be > 0.
    """
    specs = []
    for f in fields(Gains):
        if names is not None and f.name not in names:
            continue
        doc, unit = GAIN_DOCS.get(f.name, ('control-core gain (config/paduav.yaml)', ''))
        high = math.pi if f.name == 'hysteresis_delta' else None
        specs.append(ParamSpec(f'gains.{f.name}', float(getattr(Gains(), f.name)), doc, unit,
                               0.0, high, low_open=True))
    return specs


def delay_spec(key, default, what, read_only=True):
    """A subscription delay parameter ``delays.<key>`` [s] (same key as the headless runner)."""
    return ParamSpec(f'delays.{key}', default, f'transport delay applied to {what}', 's',
                     0.0, 10.0, read_only=read_only)


def common_specs():
    """Parameters every PADUAV node declares."""
    return [
        ParamSpec('nodes.diagnostics_period', 1.0, 'period of the /diagnostics status (wall '
                  'clock)', 's', 0.0, 60.0, low_open=True, read_only=True),
        ParamSpec('nodes.stale_timeout', 2.0, 'an input silent for this long (wall clock) is '
                  'reported stale', 's', 0.0, 3600.0, low_open=True),
        ParamSpec('nodes.qos_depth', 10, 'history depth of every data topic', '', 1, 1000,
                  read_only=True),
    ]


# --------------------------------------------------------------------------------------------
# Node base class
# --------------------------------------------------------------------------------------------
def steady_clock():
    """A wall-clock (steady) clock for watchdogs that must run while sim time is frozen."""
    return Clock(clock_type=ClockType.STEADY_TIME)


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
        self._reconfigure = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        for spec in self._specs:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        self._reconfigure = False  # the declarations above are the initial configuration
        self.counters = {}
        self._inputs = {}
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

    def _on_run_finished(self, msg):
        if self.run_finished_at is None:
            self.run_finished_at = stamp_to_ns(msg.clock) / NS_PER_S
            self.get_logger().info(f'the plant finished its run at t = '
                                   f'{self.run_finished_at:.3f} s: inputs are no longer '
                                   'watched for staleness')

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
        """:class:`PaduavParams` built from this node's ``vehicle.*`` and ``gains.*``."""
        return params_from_tree(tree_from_values(
            {**self.values('vehicle.'), **self.values('gains.')}))

    def core_chain(self, allocation='singularity_free', thrust_method='min_dbeta'):
        """The core's :class:`PaduavController` built from this node's parameters.

        Each node uses only its own stage of it (``position``, ``allocator``, ``attitude``,
        ``thrust``, ``joint``, ``torque_max``), so the stages are constructed exactly as the
        headless runner constructs them.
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
        """Register an input whose silence (wall clock) is reported as stale."""
        self._inputs[name] = {'last': None, 'stale': False, 'timeout': stale_timeout}
        self.counters.setdefault(f'{name}.received', 0)
        self.counters.setdefault(f'{name}.rejected', 0)

    def seen(self, name):
        """Record that input ``name`` delivered a valid message."""
        self.count(f'{name}.received')
        info = self._inputs.get(name)
        if info is not None:
            if info['stale']:
                self.get_logger().info(f'input {name} is alive again')
            info['last'] = time.monotonic()
            info['stale'] = False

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
        otherwise the input is marked alive (:meth:`seen`, unless ``mark_seen`` is False) and
        the converted value is returned.
        """
        try:
            value = convert(msg, *args)
        except Rejected as exc:
            self.reject(name, exc)
            return None
        if mark_seen:
            self.seen(name)
        return value

    def offer(self, sync, key, ns, value, name=None):
        """Hand ``value`` stamped ``ns`` to ``sync`` (a :class:`StampSynchronizer`) as ``key``.

        An input the synchroniser refuses (older than the pending stamps) is counted as
        ``<name>.late`` (``name`` defaults to ``key``).
        """
        if not sync.add(key, ns, value):
            self.count(f'{name or key}.late')

    def set_status(self, level, message):
        """Set the node's diagnostic level (0 OK, 1 WARN, 2 ERROR) and message."""
        self._status_level = int(level)
        self._status_message = str(message)

    def check_stale(self):
        """Mark inputs silent for longer than their timeout; returns their names.

        An input that never delivered anything yet is only "waiting" (see
        :meth:`waiting_inputs`), not stale: start-up order is not a fault.
        """
        if self.run_finished_at is not None:
            return []
        now = time.monotonic()
        default = self.p('nodes.stale_timeout')
        stale = []
        for name, info in self._inputs.items():
            if info['last'] is None:
                continue
            timeout = info['timeout'] or default
            if now - info['last'] > timeout:
                if not info['stale']:
                    info['stale'] = True
                    self.count(f'{name}.stale_events')
                    self.count('stale_events')
                    self.get_logger().warn(f'input {name} is stale: nothing for '
                                           f'{now - info["last"]:.1f} s (wall clock)')
                stale.append(name)
        return stale

    def waiting_inputs(self):
        """Inputs that have not delivered a valid message yet."""
        return [name for name, info in self._inputs.items() if info['last'] is None]

    def publish_diagnostics(self):
        """Publish one ``diagnostic_msgs/DiagnosticArray`` with level, message and counters."""
        stale = self.check_stale()
        level, message = self._status_level, self._status_message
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
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.counters.items())]
        msg.status = [status]
        self._diag_pub.publish(msg)


# --------------------------------------------------------------------------------------------
# main() helpers
# --------------------------------------------------------------------------------------------
def make_executor(kind='single'):
    """An executor by name: 'single' (SingleThreadedExecutor) or 'events' (EventsExecutor)."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ValueError(f'--executor: unknown executor {kind!r} (single or events)')


def split_executor_arg(argv):
    """Remove ``--executor KIND`` from ``argv``; returns (kind, remaining argv)."""
    argv = list(argv)
    kind = 'single'
    for i, arg in enumerate(argv):
        if arg == '--executor' and i + 1 < len(argv):
            kind = argv[i + 1]
            del argv[i:i + 2]
            break
        if arg.startswith('--executor='):
            kind = arg.split('=', 1)[1]
            del argv[i]
            break
    return kind, argv


def wants_help(argv):
    """True when ``-h`` or ``--help`` is among the non-ROS arguments of ``argv``."""
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return '-h' in argv or '--help' in argv


def spin_nodes(factories, args=None, until_finished=False, help_text=None):
    """Create nodes with ``factories`` in one process and one executor; spin; shut down.

    Parameters
    ----------
    factories : list of callables
        Each returns a node once ``rclpy.init`` has run.
    args : list of str, optional
        Command line (``sys.argv`` when None); ``--executor {single,events}`` is honoured.
    until_finished : bool
        Return as soon as any node sets ``finished`` (the plant at the end of a run) and every
        node with ``drains_after_run`` (the recorder) has finished too.

    Returns
    -------
    int
        Exit code: the first non-zero ``exit_code`` of a node, 1 on an exception, else 0.
    help_text : str, optional
        Printed (and 0 returned, no node started) on ``-h`` / ``--help``.
    """
    argv = sys.argv if args is None else list(args)
    if wants_help(argv[1:]):
        print(help_text or 'PADUAV node: see docs/node_stack.md')
        print('options: --executor {single,events}; ROS arguments after --ros-args '
              '(--params-file config/paduav.yaml, -p name:=value, -r from:=to)')
        return 0
    kind, argv = split_executor_arg(argv)
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError, e.g. a malformed --params-file
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        print(f'error: cannot start the node: {reason}', file=sys.stderr)
        return 2
    nodes = []
    code = 0
    try:
        executor = make_executor(kind)
        nodes = [factory() for factory in factories]
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
            done = [getattr(n, 'finished', False) for n in nodes]
            if any(done):
                # a node that drains after the run (the recorder) is waited for
                draining = any(getattr(n, 'drains_after_run', False) and not d
                               for n, d in zip(nodes, done))
                if (until_finished and not draining) or all(done):
                    break
        codes = [getattr(n, 'exit_code', 0) for n in nodes]
        code = next((c for c in codes if c), 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - report any start-up failure with its message
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            close = getattr(node, 'close', None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # noqa: BLE001
                    print(f'error closing {node.get_name()}: {exc}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def run_single(node_cls, args=None, **kwargs):
    """``main`` body of a one-node executable; returns its exit code."""
    module = sys.modules.get(node_cls.__module__)
    return spin_nodes([lambda: node_cls(**kwargs)], args=args,
                      help_text=getattr(module, '__doc__', None))
