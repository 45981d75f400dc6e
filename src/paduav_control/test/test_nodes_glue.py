"""Unit tests of the node glue modules: no ROS graph needed.

Lockstep pairing, delays against the headless runner's delay lines, parameter validation
messages, and message conversion (frames, NaN and size rejection).
"""

import math

import numpy as np
import pytest

from paduav_control.nodes import base_node, conversions, executors, parameters, timing, validation  # noqa: I100

if not base_node.HAVE_RCLPY:  # the official test path (scripts/test) always has rclpy
    raise ImportError('rclpy is not importable: source install/setup.bash (scripts/test does)')

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from paduav_control.core import so3  # noqa: E402
from paduav_control.core.types import BodyState  # noqa: E402


# ----------------------------------------------------------------------------- lockstep
def test_synchronizer_fires_once_per_stamp_when_all_inputs_arrived():
    fired = []
    sync = timing.StampSynchronizer(('a', 'b'), lambda ns, v: fired.append((ns, dict(v))))
    assert sync.add('a', 10, 1) and not fired
    assert sync.add('b', 20, 2) and not fired      # another stamp: still waiting
    assert sync.add('b', 10, 3)
    assert fired == [(10, {'a': 1, 'b': 3})]
    assert sync.pending == 1                      # stamp 20 still open
    assert not sync.add('a', 10, 4)               # duplicate of a fired stamp: refused
    assert not sync.add('a', 5, 4)                # older: refused
    sync.add('a', 20, 5)
    assert fired[-1] == (20, {'b': 2, 'a': 5})
    with pytest.raises(KeyError):
        sync.add('c', 30, 0)


def test_synchronizer_drops_oldest_incomplete_stamps():
    sync = timing.StampSynchronizer(('a', 'b'), lambda ns, v: None, max_pending=3)
    for ns in range(10):
        sync.add('a', ns, ns)
    assert sync.pending <= 4 and sync.dropped >= 6


def test_delayed_signal_has_nothing_until_a_sample_is_old_enough():
    sig = timing.DelayedSignal(0.01)
    assert sig.get(0) is None
    sig.push(0, 'first')
    sig.push(5_000_000, 'second')
    assert sig.get(5_000_000) is None              # no sample 10 ms old: not computable yet
    sig.push(10_000_000, 'third')
    assert sig.get(10_000_000)[1] == 'first'
    assert sig.get(15_000_000)[1] == 'second'


def test_synchronizer_keeps_a_stamp_its_callback_was_not_ready_for():
    ready, fired = [False], []

    def fire(ns, values):
        if not ready[0]:
            return False
        fired.append((ns, dict(values)))
        return None

    sync = timing.StampSynchronizer(('a', 'b'), fire)
    sync.add('a', 10, 1)
    assert sync.add('b', 10, 2) and fired == [] and sync.not_ready == 1
    assert sync.last_fired is None and sync.pending == 1
    ready[0] = True
    assert sync.add('a', 10, 3)                    # the stamp's input offered again: fires
    assert fired == [(10, {'a': 3, 'b': 2})] and sync.last_fired == 10 and sync.pending == 0


def test_stamp_round_trip_including_negative_times():
    for t in (0.0, 0.005, 12.345, -100.0, -0.25):
        ns = timing.sec_to_ns(t)
        assert timing.stamp_to_ns(timing.ns_to_stamp(ns)) == ns
    assert timing.ns_to_stamp(timing.sec_to_ns(-0.25)).nanosec == 750_000_000


