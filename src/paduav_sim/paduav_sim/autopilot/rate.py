"""PX4's multicopter rate loop: PID with feed-forward, integrator limits and anti-windup.

Sources (PX4-Autopilot):

- ``src/lib/rate_control/rate_control.cpp`` (``RateControl::update``/``updateIntegral``):
  ``torque = P e + I_int - D omega_dot + FF omega_sp`` with ``e = omega_sp - omega``; the
  integrator is not moved further into a direction the allocator reports as saturated, is
  weighted by ``i_factor = max(0, 1 - (e / 400 deg/s)^2)`` and clipped to +-MC_*_INT_LIM.
- ``src/modules/mc_rate_control/MulticopterRateControl.cpp``: gains are ``K * (P, I, D)``
  (MC_*RATE_K times MC_*RATE_P/I/D), the D term acts on the filtered angular acceleration
  (``vehicle_angular_velocity.xyz_derivative``, IMU_DGYRO_CUTOFF), the saturation flags come
  from ``control_allocator_status.unallocated_torque``, the integrator is reset while
  disarmed, and the yaw torque is low-passed at MC_YAW_TQ_CUTOFF.

Units as in the firmware: rates in rad/s (FRD), torque normalised to [-1, 1] (one unit is the
allocator's full-scale torque, :attr:`QuadXMixer.torque_per_unit`).
"""

import math

import numpy as np

from .filters import LowPass1p

_I_FACTOR_RATE = math.radians(400.0)


class RateControl:
    """Rate PID of one flight controller.

    Parameters
    ----------
    p, i, d, ff : (3,) gains (already multiplied by MC_*RATE_K for p, i, d)
    int_lim : (3,) integrator limits [normalised torque]
    """

    def __init__(self, p, i, d, ff, int_lim):
        self.set_gains(p, i, d, ff, int_lim)
        self.reset()

    def set_gains(self, p, i, d, ff, int_lim):
        """Set the PID, feed-forward gains and integrator limits ((3,) each)."""
        self.p, self.i, self.d, self.ff, self.int_lim = (
            [float(x) for x in np.asarray(g, dtype=float).reshape(3)]
            for g in (p, i, d, ff, int_lim))

    def reset(self):
        """Zero the integrator and the saturation flags (disarmed)."""
        self.integral = [0.0, 0.0, 0.0]
        self.saturation = [0, 0, 0]     # +1 / -1: allocator saturated in that direction

    def set_saturation(self, unallocated):
        """Saturation flags from the allocator's unallocated torque (3,) [normalised]."""
        self.saturation = [1 if x > _FLT_EPS else (-1 if x < -_FLT_EPS else 0)
                           for x in unallocated]

    def update(self, rate, rate_sp, angular_accel, dt, landed=False):
        """Normalised torque (list of 3) [FRD] for the measured ``rate`` and ``rate_sp``.

        ``angular_accel`` (3,) [rad/s^2] feeds the D term; ``dt`` [s] the integrator, which is
        updated after the output is formed (as in the firmware) and not while ``landed``.
        """
        torque = []
        for k in range(3):
            sp = float(rate_sp[k])
            err = sp - float(rate[k])
            torque.append(self.p[k] * err + self.integral[k] - self.d[k] * float(angular_accel[k])
                          + self.ff[k] * sp)
            if landed:
                continue
            sat = self.saturation[k]
            if sat > 0:
                err = min(err, 0.0)
            elif sat < 0:
                err = max(err, 0.0)
            f = err / _I_FACTOR_RATE
            i_factor = max(0.0, 1.0 - f * f)
            new = self.integral[k] + i_factor * self.i[k] * err * dt
            if math.isfinite(new):
                self.integral[k] = min(max(new, -self.int_lim[k]), self.int_lim[k])
        return torque


_FLT_EPS = 1.1920929e-07


class YawTorqueFilter:
    """MC_YAW_TQ_CUTOFF low-pass of the yaw torque (0 Hz: pass-through)."""

    def __init__(self, cutoff_hz, sample_hz):
        self.lpf = LowPass1p(cutoff_hz, sample_hz) if cutoff_hz > 0.0 else None

    def reset(self, value=0.0):
        """Restart at ``value``."""
        if self.lpf is not None:
            self.lpf.reset(value)

    def apply(self, value):
        """Filtered yaw torque."""
        return value if self.lpf is None else self.lpf.apply(value)
