"""Flat-output reference generators: analytic derivatives against finite differences."""

import math

import numpy as np
import pytest

from paduav_control.core import reference as rg


def fd(f, t, h=1e-5):
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2.0 * h)


@pytest.mark.parametrize('t', [0.3, 1.0, 2.5, 3.9, 4.0 + 1e-3, 7.7, 12.0])
def test_circle_derivatives(t):
    c = rg.Circle([0.5, -1.0, 2.0], 1.5, 10.0, t0=0.2, spinup=4.0)
    p, v, a, j = c(t)
    np.testing.assert_allclose(fd(lambda s: c(s)[0], t), v, atol=1e-6)
    np.testing.assert_allclose(fd(lambda s: c(s)[1], t), a, atol=1e-6)
    np.testing.assert_allclose(fd(lambda s: c(s)[2], t), j, atol=1e-5)
    assert np.linalg.norm(p[:2] - [0.5, -1.0]) == pytest.approx(1.5)
    assert p[2] == 2.0


def test_circle_starts_at_rest_then_full_speed():
    c = rg.Circle([0.0, 0.0, 1.0], 1.0, 20.0, spinup=4.0)
    p, v, a, j = c(0.0)
    np.testing.assert_allclose(p, [1.0, 0.0, 1.0])
    np.testing.assert_allclose(np.concatenate([v, a, j]), 0.0)
    _, v, a, _ = c(10.0)
    assert np.linalg.norm(v) == pytest.approx(2.0 * math.pi / 20.0)
    assert np.linalg.norm(a) == pytest.approx((2.0 * math.pi / 20.0) ** 2)


@pytest.mark.parametrize('t', [2.5, 5.0, 6.0, 9.9])
def test_pitch_ramp_derivatives_and_ends(t):
    r = rg.AngleRamp(0.0, math.pi / 2.0, 2.0, 8.0)
    th, thd, thdd = r(t)
    assert fd(lambda s: r(s)[0], t) == pytest.approx(thd, abs=1e-7)
    assert fd(lambda s: r(s)[1], t) == pytest.approx(thdd, abs=1e-6)
    assert r(0.0) == (0.0, 0.0, 0.0)
    assert r(10.0) == (math.pi / 2.0, 0.0, 0.0)
    assert r(6.0)[0] == pytest.approx(math.pi / 4.0)


def test_from_config_and_hold():
    traj = rg.from_config({
        'position': {'type': 'circle', 'center': [0, 0, 1], 'radius': 1.0, 'period': 20.0,
                     't0': 0.0, 'spinup': 0.0},
        'pitch': {'type': 'segments', 'start': 0.0,
                  'segments': [{'type': 'step', 'duration': 2.0, 'to': 1.0}]},
        'yaw': {'type': 'constant', 'value': 0.3}})
    ref = traj.sample(1.0)
    assert ref.t == 1.0 and ref.psi == 0.3 and ref.theta == pytest.approx(0.5)
    h = rg.hold([1.0, 2.0, 3.0], theta=0.2).sample(5.0)
    np.testing.assert_array_equal(h.p, [1.0, 2.0, 3.0])
    assert h.theta == 0.2 and not np.any(h.v) and not np.any(h.j)


def test_step_segment_is_the_paper_ramp_bit_for_bit():
    """Case 1's pitch (hold 2 s, step over 8 s) gives exactly AngleRamp's floats."""
    seg = rg.AngleProfile(rg.Segments(0.0, [('hold', 2.0), ('step', 8.0, math.pi / 2.0)]))
    ramp = rg.AngleRamp(0.0, math.pi / 2.0, 2.0, 8.0)
    for t in np.arange(0.0, 25.0, 0.005):
        assert seg(t) == ramp(t), t