# ----------------------------------------------------------------------------- parameters
def test_param_spec_messages_name_the_parameter():
    spec = parameters.ParamSpec('gains.k_p', 1.2, 'position gain', '1/s^2', 0.0, 100.0,
                            low_open=True)
    assert spec.check(1.5) is None
    for bad in (0.0, -1.0, math.nan, math.inf, 101.0, 'x', True):
        err = spec.check(bad)
        assert err and err.startswith('gains.k_p:'), (bad, err)
    arr = parameters.ParamSpec('vehicle.inertia_body', [1.0, 1.0, 1.0], 'J', 'kg m^2', 0.0,
                           low_open=True, length=3)
    assert arr.check([0.1, 0.2, 0.3]) is None
    assert 'expected 3 values' in arr.check([0.1, 0.2])
    assert 'must be >' in arr.check([0.1, -0.2, 0.3])
    choice = parameters.ParamSpec('nodes.controller', 'singularity_free', 'allocation',
                              choices=('singularity_free', 'baseline'))
    assert 'nodes.controller' in choice.check('other')


def test_param_spec_descriptor_has_unit_and_range():
    spec = parameters.ParamSpec('delays.position', 0.02, 'delay', 's', 0.0, 10.0, read_only=True)
    desc = spec.descriptor()
    assert desc.description.endswith('[s]') and desc.read_only
    assert desc.floating_point_range[0].from_value == 0.0
    assert desc.floating_point_range[0].to_value == 10.0
    assert '>= 0.0' in desc.additional_constraints


def test_gain_specs_cover_every_core_gain_with_its_default():
    from dataclasses import fields

    from paduav_control.core.params import Gains
    specs = {s.name: s for s in parameters.gain_specs()}
    for f in fields(Gains):
        assert specs[f'gains.{f.name}'].default == float(getattr(Gains(), f.name))


def test_tree_from_values_builds_core_params():
    from paduav_control.core.params import params_from_tree
    tree = parameters.tree_from_values({'vehicle.mass_body': 2.0, 'gains.k_p': 3.0,
                                    'vehicle.inertia_body': (0.1, 0.2, 0.3)})
    params = params_from_tree(tree)
    assert params.vehicle.mass_body == 2.0 and params.gains.k_p == 3.0


# ----------------------------------------------------------------------------- conversions
def _state():
    R = so3.euler_zyx_to_matrix(0.1, 1.2, -0.4)
    return BodyState(p=np.array([1.0, -2.0, 3.0]), v=np.array([0.3, -0.1, 0.2]),
                     q=so3.matrix_to_quat(R), omega=np.array([0.5, -0.2, 0.1]))


def test_odometry_twist_is_body_frame_and_converted_back_to_world():
    state = _state()
    msg = conversions.state_to_odom(state, 123, Odometry)
    assert msg.header.frame_id == 'world' and msg.child_frame_id == 'base_link'
    R = so3.quat_to_matrix(state.q)
    v_body = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y,
                       msg.twist.twist.linear.z])
    np.testing.assert_allclose(v_body, R.T @ state.v, atol=1e-15)   # REP-105
    ns, back = conversions.odom_to_state(msg)
    assert ns == 123
    np.testing.assert_allclose(back.v, state.v, atol=1e-14)
    np.testing.assert_allclose(back.q, state.q, atol=1e-15)
    np.testing.assert_allclose(back.omega, state.omega, atol=0)


@pytest.mark.parametrize('field,value', [('position.x', math.nan), ('orientation.w', math.inf),
                                         ('orientation.w', 0.0)])
def test_odometry_with_nan_or_bad_quaternion_is_rejected(field, value):
    msg = conversions.state_to_odom(_state(), 1, Odometry)
    msg.pose.pose.orientation.x = msg.pose.pose.orientation.y = 0.0
    msg.pose.pose.orientation.z = 0.0
    msg.pose.pose.orientation.w = 1.0
    part, attr = field.split('.')
    setattr(getattr(msg.pose.pose, part), attr, value)
    with pytest.raises(validation.Rejected) as info:
        conversions.odom_to_state(msg)
    assert info.value.kind in ('nonfinite', 'value')


