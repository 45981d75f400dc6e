"""Simulated subplane flight controller (paduav_sim.autopilot): mixer, loops, setpoints, config.

Closed-form and invariant checks: allocation round trip through the physical forward map,
the desaturation priorities of each MC_AIRMODE, the attitude loop's convergence on a rigid body
without unwinding, the rate loop's step response and integral action, the firmware's reading of
SET_ATTITUDE_TARGET's type_mask, the offboard-loss failsafe and the strict configuration.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.bridge import frames
from paduav_control.bridge.setpoint import (
    KIND_ACTUATOR,
    Setpoint,
    TM_ATTITUDE_IGNORE,
    TM_THROTTLE_IGNORE,
    TM_YAW_RATE_IGNORE,
)
from paduav_control.core import so3
from paduav_control.core.params import ParamsError
from paduav_sim.autopilot.attitude import AttitudeControl
from paduav_sim.autopilot.flight_controller import (
    accept_setpoint,
    MODE_ACTUATOR,
    MODE_ATTITUDE,
    MODE_FAILSAFE,
    MODE_RATES,
    SubplaneFlightController,
)
from paduav_sim.autopilot.mixer import QuadXMixer
from paduav_sim.autopilot.params import (
    AutopilotParams,
    load_autopilot_params,
    params_from_tree,
    Tune,
)
from paduav_sim.autopilot.rate import RateControl

MIXER = QuadXMixer(0.225, 10.0, 0.025)
J_QUAD = np.array([0.0167, 0.0167, 0.03])   # kg m^2, a single subplane, FLU


# ---------------------------------------------------------------------------- mixer
def test_mixer_matches_px4_quad_x_scales():
    """Normalised mix = PX4's quad-X table (+-0.707 roll/pitch, +-1 yaw, -1 thrust)."""
    s = 1.0 / math.sqrt(2.0)
    expected = np.array([[-s, s, 1.0, 0.0, 0.0, -1.0], [s, -s, 1.0, 0.0, 0.0, -1.0],
                         [s, s, -1.0, 0.0, 0.0, -1.0], [-s, -s, -1.0, 0.0, 0.0, -1.0]])
    assert np.allclose(MIXER.mix, expected, atol=1e-12)
    d = 0.225 / math.sqrt(2.0)
    # torque per normalised unit: 4 rotors x (10 N / sqrt 2) x lever d (roll, pitch) and
    # 4 rotors x 10 N x k_m (yaw); thrust 4 x 10 N
    assert np.allclose(MIXER.torque_per_unit, [40.0 * d / math.sqrt(2.0)] * 2 + [40.0 * 0.025])
    assert MIXER.thrust_per_unit == pytest.approx(40.0)


@settings(max_examples=2000, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.0, 1.0))
def test_mixer_round_trip(r, p, y, thrust):
    """Allocation then the physical forward map gives back the setpoint whenever feasible.

    Feasible for MC_AIRMODE 0: the pseudo-inverse's motor commands lie in [0, 1] both without
    yaw (the mixer desaturates roll/pitch before it adds yaw, as PX4 does) and with it; then no
    desaturation acts and the rotors produce torque_n * torque_per_unit and thrust_n * 40 N
    exactly. Always, the unallocated torque is what the forward map is short of.
    """
    torque_n = np.array([r, p, y])
    u, unalloc = MIXER.allocate(torque_n, thrust)
    u = np.array(u)
    assert np.all(u >= 0.0) and np.all(u <= 1.0)
    T, tau = MIXER.forward(u * MIXER.rotor_thrust_max)
    raw = MIXER.mix @ np.array([r, p, y, 0.0, 0.0, -thrust])
    raw_rp = MIXER.mix @ np.array([r, p, 0.0, 0.0, 0.0, -thrust])
    achieved_n = tau / MIXER.torque_per_unit
    assert np.allclose(torque_n - achieved_n, unalloc, atol=1e-9)
    if all(np.all(x >= 0.0) and np.all(x <= 1.0) for x in (raw, raw_rp)):
        assert np.allclose(tau, torque_n * MIXER.torque_per_unit, atol=1e-9)
        assert T == pytest.approx(thrust * 40.0, abs=1e-9)
        assert np.allclose(unalloc, 0.0, atol=1e-9)


