"""Joint angle trackers (eq. 64): ``tau_iy = -k_p,beta e_beta_i - k_d,beta e_beta_dot_i``.

``e_beta_i = wrap(beta_i - beta_i,d)`` to [-pi, pi): the allocation's beta_d is unwrapped
(continuous, may leave [-pi, pi)) while a measured joint angle may be wrapped; the passive joint
has no stop, so angles 2 pi apart are the same configuration and the wrapped difference is the
right error. ``e_beta_dot_i = beta_dot_i - beta_dot_i,d``. Positive ``tau_iy`` accelerates
``beta_i`` (generalised force on beta_i, docs/conventions.md).
"""

import math

import numpy as np

from .errors import check_finite

_PI = math.pi
_TWO_PI = 2.0 * math.pi


class JointTracker:
    """PD joint tracker of eq. 64.

    Parameters
    ----------
    k_p_beta : float, angle gain [N m / rad] > 0
    k_d_beta : float, rate gain [N m s / rad] > 0
    """

    def __init__(self, k_p_beta, k_d_beta):
        self.set_gains(k_p_beta, k_d_beta)

    def set_gains(self, k_p_beta, k_d_beta):
        """Set the gains (both > 0)."""
        k_p_beta, k_d_beta = float(k_p_beta), float(k_d_beta)
        if not (k_p_beta > 0.0 and k_d_beta > 0.0):
            raise ValueError('joint gains must be finite and > 0')
        self.k_p_beta = k_p_beta
        self.k_d_beta = k_d_beta

    def update_one(self, beta, beta_dot, beta_d, beta_dot_d):
        """Joint torque tau_iy [N m] of one joint (floats, no checks: hot path)."""
        e = (beta - beta_d + _PI) % _TWO_PI - _PI
        return -self.k_p_beta * e - self.k_d_beta * (beta_dot - beta_dot_d)

    def update(self, beta, beta_dot, beta_d, beta_dot_d):
        """Joint torque(s) tau_y [N m] (eq. 64).

        Scalars give a float; sequences (e.g. (2,) for both joints) give an ndarray.

        Raises
        ------
        InvalidInput
            On a NaN/Inf input.
        """
        if np.ndim(beta) == 0:
            vals = [float(beta), float(beta_dot), float(beta_d), float(beta_dot_d)]
            check_finite('joint tracker inputs', vals)
            return self.update_one(*vals)
        b, bd = np.asarray(beta, float), np.asarray(beta_dot, float)
        r, rd = np.asarray(beta_d, float), np.asarray(beta_dot_d, float)
        check_finite('joint tracker inputs', np.concatenate([b, bd, r, rd]).tolist())
        return np.array([self.update_one(*v) for v in zip(b, bd, r, rd)])
