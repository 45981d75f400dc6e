"""Feed-forward filtering and position-loop gains of config/profiles/hardware.yaml (issue 14).

docs/conventions.md, "Feed-forward filtering" and "Position loop gains": the allocation's
omega_d and omega_dot_d are two cascaded filtered differences of R_0,d, so measurement noise on
the position and velocity (which tilts R_0,d through the force) reaches the attitude torque
through their white-noise gain; and the position loop's error under a white disturbance force
has the variance ``S / (2 (k_p k_v - k_i))``.
"""

import math
import os

import numpy as np
import pytest
from scipy import linalg, signal

from paduav_control.core.allocation import AllocationMemory, FlatnessAllocator
from paduav_control.core.filters import lowpass_derivative
from paduav_control.core.params import load_params

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, '..', '..', '..'))
PROFILES = os.path.join(ROOT, 'config', 'profiles')
DT = 0.005          # s, the 200 Hz control period
M_L, G = 3.753, 9.81


def _stage(tau):
    """(b, a) of one filtered difference, written from its z transform (not from the code)."""
    alpha = DT / (tau + DT)
    return np.array([1.0, -1.0]) * alpha / DT, np.array([1.0, -(1.0 - alpha)])


def _cascade_gain(tau1, tau2, n=20000):
    """Sum of h^2 of the two cascaded stages (white-noise power gain) [1/s^4]."""
    h = np.zeros(n)
    h[0] = 1.0
    for tau in (tau1, tau2):
        h = signal.lfilter(*_stage(tau), h)
    return float(np.sum(h * h))


@pytest.mark.parametrize('tau', [0.0, 0.02, 0.05, 0.1])
def test_filtered_difference_noise_gain_closed_form(tau):
    # one stage: h_0 = alpha/dt, h_j = -(alpha/dt) alpha (1 - alpha)^(j-1):
    # sum h^2 = (alpha/dt)^2 * 2 / (2 - alpha)
    alpha = DT / (tau + DT)
    n = 5000
    h, y = [], (0.0,)
    x_prev = 0.0
    for k in range(n):            # impulse response of the control core's filter
        x = 1.0 if k == 0 else 0.0
        y = lowpass_derivative(y, (x - x_prev,), DT, tau)
        x_prev = x
        h.append(y[0])
    h = np.array(h)
    imp = np.zeros(n)
    imp[0] = 1.0
    np.testing.assert_allclose(h, signal.lfilter(*_stage(tau), imp), rtol=1e-12, atol=1e-9)
    assert np.sum(h * h) == pytest.approx((alpha / DT) ** 2 * 2.0 / (2.0 - alpha), rel=1e-9)


@pytest.mark.parametrize('taus', [(0.02, 0.02), (0.05, 0.1)])
@pytest.mark.parametrize('theta, axis', [(0.0, 0), (0.5 * math.pi, 2)])
def test_allocator_feedforward_noise_is_the_cascade_gain(taus, theta, axis):
    # hover force with white noise: the out-of-plane part (world y) tilts R_0,d by
    # sigma_F / (m g) per sample about body x at level, about body z at the vertical (the
    # in-plane part is made by the joints, R_0,d keeps its pitch theta); omega_dot_d (desired
    # body frame) on that axis has std sigma_theta * sqrt(cascade gain)
    tau1, tau2 = taus
    alloc = FlatnessAllocator(M_L, G, omega_filter_tau=tau1, omega_dot_filter_tau=tau2)
    rng = np.random.default_rng(7)
    sigma_f = 0.1                                   # N, about m k_v sigma_v (0.02 m/s)
    mem = AllocationMemory()
    out = []
    for k in range(6000):
        n = rng.normal(0.0, sigma_f, 3)
        _, _, mem = alloc.allocate((n[0], n[1], n[2]), theta, 0.0, mem, DT)
        if k >= 1000:
            out.append(mem.omega_dot_d)
    out = np.array(out)
    predicted = sigma_f / (M_L * G) * math.sqrt(_cascade_gain(tau1, tau2))
    assert np.std(out[:, axis]) == pytest.approx(predicted, rel=0.1)


def test_hardware_feedforward_filters_cut_the_torque_noise_tenfold():
    shipped = load_params().gains
    hw = load_params(os.path.join(PROFILES, 'hardware.yaml')).gains
    paper = load_params(os.path.join(PROFILES, 'paper.yaml')).gains
    assert (paper.omega_filter_tau, paper.omega_dot_filter_tau) == (0.02, 0.02)
    assert (shipped.omega_filter_tau, shipped.omega_dot_filter_tau) == \
        (hw.omega_filter_tau, hw.omega_dot_filter_tau)
    g0 = _cascade_gain(paper.omega_filter_tau, paper.omega_dot_filter_tau)
    g1 = _cascade_gain(hw.omega_filter_tau, hw.omega_dot_filter_tau)
    # torque noise M_zz sigma_theta sqrt(gain): sigma_theta = m sqrt((k_p s_p)^2 + (k_v s_v)^2)
    # / (m g) with the stressed noise (0.01 m, 0.02 m/s), M_zz = 0.472 kg m^2 at the vertical
    sigma_theta = math.hypot(1.2 * 0.01, 1.2 * 0.02) / G
    assert 0.472 * sigma_theta * math.sqrt(g0) > 2.0           # N m: the subplane limit
    assert math.sqrt(g0 / g1) > 10.0
    assert 0.472 * sigma_theta * math.sqrt(g1) < 0.3


def _error_variance(k_p, k_v, k_i, ratio=1.0):
    """Stationary variance of e for e''' + (k_v e'' + k_p e' + k_i e)/ratio = w/ratio, unit w.

    From the Lyapunov equation of the state (z, e, e') (independent of the closed form).
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                  [-k_i / ratio, -k_p / ratio, -k_v / ratio]])
    B = np.array([[0.0], [0.0], [1.0 / ratio]])
    P = linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(P[1, 1])


def test_hardware_position_gains_reject_the_force_noise_and_keep_the_routh_margin():
    hw = load_params(os.path.join(PROFILES, 'hardware.yaml'))
    paper = load_params(os.path.join(PROFILES, 'paper.yaml'))
    k_p, k_v = hw.gains.k_p, hw.gains.k_v
    k_i = hw.raw['control']['integral_gain']
    assert (paper.gains.k_p, paper.gains.k_v, paper.raw['control']['integral_gain']) == (
        1.2, 1.2, 0.0)
    # closed form: var = 1 / (2 (k_p k_v - k_i)) for a unit white disturbance acceleration
    for gains in ((k_p, k_v, k_i), (1.2, 1.2, 0.4)):
        assert _error_variance(*gains) == pytest.approx(
            1.0 / (2.0 * (gains[0] * gains[1] - gains[2])), rel=1e-9)
    assert math.sqrt(_error_variance(k_p, k_v, k_i) / _error_variance(1.2, 1.2, 0.4)) < 0.65
    # stable for a plant 10 % lighter to 30 % heavier than the model: k_i < k_v k_p / ratio
    for ratio in (0.9, 1.0, 1.1, 1.3):
        roots = np.roots([1.0, k_v / ratio, k_p / ratio, k_i / ratio])
        assert np.all(roots.real < 0.0) and k_i < k_v * k_p / ratio
    # the slowest pole is faster than Table 2's with the old integral (-0.37 1/s)
    assert max(np.roots([1.0, k_v, k_p, k_i]).real) < -0.6