def test_forward_map_is_physical():
    """One rotor alone: thrust along -z FRD, roll/pitch moment r x F, yaw moment k_m T."""
    d = 0.225 / math.sqrt(2.0)
    T, tau = MIXER.forward([10.0, 0.0, 0.0, 0.0])     # rotor 0: front right, CCW
    assert T == pytest.approx(10.0)
    # F = (0, 0, -10) at (d, d, 0): r x F = (-10 d, 10 d, 0); CCW reaction +z (FRD)
    assert np.allclose(tau, [-10.0 * d, 10.0 * d, 10.0 * 0.025])


def test_airmode_disabled_never_raises_thrust_and_keeps_roll_over_yaw():
    """MC_AIRMODE 0: roll/pitch first, yaw gets what is left, collective never increased."""
    u, unalloc = MIXER.allocate([0.5, 0.0, 0.8], 0.5)
    assert sum(u) <= 4 * 0.5 + 1e-9
    assert abs(unalloc[0]) < 1e-9                   # roll fully allocated
    assert unalloc[2] > 0.1                         # yaw short, same sign as the request
    # low thrust: roll cannot be had by raising thrust
    u, unalloc = MIXER.allocate([0.3, 0.0, 0.0], 0.05)
    assert sum(u) <= 4 * 0.05 + 1e-9
    assert unalloc[0] > 0.0


def test_airmode_raises_thrust_for_roll_and_yaw():
    """MC_AIRMODE 1 raises the collective for roll/pitch, 2 also for yaw."""
    rp = QuadXMixer(0.225, 10.0, 0.025, airmode=1)
    u, unalloc = rp.allocate([0.3, 0.0, 0.0], 0.05)
    assert abs(unalloc[0]) < 1e-9 and sum(u) > 4 * 0.05
    rpy = QuadXMixer(0.225, 10.0, 0.025, airmode=2)
    _, unalloc0 = MIXER.allocate([0.0, 0.0, 0.4], 0.05)
    _, unalloc2 = rpy.allocate([0.0, 0.0, 0.4], 0.05)
    assert abs(unalloc2[2]) < abs(unalloc0[2])


def test_saturated_roll_reported_with_sign():
    """A roll beyond authority is clipped; the unallocated torque carries the sign."""
    for sign in (1.0, -1.0):
        u, unalloc = MIXER.allocate([2.0 * sign, 0.0, 0.0], 0.5)
        assert np.sign(unalloc[0]) == sign
        assert min(u) == pytest.approx(0.0, abs=1e-9) and max(u) == pytest.approx(1.0)


# ---------------------------------------------------------------------------- rigid body
def _fly(fc, q0, omega0, duration, dt=0.001, J=J_QUAD, disturbance=np.zeros(3), stream=None):
    """Integrate one rigid quadrotor (FLU, no gravity) under ``fc``; returns (t, R, omega).

    ``stream``: a setpoint re-sent every 20 ms (the bridge's keep-alive), else none is sent.
    """
    R = so3.quat_to_matrix(q0)
    w = np.array(omega0, dtype=float)
    out = []
    for k in range(int(round(duration / dt))):
        if stream is not None and k % 20 == 0:
            fc.set_setpoint(stream, fc.t)
        _, tau = fc.step(dt, R, w)
        wdot = (tau + disturbance - np.cross(w, J * w)) / J
        w = w + dt * wdot
        R = R @ so3.exp_so3(w * dt)
        out.append(((k + 1) * dt, R.copy(), w.copy()))
    return out


def _fc(tune=None, **sensors):
    params = AutopilotParams()
    params.airframe.motor_time_constant = 0.0
    params.sensors.gyro_noise = 0.0
    params.sensors.attitude_noise = 0.0
    for k, v in sensors.items():
        setattr(params.sensors, k, v)
    return SubplaneFlightController(params, tune or Tune(), np.random.default_rng(0))


