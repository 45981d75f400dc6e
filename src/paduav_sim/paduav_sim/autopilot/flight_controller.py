"""One subplane's simulated flight controller: PX4's multicopter stack, ROS-free.

Chain per rate-loop tick (``rates.rate_rate_hz``, default 1 kHz), as in PX4 v1.14:

    gyro (sensors.py) -> [attitude loop every rate/attitude ticks, attitude.py]
      -> rate loop (rate.py) -> control allocation (mixer.py) -> motor commands u in [0, 1]

and between ticks, per call of :meth:`SubplaneFlightController.step`, the motors follow their
commands with a first-order lag (``airframe.motor_time_constant``) within [0, rotor max]; the
rotor thrusts are summed by the mixer's physical forward map into the subplane's collective
thrust and torque, which the plant applies (converted FRD -> FLU).

Inputs are the setpoints the bridge sends, as :class:`paduav_control.bridge.setpoint.Setpoint`
(the MAVLink message's fields in NED/FRD), handled as the firmware handles them:

SET_ATTITUDE_TARGET (``src/modules/mavlink/mavlink_receiver.cpp``,
``handle_message_set_attitude_target``; the tree read for this model tests
``if (attitude) ... else if (body_rates)``):

- attitude not ignored (bit 128 clear): attitude setpoint ``q``; the body yaw rate becomes the
  yaw feed-forward ``yaw_sp_move_rate`` unless bit 4 (yaw rate ignore) is set; roll and pitch
  rates are NOT used; thrust ``-thrust_body[2] = thrust`` unless bit 64 (throttle ignore) is set,
  in which case the zero-initialised setpoint keeps thrust 0;
- attitude ignored, roll and pitch rates not ignored (bits 1, 2 clear): rate setpoint, a yaw
  rate marked ignored is NaN and the rate loop then holds the measured yaw rate
  (``MulticopterRateControl::Run``: a non-finite axis takes ``rates(i)``);
- otherwise the message changes nothing.

SET_ACTUATOR_CONTROL_TARGET group 0 (PX4 <= 1.13 only): controls[0..2] are the normalised
torque and controls[3] the thrust, fed to the mixer without the attitude and rate loops.

Offboard rules kept here: a disarmed controller commands zero thrust and resets its integrator;
no setpoint for longer than COM_OF_LOSS_T puts it in ``failsafe`` (a level attitude at the
estimated heading with the last thrust, PX4's descend-without-position behaviour approximated);
a new setpoint ends it. Mode changes and arming over MAVLink belong to the protocol side
(``paduav_control.bridge.testing.sim_autopilot``).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from paduav_control.bridge import frames
from paduav_control.bridge.setpoint import (
    KIND_ACTUATOR,
    KIND_ATTITUDE,
    TM_ATTITUDE_IGNORE,
    TM_PITCH_RATE_IGNORE,
    TM_ROLL_RATE_IGNORE,
    TM_THROTTLE_IGNORE,
    TM_YAW_RATE_IGNORE,
)

from .attitude import AttitudeControl
from .mixer import QuadXMixer
from .rate import RateControl, YawTorqueFilter
from .sensors import SensorModel

MODE_IDLE = 'idle'            # no setpoint yet
MODE_ATTITUDE = 'attitude'
MODE_RATES = 'rates'
MODE_ACTUATOR = 'actuator'
MODE_FAILSAFE = 'failsafe'


@dataclass
class AcceptedSetpoint:
    """What the firmware keeps from the last accepted message (FRD/NED, normalised).

    Attributes
    ----------
    mode : 'attitude', 'rates' or 'actuator'
    q_d : (4,) attitude setpoint FRD -> NED (x, y, z, w) (attitude mode)
    yawspeed_ff : world yaw rate feed-forward [rad/s] or NaN (attitude mode)
    rates : (3,) body rate setpoint [rad/s; FRD], NaN axes hold the measured rate (rates mode)
    thrust : normalised collective thrust [0, 1]
    torque : (3,) normalised torque [-1, 1; FRD] (actuator mode)
    t : arrival time [s]
    """

    mode: str = MODE_ATTITUDE
    q_d: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    yawspeed_ff: float = math.nan
    rates: np.ndarray = field(default_factory=lambda: np.zeros(3))
    thrust: float = 0.0
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t: float = 0.0


def accept_setpoint(sp, t):
    """The firmware's reading of a bridge :class:`~paduav_control.bridge.setpoint.Setpoint`.

    Returns an :class:`AcceptedSetpoint`, or None when the message changes nothing (rates and
    attitude both ignored, an unknown kind) or carries a non-finite value.
    """
    if sp.kind == KIND_ACTUATOR:
        c = np.asarray(sp.controls, dtype=float)
        if c.shape != (8,) or not np.all(np.isfinite(c)):
            return None
        return AcceptedSetpoint(mode=MODE_ACTUATOR, torque=np.clip(c[0:3], -1.0, 1.0),
                                thrust=float(np.clip(c[3], 0.0, 1.0)), t=t)
    if sp.kind != KIND_ATTITUDE:
        return None
    mask = int(sp.type_mask)
    rates = np.asarray(sp.rates, dtype=float)
    thrust = 0.0 if mask & TM_THROTTLE_IGNORE else float(sp.thrust)
    if not (math.isfinite(thrust) and np.all(np.isfinite(rates))):
        return None
    thrust = min(max(thrust, 0.0), 1.0)
    if not mask & TM_ATTITUDE_IGNORE:
        q = np.asarray(sp.q, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-6:
            return None
        q_xyzw = frames.quat_normalize(frames.wxyz_to_xyzw(q))
        yaw_ff = math.nan if mask & TM_YAW_RATE_IGNORE else float(rates[2])
        return AcceptedSetpoint(mode=MODE_ATTITUDE, q_d=q_xyzw, yawspeed_ff=yaw_ff,
                                thrust=thrust, t=t)
    if not (mask & TM_ROLL_RATE_IGNORE or mask & TM_PITCH_RATE_IGNORE):
        r = rates.copy()
        if mask & TM_YAW_RATE_IGNORE:
            r[2] = math.nan
        return AcceptedSetpoint(mode=MODE_RATES, rates=r, thrust=thrust, t=t)
    return None


class SubplaneFlightController:
    """PX4-like flight controller of one subplane.

    Parameters
    ----------
    params : paduav_sim.autopilot.params.AutopilotParams
    tune : paduav_sim.autopilot.params.Tune
    rng : numpy.random.Generator (sensor noise)
    index : 1 or 2 (which subplane: its sensor bias and heading offset)
    armed : start armed (the in-process chain flies from t = 0)
    """

    def __init__(self, params, tune, rng, index=1, armed=True):
        af, rates = params.airframe, params.rates
        self.params = params
        self.tune = tune
        self.mixer = QuadXMixer(af.arm_length, af.rotor_thrust_max, af.rotor_moment_ratio,
                                tune.airmode)
        self.attitude = AttitudeControl(tune.attitude_p, tune.mc_yaw_weight, tune.rate_max)
        k = tune.rate_k
        self.rate = RateControl(k * tune.rate_p, k * tune.rate_i, k * tune.rate_d, tune.rate_ff,
                                tune.rate_int_lim)
        self.rate_dt = 1.0 / rates.rate_rate_hz
        self.att_every = max(1, int(round(rates.rate_rate_hz / rates.attitude_rate_hz)))
        self.yaw_filter = YawTorqueFilter(tune.yaw_torque_cutoff_hz, rates.rate_rate_hz)
        self.sensors = SensorModel(params.sensors, rates.rate_rate_hz, rng, index)
        self.tau_motor = float(af.motor_time_constant)
        self.com_of_loss_t = float(params.offboard.com_of_loss_t)
        self.armed = bool(armed)
        self.reset()

    def reset(self, t=0.0, rotor_thrust=0.0):
        """Restart at time ``t`` [s] with every rotor at ``rotor_thrust`` [N]."""
        self.t = float(t)
        self.t0 = self.t
        self.ticks = 0
        self.next_tick = self.t
        self.setpoint = None
        self.mode = MODE_IDLE
        self.rate.reset()
        self.yaw_filter.reset(0.0)
        self.sensors.reset([0.0, 0.0, 0.0])
        self.rotor_thrust = [float(rotor_thrust)] * 4
        self.rotor_cmd = list(self.rotor_thrust)
        self.rate_sp = [0.0, 0.0, 0.0]
        self.thrust_sp = 0.0
        self.torque_sp = [0.0, 0.0, 0.0]
        self.unallocated = [0.0, 0.0, 0.0]
        self.q_est = None
        self.stats = {'ticks': 0, 'torque_saturated': 0, 'motor_saturated': 0,
                      'failsafe_ticks': 0, 'setpoints': 0, 'setpoints_ignored': 0}

    def set_armed(self, armed):
        """Arm or disarm (disarmed: motors commanded to zero, integrator reset)."""
        self.armed = bool(armed)

    def set_setpoint(self, sp, t):
        """Receive a bridge setpoint at time ``t`` [s]; returns True when it was accepted."""
        acc = accept_setpoint(sp, float(t))
        if acc is None:
            self.stats['setpoints_ignored'] += 1
            return False
        self.stats['setpoints'] += 1
        self.setpoint = acc
        return True

    # ------------------------------------------------------------------ loops
    def _tick(self, R_enu_flu, omega_flu):
        """One rate-loop tick (and the attitude loop when due): new motor commands."""
        rate, accel = self.sensors.gyro(omega_flu)
        sp = self.setpoint
        if sp is not None and self.t - sp.t > self.com_of_loss_t:
            self.mode = MODE_FAILSAFE
        elif sp is not None:
            self.mode = sp.mode
        if self.ticks % self.att_every == 0 or self.q_est is None:
            self.q_est = self.sensors.attitude(R_enu_flu)
            if self.mode == MODE_ATTITUDE:
                self.rate_sp = self.attitude.update(self.q_est, sp.q_d, sp.yawspeed_ff)
            elif self.mode == MODE_FAILSAFE:
                yaw = frames.yaw_of(self.q_est)
                self.rate_sp = self.attitude.update(self.q_est, frames.level_attitude_ned(yaw))
        if self.mode == MODE_RATES:
            self.rate_sp = [r if math.isfinite(r) else m for r, m in zip(sp.rates.tolist(), rate)]
        if self.mode in (MODE_ATTITUDE, MODE_RATES, MODE_ACTUATOR):
            self.thrust_sp = sp.thrust
        if self.mode == MODE_FAILSAFE:
            self.stats['failsafe_ticks'] += 1
        if not self.armed:
            self.rate.reset()
            self.rotor_cmd = [0.0] * 4
            return
        if self.mode == MODE_IDLE:      # armed, no setpoint yet: the motors hold
            return
        if self.mode == MODE_ACTUATOR:
            torque = sp.torque.tolist()
        else:
            torque = self.rate.update(rate, self.rate_sp, accel, self.rate_dt)
            torque[2] = self.yaw_filter.apply(torque[2])
        self.torque_sp = torque
        u, self.unallocated = self.mixer.allocate(torque, self.thrust_sp)
        self.rate.set_saturation(self.unallocated)
        st = self.stats
        st['ticks'] += 1
        if sum(x * x for x in self.unallocated) > 1e-6:
            st['torque_saturated'] += 1
        if min(u) <= 1e-9 or max(u) >= 1.0 - 1e-9:
            st['motor_saturated'] += 1
        tmax = self.mixer.rotor_thrust_max
        self.rotor_cmd = [x * tmax for x in u]

    def step(self, dt, R_enu_flu, omega_flu):
        """Advance ``dt`` [s] with the true subplane state; returns its thrust and torque.

        Parameters
        ----------
        dt : float, > 0 [s] (the plant's physics step)
        R_enu_flu : (3, 3) true subplane attitude, FLU -> ENU, at the start of the step
        omega_flu : (3,) true subplane angular velocity [rad/s; subplane FLU]

        Returns
        -------
        thrust : float, collective thrust along subplane +z [N]
        torque : (3,) torque [N m; subplane FLU]
        """
        t_end = self.t + dt
        while self.next_tick <= self.t + 1e-12:
            self._tick(R_enu_flu, omega_flu)
            self.ticks += 1
            self.next_tick = self.t0 + self.ticks * self.rate_dt
        a = 1.0 - math.exp(-dt / self.tau_motor) if self.tau_motor > 0.0 else 1.0
        tmax = self.mixer.rotor_thrust_max
        self.rotor_thrust = [min(max(x + a * (c - x), 0.0), tmax)
                             for x, c in zip(self.rotor_thrust, self.rotor_cmd)]
        self.t = t_end
        thrust, torque_frd = self.mixer.forward(self.rotor_thrust)
        return thrust, frames.vec_frd_to_flu(torque_frd)
