"""ROS messages <-> the core dataclasses of ``paduav_control.core.types``.

Conventions (``docs/conventions.md``): world ENU, body ``base_link`` FLU, quaternions
(x, y, z, w) body-to-world, SI units. ``nav_msgs/Odometry`` carries the twist in the child frame
(REP-105): linear velocity in ``base_link``; it is rotated to the world frame here. Every
``msg_to_*`` / ``*_to_state`` conversion raises :class:`paduav_control.nodes.validation.Rejected`
on a malformed message.
"""

import math

import numpy as np

from paduav_control.core.so3 import quat_to_matrix, quat_to_matrix_flat
from paduav_control.core.types import (
    AllocationStatus,
    AttitudeSetpoint,
    BodyState,
    FlatReference,
    SubplaneCommand,
)
from paduav_control.nodes.timing import ns_to_sec, ns_to_stamp, stamp_to_ns
from paduav_control.nodes.validation import finite_scalar, finite_vector, Rejected, unit_quaternion

JOINT_NAMES = ('beta1', 'beta2')
WORLD_FRAME = 'world'
BODY_FRAME = 'base_link'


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


def _stamped(msg_type, ns, frame_id):
    """A new ``msg_type`` message whose header is stamped ``ns`` in ``frame_id``."""
    msg = msg_type()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = frame_id
    return msg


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
    msg = _stamped(msg_type, ns, frame_id)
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
    msg = _stamped(msg_type, ns, BODY_FRAME)
    msg.name = list(names)
    msg.position = [float(b) for b in beta]
    msg.velocity = [float(b) for b in beta_dot]
    if effort is not None:
        msg.effort = [float(e) for e in effort]
    return msg


def reference_to_msg(ref, ns, msg_type):
    """:class:`FlatReference` -> ``paduav_msgs/FlatReference``."""
    msg = _stamped(msg_type, ns, WORLD_FRAME)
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
    msg = _stamped(msg_type, ns, WORLD_FRAME)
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
    msg = _stamped(msg_type, ns, f'subplane{int(cmd.subplane)}')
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


def status_to_msg(status, ns, msg_type):
    """:class:`AllocationStatus` -> ``paduav_msgs/AllocationStatus`` (frame ``base_link``)."""
    msg = _stamped(msg_type, ns, BODY_FRAME)
    msg.thrust_saturated = bool(status.thrust_saturated)
    msg.attitude_error = float(status.attitude_error)
    msg.force_scale = float(status.force_scale)
    return msg


def msg_to_status(msg):
    """``paduav_msgs/AllocationStatus`` -> (stamp ns, :class:`AllocationStatus`).

    Raises :class:`Rejected` on a non-finite value, an attitude error outside [0, pi] or a
    force scale outside [0, 1].
    """
    ns = stamp_to_ns(msg.header.stamp)
    error = finite_scalar(msg.attitude_error, 'allocation_status.attitude_error')
    scale = finite_scalar(msg.force_scale, 'allocation_status.force_scale')
    if not 0.0 <= error <= math.pi:
        raise Rejected('value', f'allocation_status.attitude_error {error} outside [0, pi]')
    if not 0.0 <= scale <= 1.0:
        raise Rejected('value', f'allocation_status.force_scale {scale} outside [0, 1]')
    return ns, AllocationStatus(thrust_saturated=bool(msg.thrust_saturated),
                                attitude_error=error, force_scale=scale, t=ns_to_sec(ns))


def wrench_to_msg(force, torque, ns, frame_id, msg_type):
    """(force (3,), torque (3,)) -> ``geometry_msgs/WrenchStamped``."""
    msg = _stamped(msg_type, ns, frame_id)
    _set_xyz(msg.wrench.force, force)
    _set_xyz(msg.wrench.torque, torque)
    return msg


def msg_to_wrench(msg):
    """``geometry_msgs/WrenchStamped`` -> (stamp ns, force (3,), torque (3,))."""
    ns = stamp_to_ns(msg.header.stamp)
    force = finite_vector(_xyz(msg.wrench.force), 3, 'wrench.force')
    torque = finite_vector(_xyz(msg.wrench.torque), 3, 'wrench.torque')
    return ns, force, torque

