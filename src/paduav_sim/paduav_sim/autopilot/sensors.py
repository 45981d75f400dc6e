"""The flight controller's own sensors: noisy, biased gyro and attitude estimate (FRD/NED).

A subplane's autopilot does not see the body odometry: it has its own IMU and estimator.

- Gyro, sampled at the rate-loop rate: ``omega_frd + b + n`` with ``b`` the residual bias
  (``sensors.gyro_bias``, what the estimator has not removed) and ``n`` white
  (``sensors.gyro_noise``), then PX4's 2-pole low-pass at IMU_GYRO_CUTOFF; the D term's
  angular acceleration is the sample-to-sample difference of the unfiltered gyro low-passed at
  IMU_DGYRO_CUTOFF (``src/modules/sensors/vehicle_angular_velocity/VehicleAngularVelocity.cpp``).
- Attitude estimate, at the attitude-loop rate: ``q_est = Rz_ned(psi_off) q_true exp(n)``: the
  estimator's heading differs from the true (ROS world) heading by ``sensors.heading_offset``
  (a magnetometer or EKF yaw that does not agree with the motion-capture / odometry frame),
  ``n`` white per body axis (``sensors.attitude_noise``).

Frame conversions are the bridge's (:mod:`paduav_control.bridge.frames`): the model receives the
true subplane attitude FLU -> ENU and rate in FLU, as the plant has them.
"""

import math

import numpy as np

from paduav_control.bridge import frames
from paduav_control.core import so3

from .filters import LowPass2p


class SensorModel:
    """Gyro and attitude estimate of one flight controller.

    Parameters
    ----------
    sensors : paduav_sim.autopilot.params.SensorParams
    rate_hz : gyro sample rate [Hz] (the rate loop's)
    rng : numpy.random.Generator
    index : 1 or 2, which subplane's bias and heading offset apply
    """

    def __init__(self, sensors, rate_hz, rng, index=1):
        self.cfg = sensors
        self.rng = rng
        self.dt = 1.0 / rate_hz
        self.gyro_lpf = LowPass2p(sensors.gyro_cutoff_hz, rate_hz)
        self.dgyro_lpf = LowPass2p(sensors.dgyro_cutoff_hz, rate_hz)
        h = 0.5 * float(sensors.heading_offset[index - 1])
        self.q_heading = np.array([0.0, 0.0, math.sin(h), math.cos(h)])
        self.bias = np.asarray(sensors.gyro_bias, dtype=float)[3 * (index - 1):3 * index]
        self.reset(np.zeros(3))

    def reset(self, omega_frd):
        """Start the filters at the rate ``omega_frd`` (3,) [rad/s]."""
        self.gyro_lpf.reset(omega_frd)
        self.dgyro_lpf.reset([0.0, 0.0, 0.0])
        self.prev_raw = None

    def gyro(self, omega_flu):
        """One gyro sample: filtered rate and angular acceleration, lists of 3 [FRD]."""
        raw = (frames.vec_flu_to_frd(omega_flu) + self.bias).tolist()
        if self.cfg.gyro_noise > 0.0:
            raw = [r + n for r, n in zip(raw, self.rng.normal(0.0, self.cfg.gyro_noise, 3))]
        prev = raw if self.prev_raw is None else self.prev_raw
        self.prev_raw = raw
        rate = self.gyro_lpf.apply(raw)
        accel = self.dgyro_lpf.apply([(r - q) / self.dt for r, q in zip(raw, prev)])
        return rate, accel

    def attitude(self, R_enu_flu):
        """Attitude estimate FRD -> NED (x, y, z, w) of the true rotation ``R_enu_flu`` (3, 3)."""
        q_true = frames.quat_enu_flu_to_ned_frd(so3.matrix_to_quat(R_enu_flu))
        q = frames.quat_multiply(self.q_heading, q_true)
        if self.cfg.attitude_noise > 0.0:
            n = self.rng.normal(0.0, self.cfg.attitude_noise, 3)
            q = frames.quat_multiply(q, so3.matrix_to_quat(so3.exp_so3(n)))
        return frames.quat_normalize(q)
