"""Discrete low-pass filters of the simulated flight controller, per axis on lists of floats.

- :class:`LowPass2p`: 2-pole Butterworth biquad, PX4's ``math::LowPassFilter2p``
  (``src/lib/mathlib/math/filter/LowPassFilter2p.hpp``) used for the gyro (IMU_GYRO_CUTOFF) and
  for the D-term's angular acceleration (IMU_DGYRO_CUTOFF); bilinear transform with
  pre-warping, unit DC gain, direct form II.
- :class:`LowPass1p`: first-order ``y += alpha (x - y)``, ``alpha = dt / (dt + 1 / (2 pi fc))``
  (PX4's ``AlphaFilter`` as MulticopterRateControl sets it for MC_YAW_TQ_CUTOFF).
"""

import math


class LowPass2p:
    """2-pole Butterworth low-pass at ``cutoff_hz`` sampled at ``sample_hz``, ``n`` axes.

    A cutoff at or above the Nyquist frequency (or <= 0) gives a pass-through, as in PX4.
    """

    def __init__(self, cutoff_hz, sample_hz, n=3):
        self.n = n
        self.passthrough = not (0.0 < cutoff_hz < 0.5 * sample_hz)
        if not self.passthrough:
            ohm = math.tan(math.pi * cutoff_hz / sample_hz)
            k = 2.0 * math.cos(math.pi / 4.0) * ohm
            c = 1.0 + k + ohm * ohm
            self.b0 = ohm * ohm / c
            self.b1 = 2.0 * self.b0
            self.b2 = self.b0
            self.a1 = 2.0 * (ohm * ohm - 1.0) / c
            self.a2 = (1.0 - k + ohm * ohm) / c
        self.reset([0.0] * n)

    def reset(self, value):
        """Set the state as if ``value`` (n floats) had been applied forever."""
        if self.passthrough:
            return
        g = 1.0 + self.a1 + self.a2
        self.d1 = [float(v) / g for v in value]
        self.d2 = list(self.d1)

    def apply(self, x):
        """Filter one sample (n floats); returns a list."""
        if self.passthrough:
            return [float(v) for v in x]
        out = []
        for k in range(self.n):
            d1, d2 = self.d1[k], self.d2[k]
            d0 = float(x[k]) - d1 * self.a1 - d2 * self.a2
            out.append(d0 * self.b0 + d1 * self.b1 + d2 * self.b2)
            self.d2[k] = d1
            self.d1[k] = d0
        return out


class LowPass1p:
    """First-order low-pass of one float at ``cutoff_hz`` sampled at ``sample_hz``."""

    def __init__(self, cutoff_hz, sample_hz):
        dt = 1.0 / sample_hz
        self.alpha = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        self.y = 0.0

    def reset(self, value):
        """Restart at ``value``."""
        self.y = float(value)

    def apply(self, x):
        """Filter one sample."""
        self.y = self.y + self.alpha * (x - self.y)
        return self.y