def test_finite_vector_plain_float_path_keeps_the_numpy_rules():
    out = validation.finite_vector((1.0, 2, '3.5'), 3, 'x')
    assert isinstance(out, np.ndarray) and out.dtype == float and out.tolist() == [1.0, 2.0, 3.5]
    big = validation.finite_vector([1e308, 1e308, -1e308], 3, 'x')  # finite, the sum is not
    assert big.tolist() == [1e308, 1e308, -1e308]
    assert validation.finite_vector([[1.0, 2.0]], 2, 'x').tolist() == [1.0, 2.0]  # NumPy path
    assert validation.finite_scalar(2, 'x') == 2.0
    for bad, kind in (([1.0, math.nan, 2.0], 'nonfinite'), ((math.inf, 0.0, 0.0), 'nonfinite'),
                      ([1.0, -math.inf, math.inf], 'nonfinite'), ([1.0, 2.0], 'size'),
                      ([None, 1.0, 2.0], 'nonfinite'), (['a', 1.0, 2.0], 'value')):
        with pytest.raises(validation.Rejected) as info:
            validation.finite_vector(bad, 3, 'x')
        assert info.value.kind == kind, bad
    with pytest.raises(validation.Rejected) as info:
        validation.finite_scalar(math.nan, 'command.thrust')
    assert info.value.kind == 'nonfinite' and 'command.thrust' in str(info.value)


def test_command_informative_fields_are_sanitised_not_rejected():
    from paduav_control.core.types import SubplaneCommand
    from paduav_msgs.msg import SubplaneCommand as CmdMsg
    msg = conversions.command_to_msg(SubplaneCommand(subplane=1, thrust=1.0), 5, CmdMsg)
    msg.orientation_desired.w = math.nan
    msg.angular_velocity_desired.x = math.inf
    msg.angular_velocity_desired.y = math.nan
    _, cmd = conversions.msg_to_command(msg, 1)
    assert cmd.q_d.tolist() == [0.0, 0.0, 0.0, 1.0]
    assert np.all(np.isfinite(cmd.omega_d)) and cmd.omega_d[1] == 0.0


def test_joint_states_by_name_any_order_and_wrong_sizes_rejected():
    msg = JointState(name=['other', 'beta2', 'beta1'], position=[9.0, 0.2, 0.1],
                     velocity=[9.0, -0.2, -0.1])
    _, beta, beta_dot = conversions.joint_state_to_arrays(msg)
    np.testing.assert_array_equal(beta, [0.1, 0.2])
    np.testing.assert_array_equal(beta_dot, [-0.1, -0.2])
    for bad, kind in ((JointState(position=[0.1], velocity=[0.0]), 'size'),
                      (JointState(position=[0.1, 0.2], velocity=[]), 'size'),
                      (JointState(name=['beta1', 'beta2'], position=[0.1], velocity=[0, 0]),
                       'size'),
                      (JointState(name=['a', 'b'], position=[0.1, 0.2], velocity=[0, 0]),
                       'name'),
                      (JointState(position=[0.1, math.nan], velocity=[0.0, 0.0]),
                       'nonfinite')):
        with pytest.raises(validation.Rejected) as info:
            conversions.joint_state_to_arrays(bad)
        assert info.value.kind == kind


def test_command_and_setpoint_round_trips():
    from paduav_control.core.types import AttitudeSetpoint, FlatReference, SubplaneCommand
    from paduav_msgs.msg import (
        AttitudeSetpoint as SpMsg,
        FlatReference as RefMsg,
        SubplaneCommand as CmdMsg,
    )
    cmd = SubplaneCommand(subplane=2, thrust=12.5, torque=np.array([0.1, -0.2, 0.03]),
                          beta_d=-1.2, beta_dot_d=0.4, saturated=True)
    ns, back = conversions.msg_to_command(conversions.command_to_msg(cmd, 77, CmdMsg), 2)
    assert ns == 77 and back.thrust == 12.5 and back.saturated and back.beta_d == -1.2
    np.testing.assert_array_equal(back.torque, cmd.torque)
    with pytest.raises(validation.Rejected):
        # wrong subplane
        conversions.msg_to_command(conversions.command_to_msg(cmd, 77, CmdMsg), 1)
    cmd.thrust = -1.0
    with pytest.raises(validation.Rejected):
        conversions.msg_to_command(conversions.command_to_msg(cmd, 77, CmdMsg))
    sp = AttitudeSetpoint(q_d=so3.matrix_to_quat(so3.Ry(1.0)), omega_d=np.array([0, 1.0, 0]),
                          force_body=np.array([-3.0, 0.0, 20.0]))
    _, sp2 = conversions.msg_to_setpoint(conversions.setpoint_to_msg(sp, 5, SpMsg))
    np.testing.assert_array_equal(sp2.force_body, sp.force_body)
    ref = FlatReference(p=np.array([1.0, 2, 3]), theta=0.5, psi_dot=0.1, j=np.ones(3))
    _, ref2 = conversions.msg_to_reference(conversions.reference_to_msg(ref, 9, RefMsg))
    assert ref2.theta == 0.5 and ref2.psi_dot == 0.1 and ref2.t == 9e-9
    np.testing.assert_array_equal(ref2.j, np.ones(3))


