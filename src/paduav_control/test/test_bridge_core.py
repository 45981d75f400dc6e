"""Bridge core without sockets or ROS: frames, calibration, configuration, profiles, modes."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from paduav_control.bridge import frames, modes, setpoint as sp
from paduav_control.bridge.calibration import CalibrationError, ThrustCurve
from paduav_control.bridge.config import config_from_tree, ConfigError, load_signing_key
from paduav_control.core.types import SubplaneCommand

T_NED_ENU = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])

quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1)


def _cfg(**sub):
    tree = {'subplane1': dict({'url': 'udpin:127.0.0.1:0'}, **sub)}
    return config_from_tree(tree).subplanes[0]


@settings(max_examples=300, deadline=None)
@given(quats)
def test_quat_conversion_matches_matrices(q):
    """R_ned_frd = T_ned_enu R_enu_flu T_flu_frd, checked against SciPy."""
    q = np.asarray(q) / np.linalg.norm(q)
    r_enu_flu = Rotation.from_quat(q).as_matrix()
    expected = T_NED_ENU @ r_enu_flu @ T_FLU_FRD
    got = Rotation.from_quat(frames.quat_enu_flu_to_ned_frd(q)).as_matrix()
    np.testing.assert_allclose(got, expected, atol=1e-9)
    back = frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q))
    np.testing.assert_allclose(Rotation.from_quat(back).as_matrix(), r_enu_flu, atol=1e-9)
    np.testing.assert_allclose(frames.quat_to_matrix(q), r_enu_flu, atol=1e-9)
    np.testing.assert_allclose(frames.quat_to_matrix(frames.matrix_to_quat(r_enu_flu)),
                               r_enu_flu, atol=1e-9)


def test_known_attitudes():
    """Level, facing north: ENU yaw +90 deg is NED yaw 0; FLU rates map to FRD by (x, -y, -z)."""
    q_north = Rotation.from_euler('z', 90, degrees=True).as_quat()
    np.testing.assert_allclose(frames.mavlink_q_from_ros(q_north), [1, 0, 0, 0], atol=1e-12)
    q_east = np.array([0, 0, 0, 1.0])  # FLU x along ENU x = east: NED yaw +90 deg
    r = frames.quat_to_matrix(frames.quat_enu_flu_to_ned_frd(q_east))
    assert math.isclose(math.atan2(r[1, 0], r[0, 0]), math.pi / 2, abs_tol=1e-12)
    np.testing.assert_allclose(frames.vec_flu_to_frd([1, 2, 3]), [1, -2, -3])
    np.testing.assert_allclose(frames.vec_enu_to_ned([1, 2, 3]), [2, 1, -3])
    np.testing.assert_allclose(frames.vec_ned_to_enu(frames.vec_enu_to_ned([1, 2, 3])), [1, 2, 3])
    # ROS ZYX pitch +30 deg (FLU, about +y left) turns the nose down (conventions.md); in NED/FRD
    # (about +y right) nose down is a pitch of -30 deg.
    q_pitch = Rotation.from_euler('ZYX', [90, 30, 0], degrees=True).as_quat()
    r_ned = frames.quat_to_matrix(frames.quat_enu_flu_to_ned_frd(q_pitch))
    assert math.isclose(-math.asin(r_ned[2, 0]), math.radians(-30), abs_tol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-3.1, 3.1), quats, st.floats(-0.2, 0.2), st.floats(-0.2, 0.2))
def test_joint_angle_estimate(beta, qb, ex, ez):
    """Beta is recovered exactly from R_b Ry(beta); off-axis rotation is reported apart."""
    qb = np.asarray(qb) / np.linalg.norm(qb)
    rb = Rotation.from_quat(qb)
    qs = (rb * Rotation.from_rotvec([0, beta, 0])).as_quat()
    est, off = frames.joint_angle_estimate(qb, qs)
    assert math.isclose(math.remainder(est - beta, 2 * math.pi), 0.0, abs_tol=1e-9)
    assert off < 1e-6
    # Hinge play: a small rotation about body x / z after the joint rotation.
    qs2 = (rb * Rotation.from_rotvec([0, beta, 0]) * Rotation.from_rotvec([ex, 0, ez])).as_quat()
    est2, off2 = frames.joint_angle_estimate(qb, qs2)
    assert abs(math.remainder(est2 - beta, 2 * math.pi)) < 0.05
    assert math.isclose(off2, math.hypot(ex, ez), abs_tol=0.02)


def test_thrust_curves():
    lin = ThrustCurve.linear(40.0)
    assert lin.normalise(20.0) == (0.5, False)
    assert lin.normalise(50.0) == (1.0, True)
    assert lin.normalise(-0.5) == (0.0, True)
    tab = ThrustCurve.from_config({'type': 'table', 'points': [[0, 0], [0.5, 10], [1, 40]]})
    assert math.isclose(tab.normalise(25.0)[0], 0.75)
    quad = ThrustCurve.quadratic([0.0, 4.0, 36.0])   # T(1) = 40 N
    u, sat = quad.normalise(quad.thrust_of(0.6))
    assert math.isclose(u, 0.6, abs_tol=1e-3) and not sat
    us = np.linspace(0, 1, 101)
    ts = [quad.thrust_of(x) for x in us]
    assert np.all(np.diff(ts) > 0)
    for bad in ({'type': 'table', 'points': [[0, 0], [0.5, 10], [1, 5]]},
                {'type': 'table', 'points': [[0.1, 0], [1, 5]]},
                {'type': 'quadratic', 'coefficients': [0, 10, -8]},
                {'type': 'linear', 'thrust_max_n': -1},
                {'type': 'table', 'points': [[0, 0], [1, float('nan')]]},
                {'type': 'spline'}):
        with pytest.raises(CalibrationError):
            ThrustCurve.from_config(bad)


def test_config_validation(tmp_path):
    cfg = config_from_tree({})
    assert cfg.stream_rate_hz == 50.0 and cfg.command_timeout_s == 0.2
    assert cfg.heartbeat_timeout_s == 3.0
    assert [s.target_system for s in cfg.subplanes] == [1, 2]
    assert cfg.subplanes[0].offboard_mode == 'OFFBOARD'
    ap = config_from_tree({'subplane2': {'autopilot': 'ardupilot'}}).subplanes[1]
    assert ap.offboard_mode == 'GUIDED_NOGPS'
    for bad in ({'stream_rate_hz': 5.0}, {'subplane1': {'profile': 'torque'}},
                {'subplane1': {'url': 'http://x'}}, {'subplane1': {'offboard_mode': 'FOO'}},
                {'subplane1': {'target_system': 0}}, {'bogus': 1},
                {'subplane1': {'thrust_calibration': {'type': 'table', 'u': [0, 1],
                                                      'thrust_n': [5, 1]}}},
                {'subplane1': {'safe_action': 'level_hover', 'hover_thrust_n': 99.0}}):
        with pytest.raises(ConfigError):
            config_from_tree(bad)
    key = tmp_path / 'key'
    key.write_text('ab' * 32 + '\n')
    assert load_signing_key(str(key)) == bytes([0xab]) * 32
    key.write_bytes(b'short')
    with pytest.raises(ConfigError):
        load_signing_key(str(key))


def test_shipped_yaml_files_load():
    import os

    from paduav_control.bridge.config import load_config
    root = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
    for name in ('bridge.yaml', 'bridge_companion_serial.yaml'):
        cfg = load_config(os.path.join(root, 'config', name))
        assert len(cfg.subplanes) == 2


def test_validate_rejects_and_encode_profiles():
    cfg = _cfg()
    good = SubplaneCommand(subplane=1, thrust=20.0, torque=np.array([0.1, 0.2, 0.3]),
                           q_d=Rotation.from_euler('y', 30, degrees=True).as_quat(),
                           omega_d=np.array([0.1, 0.2, 0.3]))
    assert sp.validate(good, cfg) is None
    for field, value in (('thrust', math.nan), ('thrust', math.inf), ('thrust', 1e6),
                         ('torque', np.array([0, math.nan, 0])), ('q_d', np.zeros(4)),
                         ('omega_d', np.array([100.0, 0, 0])), ('subplane', 2),
                         ('beta_d', math.nan)):
        bad = SubplaneCommand(**{**good.__dict__, field: value})
        assert sp.validate(bad, cfg) is not None, field
    s = sp.encode(good, cfg)
    assert s.type_mask == 7 and math.isclose(s.thrust, 0.5)   # rates ignored by default
    np.testing.assert_allclose(s.rates, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(s.q, frames.mavlink_q_from_ros(good.q_d))
    s = sp.encode(good, _cfg(rate_feedforward=True))
    assert s.type_mask == 0
    np.testing.assert_allclose(s.rates, [0.1, -0.2, -0.3])
    s = sp.encode(good, _cfg(profile='rates_thrust'))
    assert s.type_mask == sp.TM_ATTITUDE_IGNORE
    s = sp.encode(good, _cfg(profile='actuator_controls', torque_max_nm=[2.0, 2.0, 0.2]))
    np.testing.assert_allclose(s.controls[:4], [0.05, -0.1, -1.0, 0.5])
    assert s.saturated   # yaw 0.3 N m clipped to 0.2 N m
    hover = sp.level_hover(_cfg(hover_thrust_n=12.0), math.radians(30))
    assert math.isclose(hover.thrust, 0.3)
    r = frames.quat_to_matrix(frames.wxyz_to_xyzw(hover.q))
    assert math.isclose(r[2, 2], 1.0) and math.isclose(math.atan2(r[1, 0], r[0, 0]),
                                                       math.radians(30))


def test_modes():
    params, cm = modes.set_mode_params('px4', 'OFFBOARD')
    assert params == (1.0, 6.0, 0.0) and cm == 6 << 16
    assert modes.mode_name('px4', modes.px4_custom_mode(4, 3)) == 'AUTO.LOITER'
    params, cm = modes.set_mode_params('ardupilot', 'GUIDED_NOGPS')
    assert params == (1.0, 20.0, 0.0) and cm == 20
    assert modes.ARDUCOPTER_MODE_BY_NAME['GUIDED'] == 4
    assert modes.custom_mode_matches('px4', 6 << 16, 6 << 16)
    assert not modes.custom_mode_matches('px4', 6 << 16, 3 << 16)
    assert modes.set_mode_params_raw('px4', modes.px4_custom_mode(4, 3)) == (1.0, 4.0, 3.0)
    with pytest.raises(modes.ModeError):
        modes.set_mode_params('px4', 'GUIDED')


def test_core_does_not_import_rclpy():
    import subprocess
    import sys
    code = ('import sys\n'
            'import paduav_control.bridge.bridge, paduav_control.bridge.config\n'
            'import paduav_control.bridge.testing.sim_autopilot\n'
            'assert "rclpy" not in sys.modules, "rclpy imported"\n')
    subprocess.run([sys.executable, '-c', code], check=True, timeout=60)
