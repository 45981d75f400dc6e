"""Position controller of the locked system (eqs. 30, 47, 55).

``F_ext,d = m_L (p_ddot_d - K_p e_p - K_v e_v)`` with ``e_p = p - p_d`` and ``e_v = v - v_d``
(world ENU). The result is the desired NET force on the vehicle; gravity is NOT included here.
The allocation adds it once: ``F_nograv = F_ext,d + m_L g e3`` is the force the rotors must
produce (docs/conventions.md). The paper's eq. 55 prints ``m_L(-k_p p_e - k_v p_e_dot + p_ddot)``
with ``p_e = p_d - p`` in Section 4 and ``p_e = p - p_d`` in Section 3; the signs were lost in
extraction and are fixed here by requiring a stable error dynamics
``e_ddot = -K_p e_p - K_v e_v`` (test: closed-loop double integrator converges).
"""

import numpy as np

from .errors import check_finite, finite_floats


def _diag3(k, name):
    try:
        vals = [float(k)] * 3
    except TypeError:
        vals = [float(c) for c in k]
        if len(vals) != 3:
            raise ValueError(f'{name}: expected a scalar or 3 values, got {k!r}')
    check_finite(name, vals)
    if min(vals) <= 0.0:
        raise ValueError(f'{name}: gains must be > 0, got {vals!r}')
    return tuple(vals)


class PositionController:
    """PD position controller with acceleration feed-forward (eqs. 30, 55).

    Parameters
    ----------
    mass : float
        Total mass m_L [kg] (eq. 47).
    k_p : float or (3,)
        Position gain K_p = diag(k_p) [1/s^2] (scaled by m_L).
    k_v : float or (3,)
        Velocity gain K_v = diag(k_v) [1/s].
    """

    def __init__(self, mass, k_p, k_v):
        self.mass = float(mass)
        if not self.mass > 0.0:
            raise ValueError(f'mass must be > 0, got {mass!r}')
        self.set_gains(k_p, k_v)

    def set_gains(self, k_p, k_v):
        """Set K_p [1/s^2] and K_v [1/s]: scalars or (3,) diagonals, all > 0."""
        self.k_p = _diag3(k_p, 'k_p')
        self.k_v = _diag3(k_v, 'k_v')

    def force(self, p, v, p_d, v_d, a_d):
        """``F_ext,d = m_L (a_d - K_p (p - p_d) - K_v (v - v_d))`` (eq. 55) on floats.

        Parameters
        ----------
        p, v : 3-sequences, position [m] and velocity [m/s] of the body centre [world]
        p_d, v_d, a_d : 3-sequences, reference position, velocity, acceleration [world]

        Returns
        -------
        3-tuple, desired net force [N, world, gravity not included]
        """
        m, kp, kv = self.mass, self.k_p, self.k_v
        return (m * (a_d[0] - kp[0] * (p[0] - p_d[0]) - kv[0] * (v[0] - v_d[0])),
                m * (a_d[1] - kp[1] * (p[1] - p_d[1]) - kv[1] * (v[1] - v_d[1])),
                m * (a_d[2] - kp[2] * (p[2] - p_d[2]) - kv[2] * (v[2] - v_d[2])))

    def update(self, p, v, ref):
        """Desired net force F_ext,d (3,) [N, world, gravity not included] (eq. 55).

        Parameters
        ----------
        p, v : (3,) position [m] and velocity [m/s] of the body centre [world]
        ref : FlatReference (uses ref.p, ref.v, ref.a)

        Raises
        ------
        InvalidInput
            On a NaN/Inf in the inputs.
        """
        return np.array(self.force(finite_floats('p', p, 3), finite_floats('v', v, 3),
                                   finite_floats('ref.p', ref.p, 3),
                                   finite_floats('ref.v', ref.v, 3),
                                   finite_floats('ref.a', ref.a, 3)))
