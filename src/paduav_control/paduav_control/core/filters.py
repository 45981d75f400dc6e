"""Small signal blocks on plain floats shared by the control core.

* :func:`lowpass_derivative`: the filtered derivative of the feed-forward rates (allocation:
  ``omega_d``, ``omega_dot_d``; thrust allocation: ``beta_dot_d``);
* :func:`clip_norm`, :func:`clip_abs`: the norm limit of the feed-forward and the per-axis
  torque limit, the latter reporting whether it clipped.
"""

import math


def lowpass_derivative(y_prev, dx, dt, tau):
    """First-order low pass of the finite difference ``dx / dt``.

    ``y = y_prev + alpha (dx / dt - y_prev)``, ``alpha = dt / (tau + dt)`` (the backward-Euler
    step of ``tau y_dot + y = x_dot``; ``tau = 0`` gives the raw difference).

    Parameters
    ----------
    y_prev : sequence of float, previous filtered derivative [unit of x / s]
    dx : sequence of float, change of x over the step [unit of x]
    dt : float, step [s], > 0
    tau : float, time constant [s], >= 0

    Returns
    -------
    tuple of float, same length as ``y_prev``
    """
    alpha = dt / (tau + dt)
    return tuple([y + alpha * (d / dt - y) for y, d in zip(y_prev, dx)])


def clip_norm(v, v_max):
    """The 3-vector ``v`` scaled down to the Euclidean norm ``v_max`` when longer."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n > v_max:
        k = v_max / n
        return (v[0] * k, v[1] * k, v[2] * k)
    return v


def clip_abs(v, v_max):
    """Each ``v[i]`` clipped to ``[-v_max[i], v_max[i]]``; returns ``(tuple, clipped)``.

    ``clipped`` is True when any entry was outside its limit.
    """
    out = []
    clipped = False
    for x, m in zip(v, v_max):
        if x > m:
            x, clipped = m, True
        elif x < -m:
            x, clipped = -m, True
        out.append(x)
    return tuple(out), clipped
