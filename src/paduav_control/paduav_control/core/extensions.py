"""The controller extensions beyond the paper applied as their options say (``control:``).

One step of the chain with the extensions (docs/conventions.md, "Beyond the paper"), each
function the one place where its option is read, called by both callers of the chain: the
headless :class:`paduav_control.core.controller.PaduavController` and the ROS nodes that own
each part of it (docs/node_stack.md, "Extensions beyond the paper"):

- :func:`commanded_force` (attitude controller): the body force Algorithm 1 receives, ``F0``
  or, with ``force_management``, :func:`~paduav_control.core.force_management.manage_force`;
  and the attitude error angle the integral's anti-windup needs;
- :func:`commanded_thrust` (joint trackers): a subplane's thrust, with ``thrust_projection``
  :func:`~paduav_control.core.force_management.project_thrust`;
- :func:`torque_joint_angles` (attitude controller): the joint angles eq. 63 maps the body
  torque at, the measured ones with ``torque_at_measured_joints`` (``torque_priority`` is a
  limit of the thrust allocator, set where the chain is built:
  :class:`~paduav_control.core.controller.PaduavController`);
- :func:`integral_hold` (position controller): whether the integral of this step is frozen
  (:meth:`~paduav_control.core.integral.PositionIntegral.update` ``hold``): the thrust was
  saturated or the attitude error exceeds ``integral_hold_error``.

Pure functions of floats (no numpy: the headless step's budget); ``options`` is a
:class:`~paduav_control.core.options.ControlOptions`.
"""

from .force_management import attitude_error_angle, manage_force, project_thrust


def commanded_force(options, F0, R, R0d, need_error=True):
    """The body force given to Algorithm 1 and the attitude error angle.

    Parameters
    ----------
    options : ControlOptions
    F0 : 3-sequence, desired force in the desired body frame R_0,d [N] (eqs. 31-35)
    R : 9-sequence, measured (delayed) body-to-world rotation, row-major
    R0d : 9-sequence, desired body-to-world rotation R_0,d, row-major
    need_error : bool, compute the error angle also when force management is off (the
        integral's anti-windup needs it); False gives 0.0 then

    Returns
    -------
    F0_cmd : 3-sequence [N]: ``F0`` itself (force management off) or the force projected onto
        the measured body x-z plane and tapered (measured body frame)
    scale : float, the taper s(e) [-] (1.0 when force management is off)
    e : float, attitude error angle ``angle(R^T R_0,d)`` [rad] in [0, pi]
    """
    if options.force_management:
        return manage_force(F0, R, R0d, options.force_taper_start, options.force_taper_end,
                            options.force_taper_min)
    return F0, 1.0, (attitude_error_angle(R, R0d) if need_error else 0.0)


def commanded_thrust(options, T, beta, beta_d):
    """The thrust of one subplane [N]: ``T``, with ``thrust_projection`` ``T cos(beta - beta_d)``.

    ``beta`` is the measured (delayed) joint angle, ``beta_d`` Algorithm 1's [rad]; clipped at
    0 beyond 90 deg (:func:`~paduav_control.core.force_management.project_thrust`).
    """
    return project_thrust(T, beta, beta_d) if options.thrust_projection else T


def integral_hold(options, thrust_saturated, attitude_error):
    """True when the position integral is frozen this step (conditional integration).

    Parameters
    ----------
    options : ControlOptions
    thrust_saturated : bool, a subplane thrust was clipped at T_max in Algorithm 1
    attitude_error : float, attitude error angle of the step [rad] (:func:`commanded_force`)
    """
    return bool(thrust_saturated) or attitude_error > options.integral_hold_error


def torque_joint_angles(options, beta):
    """The joint angles eq. 63 maps the body torque at (None: Algorithm 1's beta_d, the paper).

    ``beta`` (the measured, delayed joint angles [rad]) with ``torque_at_measured_joints``.
    """
    return beta if options.torque_at_measured_joints else None
