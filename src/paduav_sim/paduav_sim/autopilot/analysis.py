"""Linear single-axis model of a subplane autopilot's attitude and rate loops, for tuning.

One axis of the hinged vehicle as one autopilot sees it: inertia ``J`` [kg m^2] (its share of
the whole body about that axis: 0.026 or 0.235 kg m^2 for the roll and yaw axes of the PADUAV,
level or vertical), full-scale torque ``U`` [N m per normalised unit], PX4's attitude P
``k_a`` [1/s] and rate PID ``k_p, k_i, k_d`` (normalised units), a first-order motor lag
``tau_m`` [s] and optionally the yaw torque low-pass at ``f_lpf`` [Hz]:

    theta' = omega,   J omega' = m,   tau_m m' = u - m   (or through the low-pass first),
    u = U (k_p (k_a (theta_d - theta) - omega) + I - k_d omega'),
    I' = k_i (k_a (theta_d - theta) - omega).

:func:`axis_poles` returns the closed-loop poles (continuous time; the 1 kHz sampling and the
40 Hz gyro filter add a little lag on top) and :func:`axis_damping` the smallest damping ratio
among them, the figure used in docs/deploy_path.md to choose the ``hinged`` tune.
"""

import math

import numpy as np


def axis_poles(J, U, k_a, k_p, k_i, k_d, tau_m=0.03, f_lpf=0.0):
    """Closed-loop poles [1/s] of the single-axis model (see the module docstring)."""
    n = 5 if f_lpf > 0.0 else 4      # theta, omega, m, I (, filtered u)
    A = np.zeros((n, n))
    A[0, 1] = 1.0
    A[1, 2] = 1.0 / J
    cu = np.zeros(n)                 # u as a row over the states (D term on omega' = m / J)
    cu[0], cu[1], cu[2], cu[3] = -U * k_p * k_a, -U * k_p, -U * k_d / J, U
    if f_lpf > 0.0:
        wc = 2.0 * math.pi * f_lpf
        A[4, :] = wc * cu
        A[4, 4] -= wc
        A[2, 4], A[2, 2] = 1.0 / tau_m, -1.0 / tau_m
    else:
        A[2, :] = cu / tau_m
        A[2, 2] -= 1.0 / tau_m
    A[3, 0], A[3, 1] = -k_i * k_a, -k_i
    return np.linalg.eigvals(A)


def axis_damping(J, U, k_a, k_p, k_i, k_d, tau_m=0.03, f_lpf=0.0):
    """Smallest damping ratio ``-Re(s) / |s|`` of the closed-loop poles (< 0: unstable)."""
    return min(-s.real / abs(s) for s in axis_poles(J, U, k_a, k_p, k_i, k_d, tau_m, f_lpf)
               if abs(s) > 1e-9)