def _attitude_setpoint(q_ros, thrust=0.5, mask=7):
    return Setpoint(type_mask=mask, q=frames.mavlink_q_from_ros(q_ros), thrust=thrust)


@pytest.mark.parametrize('angle_deg', [30.0, 120.0, 170.0, -170.0])
def test_attitude_loop_converges_the_short_way(angle_deg):
    """From a large roll/yaw error the body converges, turning through less than pi."""
    fc = _fc()
    axis = np.array([0.3, 0.2, 0.93])
    axis /= np.linalg.norm(axis)
    q_d = so3.matrix_to_quat(so3.exp_so3(math.radians(angle_deg) * axis))
    traj = _fly(fc, [0.0, 0.0, 0.0, 1.0], np.zeros(3), 6.0, stream=_attitude_setpoint(q_d))
    R_d = so3.quat_to_matrix(q_d)
    errors = [so3.geodesic_error(R, R_d) for _, R, _ in traj]
    assert errors[-1] < math.radians(1.0)
    # no unwinding: never farther than the start (the error shrinks along the shortest arc)
    assert max(errors) <= math.radians(abs(angle_deg)) + math.radians(2.0)


def test_attitude_error_is_antipodal_invariant():
    """q_d and -q_d (the same attitude) give the same rate setpoint."""
    att = AttitudeControl([6.5, 6.5, 2.8], 0.4, [4.0, 4.0, 3.5])
    q = frames.quat_normalize([0.1, -0.2, 0.3, 0.9])
    q_d = frames.quat_normalize([-0.3, 0.1, 0.5, 0.8])
    assert np.allclose(att.update(q, q_d), att.update(q, -q_d))
    assert np.allclose(att.update(q, q), 0.0, atol=1e-12)


@pytest.mark.parametrize('psi', [0.01, 0.5, 2.0, -2.9])
def test_yaw_weight_closed_form(psi):
    """A pure yaw error psi gives omega_z = (MC_YAW_P / w) 2 sin(w psi / 2) (FRD), no tilt.

    Small errors thus see MC_YAW_P whatever the weight (PX4 divides the gain by it) and large
    ones are cut by the weight, so that a yaw error does not crowd out roll and pitch.
    """
    att = AttitudeControl([6.5, 6.5, 2.8], 0.4, [100.0] * 3)
    q = np.array([0.0, 0.0, 0.0, 1.0])
    q_d = np.array([0.0, 0.0, math.sin(psi / 2.0), math.cos(psi / 2.0)])
    r = att.update(q, q_d)
    assert r[2] == pytest.approx(2.8 / 0.4 * 2.0 * math.sin(0.4 * psi / 2.0), rel=1e-9)
    assert abs(r[0]) < 1e-12 and abs(r[1]) < 1e-12


def test_tilt_error_is_independent_of_a_yaw_error():
    """The roll/pitch rates of a tilt error do not change when a yaw error is added (w = 0)."""
    att = AttitudeControl([6.5, 6.5, 2.8], 0.0, [100.0] * 3)
    q = np.array([0.0, 0.0, 0.0, 1.0])
    tilt = so3.euler_zyx_to_matrix(0.2, -0.1, 0.0)
    r_tilt = att.update(q, so3.matrix_to_quat(tilt))
    r_both = att.update(q, so3.matrix_to_quat(tilt @ so3.Rz(1.5)))   # same thrust axis
    assert np.allclose(r_tilt, r_both, atol=1e-9)


def test_rate_limits_applied():
    att = AttitudeControl([6.5, 6.5, 2.8], 0.4, [1.0, 1.0, 0.5])
    q_d = so3.matrix_to_quat(so3.euler_zyx_to_matrix(1.5, -1.5, 2.5))
    r = att.update(np.array([0.0, 0.0, 0.0, 1.0]), q_d)
    assert np.all(np.abs(r) <= [1.0, 1.0, 0.5])