def test_wrench_with_inf_is_rejected():
    msg = conversions.wrench_to_msg([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], 3, 'world', WrenchStamped)
    assert conversions.msg_to_wrench(msg)[0] == 3
    msg.wrench.force.z = math.inf
    with pytest.raises(validation.Rejected):
        conversions.msg_to_wrench(msg)


@pytest.mark.parametrize('field,value', [('attitude_error', math.nan), ('attitude_error', -0.1),
                                         ('attitude_error', 3.2), ('force_scale', math.inf),
                                         ('force_scale', 1.5)])
def test_allocation_status_round_trip_and_rejection(field, value):
    from paduav_control.core.types import AllocationStatus
    from paduav_msgs.msg import AllocationStatus as StatusMsg
    status = AllocationStatus(thrust_saturated=True, attitude_error=0.7, force_scale=0.4)
    msg = conversions.status_to_msg(status, 123, StatusMsg)
    ns, back = conversions.msg_to_status(msg)
    assert ns == 123 and back == AllocationStatus(True, 0.7, 0.4, 123e-9)
    setattr(msg, field, value)
    with pytest.raises(validation.Rejected, match=f'allocation_status.{field}'):
        conversions.msg_to_status(msg)


def test_executor_argument_and_help_detection():
    assert executors.split_executor_arg(['x', '--executor', 'events', '--ros-args']) == \
        ('events', ['x', '--ros-args'])
    assert executors.split_executor_arg(['x', '--executor=single']) == ('single', ['x'])
    assert executors.wants_help(['--help']) and not executors.wants_help(['--ros-args', '--help'])
    with pytest.raises(ValueError):
        executors.make_executor('threads')


def test_clip_symmetric():
    assert validation.clip_symmetric(3.0, 2.0) == (2.0, True)
    assert validation.clip_symmetric(-3.0, 2.0) == (-2.0, True)
    assert validation.clip_symmetric(1.0, 2.0) == (1.0, False)


def test_synchronizer_repeat_of_the_last_stamp_asks_for_a_resend():
    fired, repeats = [], []
    sync = timing.StampSynchronizer(('a', 'b'), lambda ns, v: fired.append(ns),
                                    on_repeat=repeats.append)
    sync.add('a', 10, 1)
    sync.add('b', 10, 2)
    assert sync.add('a', 10, 1) and repeats == [10] and fired == [10]   # no second firing
    assert not sync.add('a', 5, 1) and repeats == [10]                 # older: refused


def test_delayed_signal_takes_a_late_priming_sample_until_it_releases():
    sig = timing.DelayedSignal(0.02)
    sig.push(0, 'step0')                       # the t_0 sample came first
    sig.push(timing.sec_to_ns(-100.0), 'prime')
    assert sig.get(0)[1] == 'prime'
    sig.push(5_000_000, 'step1')
    assert sig.get(20_000_000)[1] == 'step0'   # released from the line from here on
    sig.push(timing.sec_to_ns(-200.0), 'older')
    assert sig.get(25_000_000)[1] == 'step1'
