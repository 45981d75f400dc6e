"""Discrete-time stability of the joint tracker (eq. 64) under the configured delay.

The isolated joint loop is J_iyy * lambda_dot = tau_iy with beta_dot = lambda (body not
rotating), sampled with a zero-order hold at the control rate, the measurement delayed by
``delays.joint_angle`` (a whole number of control periods). The closed loop is linear, so its
spectral radius decides stability exactly. This pins why config/paduav.yaml departs from
Table 2's k_d_beta = 5.0.
"""

import numpy as np

from paduav_control.core.params import load_params


def joint_loop_spectral_radius(k_p, k_d, inertia, period, delay_steps):
    """Spectral radius of the sampled joint loop with a ``delay_steps`` measurement delay."""
    a = np.array([[1.0, period], [0.0, 1.0]])
    b = np.array([period * period / (2.0 * inertia), period / inertia])
    k = np.array([k_p, k_d])
    n = 2 * (delay_steps + 1)
    m = np.zeros((n, n))
    m[0:2, 0:2] = a
    m[0:2, 2 * delay_steps:2 * delay_steps + 2] -= np.outer(b, k)
    for i in range(1, delay_steps + 1):
        m[2 * i:2 * i + 2, 2 * (i - 1):2 * i] = np.eye(2)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def _config():
    params = load_params()
    sim = params.raw['sim']
    delays = params.raw['delays']
    period = 1.0 / float(sim['control_rate_hz'])
    steps = int(round(max(delays['joint_angle'], delays['joint_rate']) / period))
    return params, period, steps


def test_closed_form_double_integrator_without_delay():
    # GIVEN no delay and k_p = 0 WHEN the loop is sampled THEN the poles are 1 (the angle
    # integrator) and 1 - k_d T / J (the discrete rate loop), exactly.
    rho = joint_loop_spectral_radius(0.0, 15.0, 0.05, 0.01, 0)
    assert abs(rho - 2.0) < 1e-12
    rho = joint_loop_spectral_radius(0.0, 2.5, 0.05, 0.01, 0)
    assert abs(rho - 1.0) < 1e-12


def test_configured_joint_gains_are_stable_with_the_configured_delay():
    params, period, steps = _config()
    rho = joint_loop_spectral_radius(
        params.gains.k_p_beta, params.gains.k_d_beta,
        params.vehicle.inertia_subplane[1], period, steps)
    assert rho < 1.0, f'joint loop unstable: spectral radius {rho:.4f}'


def test_table2_rate_gain_is_destabilised_by_the_paper_delay():
    # Table 2's k_d_beta = 5.0 is stable without delay and unstable with the 0.01 s joint
    # delay of Section 5: the reason config/paduav.yaml uses 2.0.
    params, period, steps = _config()
    assert steps >= 1
    j_yy = params.vehicle.inertia_subplane[1]
    assert joint_loop_spectral_radius(2.0, 5.0, j_yy, period, 0) < 1.0
    assert joint_loop_spectral_radius(2.0, 5.0, j_yy, period, steps) > 1.0
