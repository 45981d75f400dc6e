"""The joint loop design (core.joint_design): exact sampled model, margins, envelope design."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from paduav_control.core import joint_design as jd
from paduav_control.core.params import load_params

J_YY = 0.021          # kg m^2, Table 1
T = 0.005             # s, 200 Hz
ENVELOPE = jd.Envelope(J_YY, T, max_delay=0.02, max_lag=0.05)
DESIGN = (0.8203125, 0.2625)    # k_p_beta, k_d_beta of design_gains(ENVELOPE, PM >= 30): w_n 6.25
MIN_PM = 30.0                   # deg, the design's phase margin floor (docs/conventions.md)


@pytest.mark.parametrize('lag', [0.0, 0.001, 0.03, 0.05, 0.2])
def test_closed_form_discretisation_is_the_matrix_exponential(lag):
    a, b = jd.plant_matrices(J_YY, T, lag)
    if lag == 0.0:
        ac = np.array([[0.0, 1.0], [0.0, 0.0]])
        bc = np.array([0.0, 1.0 / J_YY])
    else:
        ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / J_YY], [0.0, 0.0, -1.0 / lag]])
        bc = np.array([0.0, 0.0, 1.0 / lag])
    n = ac.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = ac * T, bc * T
    e = expm(aug)
    np.testing.assert_allclose(a, e[:n, :n], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(b, e[:n, n], rtol=1e-10, atol=1e-14)


def test_no_delay_no_lag_poles_closed_form():
    # k_p = 0: poles 1 (angle integrator) and 1 - k_d T / J (the sampled rate loop)
    assert abs(jd.spectral_radius(0.0, 15.0, 0.05, 0.01) - 2.0) < 1e-12
    assert abs(jd.spectral_radius(0.0, 2.5, 0.05, 0.01) - 1.0) < 1e-12


def test_closed_loop_matches_a_step_by_step_simulation():
    # the closed-loop matrix is the same recursion as running plant, delay line and PD
    k_p, k_d, lag, d_a, d_r = 0.7, 0.2, 0.02, 3, 1
    a, b = jd.plant_matrices(J_YY, T, lag)
    x = np.array([0.3, -0.5, 0.1])
    hist = [x[:2].copy()] * 5
    m = jd.closed_loop_matrix(k_p, k_d, J_YY, T, lag, d_a, d_r)
    s = np.concatenate([x, np.tile(x[:2], 3)])
    for _ in range(200):
        meas_b, meas_r = hist[-1 - d_a][0], hist[-1 - d_r][1]
        x = a @ x + b * (-k_p * meas_b - k_d * meas_r)
        hist.append(x[:2].copy())
        s = m @ s
    np.testing.assert_allclose(s[:3], x, rtol=1e-9, atol=1e-12)


def test_the_paper_gains_are_unstable_in_the_envelope():
    # k_d_beta = 2 (config before this design): stable only at small delay and no lag
    assert jd.spectral_radius(2.0, 2.0, J_YY, T, 0.0, 2, 2) < 1.0
    assert jd.spectral_radius(2.0, 2.0, J_YY, T, 0.0, 4, 4) > 1.0
    assert jd.spectral_radius(2.0, 2.0, J_YY, T, 0.03, 2, 2) > 1.0
    assert jd.spectral_radius(2.0, 2.0, J_YY, T, 0.05, 4, 4) > 1.0


def test_gain_margin_is_where_the_eigenvalues_reach_the_unit_circle():
    # two independent computations: frequency response (margins) and eigenvalues
    for k_p, k_d, lag, d in ((*DESIGN, 0.05, 4), (*DESIGN, 0.0, 2), (0.8, 0.3, 0.02, 3)):
        m = jd.margins(k_p, k_d, J_YY, T, lag, d, d)
        assert m.spectral_radius < 1.0 and math.isfinite(m.gain_margin)
        g = m.gain_margin
        assert jd.spectral_radius(g * 0.999 * k_p, g * 0.999 * k_d, J_YY, T, lag, d, d) < 1.0
        assert jd.spectral_radius(g * 1.001 * k_p, g * 1.001 * k_d, J_YY, T, lag, d, d) > 1.0


def test_delay_margin_is_consistent_with_the_eigenvalues():
    # the phase margin read as extra pure delay: stable with one period less than the margin
    k_p, k_d = DESIGN
    m = jd.margins(k_p, k_d, J_YY, T, 0.05, 4, 4)
    extra = int(m.delay_margin / T)
    assert jd.spectral_radius(k_p, k_d, J_YY, T, 0.05, 4 + extra - 1, 4 + extra - 1) < 1.0
    assert jd.spectral_radius(k_p, k_d, J_YY, T, 0.05, 4 + extra + 2, 4 + extra + 2) > 1.0


def test_designed_gains_have_the_stated_margins_over_the_envelope():
    # docs/conventions.md "Joint loop design": GM >= 2 (6 dB), PM >= 30 deg, delays 0..0.02 s,
    # rotor lag 0..0.05 s; stated there: GM 3.1, PM 30.5 deg, delay margin 0.047 s
    w = jd.worst_margins(*DESIGN, ENVELOPE)
    assert w.spectral_radius < 1.0
    assert w.gain_margin >= 3.0
    assert w.phase_margin_deg >= MIN_PM
    assert w.delay_margin >= 0.045
    # at the paper's 0.01 s joint delay with no rotor lag: GM 9.7, PM 67 deg
    paper = jd.margins(*DESIGN, J_YY, T, 0.0, 2, 2)
    assert paper.gain_margin >= 9.0 and paper.phase_margin_deg >= 65.0
    # and different delays on the angle and rate streams at the envelope's edge
    for d_a, d_r in ((0, 4), (4, 0), (4, 2)):
        assert jd.spectral_radius(*DESIGN, J_YY, T, 0.05, d_a, d_r) < 1.0


def test_design_gains_picks_the_fastest_bandwidth_meeting_the_margins():
    k_p, k_d, wn, m = jd.design_gains(ENVELOPE, min_phase_margin_deg=MIN_PM,
                                      bandwidths=np.arange(5.0, 7.51, 0.25))
    assert (k_p, k_d) == pytest.approx(DESIGN)
    assert wn == 6.25 and m.phase_margin_deg >= MIN_PM
    faster = jd.worst_margins(J_YY * 6.5 ** 2, 2.0 * J_YY * 6.5, ENVELOPE)
    assert faster.phase_margin_deg < MIN_PM
    # the shipped joint gains are this design
    g = load_params().gains
    assert (g.k_p_beta, g.k_d_beta) == pytest.approx(DESIGN)
    with pytest.raises(ValueError):
        jd.design_gains(ENVELOPE, min_phase_margin_deg=89.0, bandwidths=[3.0, 4.0])


def test_delay_steps_rounds_up_to_whole_periods():
    assert jd.delay_steps(0.01, 0.005) == 2
    assert jd.delay_steps(0.0101, 0.005) == 3
    assert jd.delay_steps(0.0, 0.005) == 0
    with pytest.raises(ValueError):
        jd.delay_steps(-0.1, 0.005)


def test_shipped_roll_gains_keep_their_margins():
    # docs/conventions.md "Attitude gains": the roll axis is the joint loop's model (an inertia
    # behind the rotor lag and the attitude delays); the shipped gains are design_gains on the
    # normalised axis (J = 1) at PM >= 30 deg, both poles at -6.25 1/s; pitch and yaw, whose
    # torque follows the joints, stay at -2.5 1/s with PM >= 55 deg
    g = load_params().gains
    unit = jd.Envelope(1.0, T, max_delay=0.02, max_lag=0.05)
    k_p, k_d, wn, _ = jd.design_gains(unit, min_phase_margin_deg=MIN_PM,
                                      bandwidths=np.arange(3.0, 8.01, 0.25))
    assert (g.k_xi_roll, g.k_omega_roll) == pytest.approx((k_p, k_d)) and wn == 6.25
    w = jd.worst_margins(g.k_xi_roll, g.k_omega_roll, unit)
    assert w.spectral_radius < 1.0 and w.gain_margin >= 3.0
    assert w.phase_margin_deg >= MIN_PM and w.delay_margin >= 0.045
    assert (g.k_xi, g.k_omega) == pytest.approx((2.5 ** 2, 2.0 * 2.5))
    w = jd.worst_margins(g.k_xi, g.k_omega, unit)
    assert w.spectral_radius < 1.0 and w.gain_margin >= 8.5
    assert w.phase_margin_deg >= 55.0 and w.delay_margin >= 0.19