def test_rate_loop_step_response_and_integral():
    """A 1 rad/s roll-rate step settles (stock gains, J = 0.0167) and I removes an offset."""
    fc = _fc()
    sp = Setpoint(type_mask=TM_ATTITUDE_IGNORE, rates=np.array([1.0, 0.0, 0.0]), thrust=0.5)
    # FRD roll = FLU roll; a constant disturbance torque of 0.2 N m about x
    traj = _fly(fc, [0.0, 0.0, 0.0, 1.0], np.zeros(3), 3.0,
                disturbance=np.array([-0.2, 0.0, 0.0]), stream=sp)
    roll_rate = np.array([w[0] for _, _, w in traj])
    t = np.array([x[0] for x in traj])
    assert roll_rate.max() < 1.3                               # bounded overshoot
    assert abs(roll_rate[t > 2.5].mean() - 1.0) < 0.02        # integral: no steady error
    # the proportional part alone would leave e = 0.2 / (0.15 * 4.5) ~ 0.3 rad/s
    assert abs(roll_rate[(t > 0.3) & (t < 0.35)].mean() - 1.0) < 0.5


def test_rate_integrator_limited_and_frozen_when_saturated():
    rc = RateControl([0.1] * 3, [1.0] * 3, [0.0] * 3, [0.0] * 3, [0.3] * 3)
    for _ in range(1000):
        rc.update([0.0] * 3, [1.0, -1.0, 0.0], [0.0] * 3, 0.01)
    assert rc.integral[0] == pytest.approx(0.3) and rc.integral[1] == pytest.approx(-0.3)
    rc.reset()
    rc.set_saturation([0.5, 0.0, 0.0])     # positive roll saturated
    for _ in range(10):
        rc.update([0.0] * 3, [1.0, 0.0, 0.0], [0.0] * 3, 0.01)
    assert rc.integral[0] == 0.0
    rc.update([0.0] * 3, [-1.0, 0.0, 0.0], [0.0] * 3, 0.01)
    assert rc.integral[0] < 0.0            # unwinding away from the saturation is allowed


# ---------------------------------------------------------------------------- setpoints
Q = frames.mavlink_q_from_ros(frames.quat_normalize([0.1, 0.0, 0.2, 1.0]))
RATES = np.array([0.1, -0.2, 0.3])


@pytest.mark.parametrize('mask, mode, yaw_ff, rates', [
    (0, MODE_ATTITUDE, 0.3, None),                         # attitude wins; yaw rate fed forward
    (7, MODE_ATTITUDE, math.nan, None),                    # all rates ignored
    (TM_YAW_RATE_IGNORE, MODE_ATTITUDE, math.nan, None),
    (TM_ATTITUDE_IGNORE, MODE_RATES, None, [0.1, -0.2, 0.3]),
    (TM_ATTITUDE_IGNORE | TM_YAW_RATE_IGNORE, MODE_RATES, None, [0.1, -0.2, math.nan]),
    (TM_ATTITUDE_IGNORE | 1, None, None, None),            # roll rate ignored: nothing
    (TM_ATTITUDE_IGNORE | 7, None, None, None),
])
def test_type_mask_as_the_firmware_reads_it(mask, mode, yaw_ff, rates):
    acc = accept_setpoint(Setpoint(type_mask=mask, q=Q, rates=RATES, thrust=0.4), 1.0)
    if mode is None:
        assert acc is None
        return
    assert acc.mode == mode and acc.thrust == pytest.approx(0.4)
    if mode == MODE_ATTITUDE:
        assert np.allclose(acc.q_d, frames.wxyz_to_xyzw(Q))
        assert (math.isnan(acc.yawspeed_ff) if math.isnan(yaw_ff) else
                acc.yawspeed_ff == pytest.approx(yaw_ff))
    else:
        assert np.allclose(acc.rates, rates, equal_nan=True)


