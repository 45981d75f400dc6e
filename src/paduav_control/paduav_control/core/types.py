"""State, reference and command types shared by the control core, the simulator and the nodes.

Every field states its unit and frame. Frames: world ENU, body FLU, subplane FLU
(see ``docs/conventions.md``). Quaternions are (x, y, z, w), body-to-world.
Arrays are ``numpy.ndarray`` of float64 with the shape given in the field comment.
"""

from dataclasses import dataclass, field

import numpy as np


def _vec(n):
    return field(default_factory=lambda: np.zeros(n))


def _quat_identity():
    return field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))


@dataclass
class BodyState:
    """Measured or true state of the PADUAV.

    Attributes
    ----------
    p : (3,) position of the body centre [m; world ENU]
    v : (3,) velocity of the body centre [m/s; world ENU]
    q : (4,) attitude quaternion (x, y, z, w) [body FLU -> world ENU]
    omega : (3,) angular velocity [rad/s; body FLU]
    beta : (2,) joint angles beta_1, beta_2 [rad; rotation of S_i about body +y]
    beta_dot : (2,) joint rates [rad/s]
    t : time stamp [s; sim or wall time of the measurement]
    """

    p: np.ndarray = _vec(3)
    v: np.ndarray = _vec(3)
    q: np.ndarray = _quat_identity()
    omega: np.ndarray = _vec(3)
    beta: np.ndarray = _vec(2)
    beta_dot: np.ndarray = _vec(2)
    t: float = 0.0


@dataclass
class FlatReference:
    """Flat-output reference y_1,d = (p_d, theta_d, psi_d) and derivatives (Problem 1).

    Attributes
    ----------
    p, v, a, j : (3,) position [m], velocity [m/s], acceleration [m/s^2], jerk [m/s^3]
        of the body centre [world ENU]
    theta, theta_dot, theta_ddot : pitch [rad], rate [rad/s], acceleration [rad/s^2] (ZYX)
    psi, psi_dot, psi_ddot : yaw [rad], rate [rad/s], acceleration [rad/s^2] (ZYX)
    t : time of the reference sample [s]
    """

    p: np.ndarray = _vec(3)
    v: np.ndarray = _vec(3)
    a: np.ndarray = _vec(3)
    j: np.ndarray = _vec(3)
    theta: float = 0.0
    theta_dot: float = 0.0
    theta_ddot: float = 0.0
    psi: float = 0.0
    psi_dot: float = 0.0
    psi_ddot: float = 0.0
    t: float = 0.0


@dataclass
class AttitudeSetpoint:
    """Output of the flatness-based allocation (eqs. 31-35) for the attitude controller.

    Attributes
    ----------
    q_d : (4,) desired body attitude R_0,d as quaternion (x, y, z, w) [body -> world]
    omega_d : (3,) desired angular velocity [rad/s; desired body frame]
    omega_dot_d : (3,) desired angular acceleration [rad/s^2; desired body frame]
    force_body : (3,) desired body force F0 = (F_x, 0, F_z) [N; body FLU]
    t : time [s]
    """

    q_d: np.ndarray = _quat_identity()
    omega_d: np.ndarray = _vec(3)
    omega_dot_d: np.ndarray = _vec(3)
    force_body: np.ndarray = _vec(3)
    t: float = 0.0


@dataclass
class SubplaneCommand:
    """Command for one quadrotor (subplane).

    Attributes
    ----------
    subplane : 1 or 2
    thrust : collective thrust T_i along subplane +z [N], within [0, T_max]
    torque : (3,) torque tau_i = (tau_ix, tau_iy, tau_iz) [N m; subplane FLU]
    beta_d : desired joint angle [rad]
    beta_dot_d : desired joint rate [rad/s]
    q_d : (4,) desired subplane attitude R_0,d Ry(beta_d) (x, y, z, w) [subplane -> world]
    omega_d : (3,) desired subplane angular velocity [rad/s; subplane FLU]
    saturated : True when the thrust was clipped to [0, T_max]
    t : time [s]
    """

    subplane: int = 1
    thrust: float = 0.0
    torque: np.ndarray = _vec(3)
    beta_d: float = 0.0
    beta_dot_d: float = 0.0
    q_d: np.ndarray = _quat_identity()
    omega_d: np.ndarray = _vec(3)
    saturated: bool = False
    t: float = 0.0


@dataclass
class AllocationStatus:
    """What the thrust allocation made of one step: the position integral's anti-windup input.

    Attributes
    ----------
    thrust_saturated : True when a subplane thrust was clipped at T_max (Algorithm 1)
    attitude_error : angle of R^T R_0,d [rad], in [0, pi] (R measured, R_0,d desired)
    force_scale : the force management's taper s(e) [-], in [0, 1] (1 when it is off)
    t : time [s]
    """

    thrust_saturated: bool = False
    attitude_error: float = 0.0
    force_scale: float = 1.0
    t: float = 0.0