def _check_profile(f, ts, tol=(1e-6, 1e-5, 1e-4)):
    """Each derivative returned by f(t) is the finite difference of the one before."""
    for t in ts:
        vals = f(t)
        for m in range(len(vals) - 1):
            d = fd(lambda s, m=m: f(s)[m], t)
            scale = 1.0 + np.max(np.abs(vals[m + 1]))
            np.testing.assert_allclose(d, vals[m + 1], atol=tol[min(m, 2)] * scale,
                                       err_msg=f't={t}, derivative {m + 1}')


SEGMENTS = rg.Segments(0.5, [('hold', 1.0), ('ramp', 4.0, 3.0, 1.0), ('step', 2.0, -1.0),
                             ('ramp', 3.0, 2.0, 1.5), ('hold', 0.5)])


def test_segments_derivatives_and_values():
    ts = [t for t in np.linspace(0.0, 12.0, 241) if all(abs(t - k) > 1e-3 for k in
                                                      (1.0, 2.0, 4.0, 5.0, 7.0, 8.5, 10.0))]
    _check_profile(SEGMENTS, ts)
    assert SEGMENTS(0.3) == (0.5, 0.0, 0.0, 0.0)
    assert SEGMENTS(5.0)[0] == pytest.approx(3.0) and SEGMENTS(7.0)[0] == pytest.approx(-1.0)
    assert SEGMENTS(20.0) == (2.0, 0.0, 0.0, 0.0)
    # the ramp's middle has the constant rate (to - from) / (T - blend)
    assert SEGMENTS(3.0)[1] == pytest.approx(2.5 / 3.0) and SEGMENTS(3.0)[2] == 0.0


def test_segments_are_continuous_up_to_the_acceleration_at_the_joints():
    for k in (1.0, 2.0, 4.0, 5.0, 7.0, 8.5, 10.0):
        a, b = np.array(SEGMENTS(k - 1e-9)), np.array(SEGMENTS(k + 1e-9))
        np.testing.assert_allclose(a[:3], b[:3], atol=1e-6)


def test_multi_turn_pitch():
    prof = rg.AngleProfile(rg.Segments(0.0, [('ramp', 10.0, 4.0 * math.pi, 2.0)]))
    assert prof(10.0)[0] == pytest.approx(4.0 * math.pi)
    _check_profile(prof, np.linspace(0.1, 9.9, 50))


@pytest.mark.parametrize('method', ['minimum_snap', 'minimum_jerk'])
def test_waypoints_through_points_within_limits_with_consistent_derivatives(method):
    pts = [[0, 0, 1, 0.0, 0.0], [1, 0, 1.5, 0.5, 0.0], [1, 1, 1.5, 1.5, 0.8],
           [0, 1, 1, 1.5, 1.6]]
    w = rg.WaypointTrajectory(pts, method, 1.0, 0.8, 1.0, 0.6, 0.9)
    knots = w.spline.times
    assert knots[0] == 1.0
    for k, p in zip(knots, pts):
        np.testing.assert_allclose(w.position(k)[0], p[:3], atol=1e-9)
        assert w.angle(0)(k)[0] == pytest.approx(p[3], abs=1e-9)
        assert w.angle(1)(k)[0] == pytest.approx(p[4], abs=1e-9)
    ts = np.linspace(knots[0] + 1e-3, knots[-1] - 1e-3, 400)
    vmax = max(np.linalg.norm(w.position(t)[1]) for t in ts)
    amax = max(np.linalg.norm(w.position(t)[2]) for t in ts)
    wmax = max(abs(w.angle(i)(t)[1]) for t in ts for i in (0, 1))
    alpha = max(abs(w.angle(i)(t)[2]) for t in ts for i in (0, 1))
    assert max(vmax / 0.8, math.sqrt(amax / 1.0), wmax / 0.6, math.sqrt(alpha / 0.9)) \
        == pytest.approx(1.0, abs=2e-3)   # the binding limit is met, none is exceeded
    assert vmax <= 0.8 * 1.001 and amax <= 1.0 * 1.002 and wmax <= 0.6 * 1.001
    _check_profile(w.position, ts[::20], tol=(1e-6, 1e-5, 1e-3))
    _check_profile(w.angle(0), ts[::20])
    # at rest at both ends and held outside
    for t in (knots[0], knots[-1]):
        np.testing.assert_allclose(np.concatenate(w.position(t)[1:]), 0.0, atol=1e-9)
    assert w.position(0.0)[0].tolist() == [0.0, 0.0, 1.0]
    # interior continuity of the jerk (and of the snap for minimum snap)
    for k in knots[1:-1]:
        a = w.spline.derivatives(k - 1e-9, 4)
        b = w.spline.derivatives(k + 1e-9, 4)
        upto = 5 if method == 'minimum_snap' else 4
        np.testing.assert_allclose(a[:min(upto, 5)], b[:min(upto, 5)], atol=1e-4)