def test_throttle_ignore_gives_zero_thrust_and_actuator_controls_bypass():
    acc = accept_setpoint(Setpoint(type_mask=TM_THROTTLE_IGNORE, q=Q, thrust=0.7), 0.0)
    assert acc.thrust == 0.0
    controls = np.array([0.1, -0.2, 0.3, 0.6, 0, 0, 0, 0], dtype=float)
    acc = accept_setpoint(Setpoint(kind=KIND_ACTUATOR, controls=controls), 0.0)
    assert acc.mode == MODE_ACTUATOR and acc.thrust == pytest.approx(0.6)
    assert np.allclose(acc.torque, [0.1, -0.2, 0.3])
    bad = Setpoint(q=np.array([math.nan, 0.0, 0.0, 1.0]))
    assert accept_setpoint(bad, 0.0) is None


def test_rates_mode_holds_measured_yaw_rate_when_ignored():
    fc = _fc()
    fc.set_setpoint(Setpoint(type_mask=TM_ATTITUDE_IGNORE | TM_YAW_RATE_IGNORE,
                             rates=np.array([0.0, 0.0, 5.0]), thrust=0.5), 0.0)
    traj = _fly(fc, [0.0, 0.0, 0.0, 1.0], np.array([0.0, 0.0, 0.4]), 0.5)
    assert traj[-1][2][2] == pytest.approx(0.4, abs=0.02)     # yaw rate neither 5 nor 0


def test_actuator_controls_drive_the_mixer_directly():
    fc = _fc()
    fc.set_setpoint(Setpoint(kind=KIND_ACTUATOR, controls=np.array(
        [0.1, 0.0, 0.0, 0.5, 0, 0, 0, 0], dtype=float)), 0.0)
    _, tau = fc.step(0.001, np.eye(3), np.zeros(3))
    assert np.allclose(tau, [0.1 * MIXER.torque_per_unit[0], 0.0, 0.0], atol=1e-9)


def test_offboard_loss_failsafe_levels_after_com_of_loss_t():
    fc = _fc()
    q_tilt = so3.matrix_to_quat(so3.euler_zyx_to_matrix(0.3, 0.0, 0.5))
    fc.set_setpoint(_attitude_setpoint(q_tilt), 0.0)
    traj = _fly(fc, [0.0, 0.0, 0.0, 1.0], np.zeros(3), 0.9)
    assert fc.mode == MODE_ATTITUDE
    R = traj[-1][1]
    traj = _fly(fc, so3.matrix_to_quat(R), traj[-1][2], 3.0)
    assert fc.mode == MODE_FAILSAFE
    roll, pitch, _ = so3.matrix_to_euler_zyx(traj[-1][1])
    assert abs(roll) < math.radians(1.0) and abs(pitch) < math.radians(1.0)
    fc.set_setpoint(_attitude_setpoint(q_tilt), fc.t)
    fc.step(0.001, traj[-1][1], traj[-1][2])
    assert fc.mode == MODE_ATTITUDE


def test_heading_offset_shifts_the_held_yaw():
    """An estimator heading offset psi makes the subplane hold the setpoint's yaw minus psi."""
    off = math.radians(5.0)
    fc = _fc(heading_offset=np.array([off, 0.0]))
    traj = _fly(fc, [0.0, 0.0, 0.0, 1.0], np.zeros(3), 8.0,
                stream=_attitude_setpoint([0.0, 0.0, 0.0, 1.0]))
    yaw_enu = so3.matrix_to_euler_zyx(traj[-1][1])[2]
    # NED yaw = -ENU yaw; the estimate reads true + off, so true NED yaw -> -off, ENU -> +off
    assert yaw_enu == pytest.approx(off, abs=math.radians(0.3))


def test_disarmed_commands_zero_thrust():
    fc = _fc()
    fc.set_setpoint(_attitude_setpoint([0.0, 0.0, 0.0, 1.0]), 0.0)
    fc.set_armed(False)
    for _ in range(200):
        thrust, _ = fc.step(0.001, np.eye(3), np.zeros(3))
    assert thrust == 0.0


# ---------------------------------------------------------------------------- config
def test_config_file_loads_with_tunes():
    p = load_autopilot_params()
    assert {'stock'} <= set(p.tunes)
    assert p.tune('stock').mc_roll_p == pytest.approx(6.5)
    assert p.tune('stock').mc_rollrate_max == pytest.approx(math.radians(220.0))


