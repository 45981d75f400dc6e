"""Joint angle trackers (eq. 64): ``tau_iy = -k_p,beta e_beta_i - k_d,beta e_beta_dot_i``.

``e_beta_i = wrap(beta_i - beta_i,d)`` to [-pi, pi): the allocation's beta_d is unwrapped
(continuous, may leave [-pi, pi)) while a measured joint angle may be wrapped; the passive joint
has no stop, so angles 2 pi apart are the same configuration and the wrapped difference is the
right error. ``e_beta_dot_i = beta_dot_i - beta_dot_i,d``. Positive ``tau_iy`` accelerates
``beta_i`` (generalised force on beta_i, docs/conventions.md).
"""

import numpy as np

from .errors import finite_float, finite_floats
from .so3 import wrap_pi

_NAMES = ('beta', 'beta_dot', 'beta_d', 'beta_dot_d')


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

    def torque(self, beta, beta_dot, beta_d, beta_dot_d):
        """``tau_iy = -k_p,beta wrap(beta_i - beta_i,d) - k_d,beta (beta_dot_i - beta_dot_i,d)``.

        Eq. 64 for one joint, on floats [rad, rad/s]; returns the joint torque [N m].
        """
        return (-self.k_p_beta * wrap_pi(beta - beta_d)
                - self.k_d_beta * (beta_dot - beta_dot_d))

    def update(self, beta, beta_dot, beta_d, beta_dot_d):
        """Joint torque(s) tau_y [N m] (eq. 64).

        Scalars give a float; sequences (e.g. (2,) for both joints) give an ndarray.

        Raises
        ------
        InvalidInput
            On a NaN/Inf input.
        """
        if np.ndim(beta) == 0:
            vals = [finite_float(name, x) for name, x in zip(_NAMES, (beta, beta_dot, beta_d,
                                                                     beta_dot_d))]
            return self.torque(*vals)
        n = np.size(beta)
        cols = [finite_floats(name, np.ravel(x), n)
                for name, x in zip(_NAMES, (beta, beta_dot, beta_d, beta_dot_d))]
        return np.array([self.torque(*v) for v in zip(*cols)])
