"""Position integral action with anti-windup (an extension beyond the paper's eq. 55).

The paper's position law ``F_ext,d = m_L (p_ddot_d - K_p e_p - K_v e_v)`` has no integral term,
so a constant force it does not model (an unknown payload ``dm``, a steady wind) leaves a
steady error ``e_p = dF / (m_L k_p)``: 2.46 m for a 30 % payload with Table 2's k_p. This
module adds ``F_i = -m_L k_i z`` with ``z_dot = e_p`` (world ENU), so that per axis the error
obeys ``e''' + k_v e'' + k_p e' + k_i e = 0``: stable (Routh) for ``k_i < k_v k_p``, and for
a plant heavier by a factor ``1 + d`` than the controller's model for ``k_i < k_v k_p / (1 + d)``
(docs/conventions.md, "Position integral action").

Anti-windup, three mechanisms:

- the integrand is clipped to ``+-error_clip`` [m] per axis (a large transient error does not
  charge the integrator faster than a small steady one);
- conditional integration: ``hold=True`` (the thrust is saturated or the attitude error is
  large, so the commanded force is not being produced) freezes ``z``;
- the bound: ``|m_L k_i z_j| <= force_max`` per axis, enforced on the state (clamping), so the
  integral force never exceeds ``force_max`` and recovers at once when the error reverses.
"""

from typing import NamedTuple

from .errors import check_finite

_ZERO3 = (0.0, 0.0, 0.0)


class IntegralMemory(NamedTuple):
    """Integrator state.

    Attributes
    ----------
    z : 3-tuple, integral of the position error [m s, world]
    clamped : bool, True when the last update hit the bound on some axis
    """

    z: tuple = _ZERO3
    clamped: bool = False


class PositionIntegral:
    """Integral of the position error with clipping, conditional integration and a bound.

    Parameters
    ----------
    mass : float, m_L [kg] (the controller's model) > 0
    k_i : float, integral gain [1/s^3] >= 0 (0 disables: the paper's law)
    force_max : float, bound of the integral force per world axis [N] > 0
    error_clip : float, clip of the integrand per axis [m] > 0
    """

    def __init__(self, mass, k_i, force_max, error_clip):
        self.mass = float(mass)
        if not self.mass > 0.0:
            raise ValueError(f'mass must be > 0, got {mass!r}')
        self.set_gains(k_i, force_max, error_clip)

    def set_gains(self, k_i, force_max, error_clip):
        """Set k_i [1/s^3] (>= 0), force_max [N] (> 0) and error_clip [m] (> 0)."""
        vals = [float(k_i), float(force_max), float(error_clip)]
        check_finite('integral gains', vals)
        if vals[0] < 0.0 or vals[1] <= 0.0 or vals[2] <= 0.0:
            raise ValueError('k_i must be >= 0, force_max and error_clip > 0')
        self.k_i, self.force_max, self.error_clip = vals
        # bound on z: |m k_i z| <= force_max (infinite when disabled: z stays 0 anyway)
        self._z_max = vals[1] / (self.mass * vals[0]) if vals[0] > 0.0 else 0.0

    @property
    def enabled(self):
        """True when k_i > 0."""
        return self.k_i > 0.0

    def force(self, memory):
        """Integral force ``-m_L k_i z`` (3-tuple) [N, world] of a memory."""
        c = -self.mass * self.k_i
        z = memory.z
        return (c * z[0], c * z[1], c * z[2])

    def update(self, memory, e_p, dt, hold=False):
        """Advance the integrator one step (pure: returns the new memory).

        Parameters
        ----------
        memory : IntegralMemory
        e_p : 3-sequence, position error p - p_d [m, world]
        dt : float, step [s] (<= 0 holds)
        hold : bool, conditional integration: True freezes z

        Returns
        -------
        IntegralMemory
        """
        if not self.enabled or hold or not dt > 0.0:
            return IntegralMemory(memory.z, False)
        clip, zmax = self.error_clip, self._z_max
        out = []
        clamped = False
        for zj, ej in zip(memory.z, e_p):
            ej = min(clip, max(-clip, float(ej)))
            zj = zj + ej * dt
            if zj > zmax:
                zj, clamped = zmax, True
            elif zj < -zmax:
                zj, clamped = -zmax, True
            out.append(zj)
        return IntegralMemory(tuple(out), clamped)