@pytest.mark.parametrize('tree, words', [
    ({'airframe': {'arm_lenght': 0.2}}, ['airframe.arm_lenght', 'unknown']),
    ({'tunes': {'x': {'mc_yaw_weight': 1.5}}}, ['tunes.x.mc_yaw_weight']),
    ({'tunes': {'x': {'rate_p': [0.1, 0.1]}}}, ['tunes.x.rate_p', '3 numbers']),
    ({'rates': {'rate_rate_hz': 100.0, 'attitude_rate_hz': 250.0}}, ['rate_rate_hz']),
    ({'sensors': {'gyro_noise': -1.0}}, ['sensors.gyro_noise']),
    ({'bogus': {}}, ['bogus', 'unknown section']),
])
def test_config_errors_name_the_file_and_key(tree, words):
    with pytest.raises(ParamsError) as exc:
        params_from_tree(tree, source='/x/autopilot.yaml')
    msg = str(exc.value)
    assert '/x/autopilot.yaml' in msg
    for w in words:
        assert w in msg


def test_unknown_tune_names_the_known_ones():
    with pytest.raises(ParamsError, match='stock'):
        AutopilotParams().tune('nope')


# ---------------------------------------------------------------------------- hinged vehicle
def _autopilot_inertias(beta):
    """Inertia [kg m^2] one autopilot's roll and yaw axes move: half the whole body's."""
    from paduav_control.core.params import load_params
    from paduav_sim.dynamics import PaduavDynamics
    dyn = PaduavDynamics.from_vehicle(load_params().vehicle)
    M_ww = dyn.mass_matrix([beta, beta])[3:6, 3:6]      # joints locked, COM at the centre
    x_s, z_s = so3.Ry(beta) @ [1.0, 0.0, 0.0], so3.Ry(beta) @ [0.0, 0.0, 1.0]
    return 0.5 * x_s @ M_ww @ x_s, 0.5 * z_s @ M_ww @ z_s


def test_hinged_roll_and_yaw_inertia_swap_tenfold():
    roll_level, yaw_level = _autopilot_inertias(0.0)
    roll_vert, yaw_vert = _autopilot_inertias(-math.pi / 2.0)
    assert roll_level == pytest.approx(0.026, abs=0.001)
    assert yaw_level == pytest.approx(0.236, abs=0.002)
    assert roll_vert == pytest.approx(yaw_level, rel=1e-9)
    assert yaw_vert == pytest.approx(roll_level, rel=1e-9)
    assert roll_vert / roll_level > 8.0


def _damping(tune, axis, J):
    from paduav_sim.autopilot.analysis import axis_damping
    U = MIXER.torque_per_unit[axis]
    lpf = tune.yaw_torque_cutoff_hz if axis == 2 else 0.0
    return axis_damping(J, U, tune.attitude_p[axis], tune.rate_p[axis] * tune.rate_k[axis],
                        tune.rate_i[axis] * tune.rate_k[axis],
                        tune.rate_d[axis] * tune.rate_k[axis], 0.03, lpf)


def test_stock_tune_is_fine_alone_but_poorly_damped_on_the_hinged_vehicle():
    """Stock gains: fine on a lone subplane, poorly damped on 0.236 kg m^2; hinged: damped.

    Linear single-axis model: stock PX4 gains on 0.236 kg m^2 leave roll at zeta ~ 0.1 and the
    level yaw (with the 2 Hz yaw torque filter) nearly undamped; the hinged tune keeps
    zeta >= 0.45 on both axes at both inertias.
    """
    p = load_autopilot_params()
    stock, hinged = p.tune('stock'), p.tune('hinged')
    lo, hi = _autopilot_inertias(0.0)
    assert _damping(stock, 0, 0.0167) > 0.7                      # a lone subplane
    assert _damping(stock, 0, hi) < 0.15
    assert _damping(stock, 2, hi) < 0.05
    for axis in (0, 2):
        for J in (lo, hi):
            assert _damping(hinged, axis, J) >= 0.45, (axis, J)


# ---------------------------------------------------------------------------- centre FC odometry