def test_minimum_derivative_splines_are_optimal():
    """Min jerk and min snap are the optima of their costs.

    Min jerk has less jerk than min snap (which is feasible for it), and a perturbation that
    keeps the waypoints and the end conditions only adds snap to the min-snap spline.
    """
    pts = np.array([[0, 0, 0], [1, 2, 0], [3, 1, 1], [4, 0, 0]], dtype=float)
    times = [0.0, 2.0, 4.0, 6.5]
    snap = rg.PolynomialSpline(pts, times, 4)
    jerk = rg.PolynomialSpline(pts, times, 3)
    ts = np.linspace(0.0, 6.5, 1301)
    d4 = np.array([snap.derivatives(t, 4)[4] for t in ts])
    d3 = {s: np.array([sp.derivatives(t, 3)[3] for t in ts]) for s, sp in
          (('snap', snap), ('jerk', jerk))}
    assert np.trapezoid(np.sum(d3['jerk'] ** 2, 1), ts) < \
        np.trapezoid(np.sum(d3['snap'] ** 2, 1), ts)
    bump = np.poly1d(np.repeat(times, 4), r=True)      # zero to 3rd order at every knot
    b4 = bump.deriv(4)(ts) / np.max(np.abs(bump(ts)))
    base = np.trapezoid(np.sum(d4 ** 2, 1), ts)
    for eps in (0.05, -0.05):
        assert np.trapezoid(np.sum((d4 + eps * b4[:, None]) ** 2, 1), ts) > base


def test_csv_playback_derivatives(tmp_path):
    t = np.linspace(0.0, 5.0, 51)
    rows = ['t,x,y,z,pitch_deg,yaw_deg'] + [
        f'{a},{math.sin(a)},{0.5 * a},{1.0 + 0.1 * a * a},{20.0 * math.sin(0.5 * a)},{10 * a}'
        for a in t]
    path = tmp_path / 'flat.csv'
    path.write_text('\n'.join(rows) + '\n')
    traj = rg.CsvTrajectory(str(path))
    ts = np.linspace(0.2, 4.8, 30)
    _check_profile(traj.position, ts, tol=(1e-6, 1e-5, 1e-3))
    _check_profile(traj.angle(0), ts)
    p, v, _, _ = traj.position(2.0)
    assert p[0] == pytest.approx(math.sin(2.0), abs=1e-5)
    assert v[0] == pytest.approx(math.cos(2.0), abs=1e-3)
    assert traj.angle(1)(2.0)[0] == pytest.approx(math.radians(20.0), abs=1e-9)
    assert traj.position(9.0)[0].tolist() == pytest.approx([math.sin(5.0), 2.5, 3.5])


@pytest.mark.parametrize('text, match', [
    ('t,x,y,z,pitch,yaw_deg\n', 'pitch_deg'),
    ('t,x,y,z,pitch_deg\n', 'missing column yaw_deg'),
    ('t,x,y,z,pitch_deg,yaw_deg\n0,0,0,0,0,0\n', 'at least 6'),
])
def test_csv_errors_name_the_problem(tmp_path, text, match):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(rg.ReferenceError, match=match):
        rg.CsvTrajectory(str(path))
