"""Full control chain: NaN policy, saturation, closed loop to the vertical, no ROS imports."""

import ast
import math
import os
import timeit

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core import so3
from paduav_control.core.actuation import body_wrench
from paduav_control.core.controller import PaduavController
from paduav_control.core.errors import InvalidInput
from paduav_control.core.params import load_params, PaduavParams
from paduav_control.core.position import PositionController
from paduav_control.core.types import BodyState, FlatReference

CORE = os.path.join(os.path.dirname(__file__), '..', 'paduav_control', 'core')


def test_core_never_imports_ros():
    files = [f for f in os.listdir(CORE) if f.endswith('.py')]
    assert 'controller.py' in files and 'so3.py' in files
    for f in files:
        tree = ast.parse(open(os.path.join(CORE, f), encoding='utf-8').read())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Call) and getattr(node.func, 'id', '') == '__import__':
                names = [getattr(a, 'value', '') for a in node.args[:1]]
            for n in names:
                top = n.split('.')[0]
                assert top not in ('rclpy', 'rosidl_runtime_py') and not top.endswith('_msgs'), \
                    f'{f} imports {n}'


def test_position_controller_signs_and_convergence():
    pc = PositionController(2.0, 1.2, [1.0, 2.0, 3.0])
    F = pc.update([1.0, 0, 0], [0, 0, 0], FlatReference())
    assert F[0] == pytest.approx(-2.4)       # pushes back towards p_d, no gravity in F
    ref = FlatReference(a=np.array([0.0, 0.0, 1.0]))
    assert np.allclose(pc.update(np.zeros(3), np.zeros(3), ref), [0, 0, 2.0])
    # closed loop double integrator m p_ddot = F converges
    p, v = np.array([1.0, -2.0, 0.5]), np.zeros(3)
    for _ in range(20000):
        a = pc.update(p, v, FlatReference()) / 2.0
        v = v + 0.002 * a
        p = p + 0.002 * v
    assert np.linalg.norm(p) < 1e-3


def test_params_loaded():
    P = load_params()
    assert isinstance(P, PaduavParams)
    assert P.gains.z3_rate_max > 0 and P.gains.force_eps > 0


def make():
    return PaduavController(load_params())


def test_hover_output():
    c = make()
    mg = c.mass * 9.81
    out = c.update(BodyState(), FlatReference(), 0.002)
    assert out.valid and not out.saturated
    assert np.allclose(out.force_world, 0) and np.allclose(out.force_nograv, [0, 0, mg])
    for cmd in out.commands:
        assert cmd.thrust == pytest.approx(mg / 2)
        assert np.allclose(cmd.torque, 0) and cmd.beta_d == pytest.approx(0)
        assert np.allclose(cmd.q_d, [0, 0, 0, 1])


@pytest.mark.parametrize('field', ['p', 'v', 'q', 'omega', 'beta', 'beta_dot'])
def test_nan_input_raises_and_keeps_memory(field):
    c = make()
    s = BodyState()
    c.update(s, FlatReference(theta=0.5), 0.002)
    before = (c.alloc_memory, c.att_memory, c.thrust_memory)
    bad = BodyState()
    getattr(bad, field)[0] = math.nan
    with pytest.raises(InvalidInput, match=f'state.{field}'):
        c.update(bad, FlatReference(theta=0.5), 0.002)
    assert (c.alloc_memory, c.att_memory, c.thrust_memory) == before
    with pytest.raises(InvalidInput):
        c.update(s, FlatReference(theta=math.inf), 0.002)
    with pytest.raises(InvalidInput):
        c.update(s, FlatReference(), math.nan)
    out = c.update(s, FlatReference(theta=0.5), 0.002)   # continues normally afterwards
    assert out.valid


def test_degenerate_inputs_never_nan():
    c = make()
    mg = c.mass * 9.81
    cases = [
        BodyState(),                                           # hover
        BodyState(p=np.array([0.0, 0.0, -1e3])),               # huge force up: saturates
        BodyState(v=np.array([0.0, 0.0, 9.81 / 1.2])),         # net F = -mg: zero rotor force
        BodyState(p=np.array([0.0, -mg / 1.2 / c.mass, 0.0])),  # force along +y
        BodyState(q=np.array([1.0, 0.0, 0.0, 0.0])),           # upside down
    ]
    for s in cases:
        for th in (0.0, math.pi / 2, math.pi / 2 + 1e-9, -math.pi / 2, 3.0):
            out = c.update(s, FlatReference(theta=th), 0.002)
            vals = [out.tau_body, out.setpoint.q_d, out.setpoint.omega_d]
            for cmd in out.commands:
                vals += [cmd.torque, cmd.q_d, cmd.omega_d, [cmd.thrust, cmd.beta_d]]
                assert 0.0 <= cmd.thrust <= c.thrust_max
                assert np.all(np.abs(cmd.torque) <= np.array(c.torque_max) + 1e-12)
            assert all(np.all(np.isfinite(v)) for v in vals)
    out = c.update(cases[1], FlatReference(), 0.002)
    assert out.thrust_saturated and out.saturated


def closed_loop(allocation, theta_final=math.pi / 2, T=8.0, dt=0.002):
    """Locked system + decoupled main-body rotation with ideal joints (beta = beta_d)."""
    c = PaduavController(load_params(), allocation=allocation)
    M = c.M_res
    Minv = np.linalg.inv(M)
    m = c.mass
    d = c.params.vehicle.arm_length
    p, v = np.zeros(3), np.zeros(3)
    R, w = np.eye(3), np.zeros(3)
    beta = np.zeros(2)
    worst = 0.0
    for k in range(int(T / dt)):
        t = k * dt
        # smooth pitch ramp 0 -> theta_final over 4 s
        s = min(t / 4.0, 1.0)
        th = theta_final * (3 * s ** 2 - 2 * s ** 3)
        thd = theta_final * (6 * s - 6 * s ** 2) / 4.0 if t < 4.0 else 0.0
        st = BodyState(p=p, v=v, q=so3.matrix_to_quat(R), omega=w, beta=beta,
                       beta_dot=np.zeros(2), t=t)
        out = c.update(st, FlatReference(theta=th, theta_dot=thd), dt)
        beta = np.array([cmd.beta_d for cmd in out.commands])
        T_ = [cmd.thrust for cmd in out.commands]
        tau_sub = [cmd.torque for cmd in out.commands]
        Fb, taub = body_wrench(T_, beta, tau_sub, d)
        a = (R @ Fb) / m - np.array([0, 0, 9.81])
        v = v + dt * a
        p = p + dt * v
        w = w + dt * (Minv @ (taub - np.cross(w, M @ w)))
        R = R @ so3.exp_so3(w * dt)
        worst = max(worst, np.linalg.norm(p))
        if not np.all(np.isfinite(p)) or worst > 50:
            break
    err = so3.geodesic_error(R, so3.Ry(theta_final))
    return err, worst, np.linalg.norm(p)


def test_closed_loop_reaches_and_holds_the_vertical_singularity_free():
    err, worst, final = closed_loop('singularity_free')
    assert err < 0.05 and worst < 0.2 and final < 0.1


def test_baseline_fails_at_the_vertical():
    err, worst, final = closed_loop('baseline')
    assert err > 0.3 or worst > 1.0


def test_timing_full_step():
    c = make()
    s = BodyState(p=np.array([0.1, -0.2, 0.3]), omega=np.array([0.1, 0.2, -0.1]))
    ref = FlatReference(theta=1.2, psi=0.4)
    for _ in range(100):
        c.update(s, ref, 0.002)
    n = 2000
    us = min(timeit.repeat(lambda: c.update(s, ref, 0.002), number=n, repeat=3)) / n * 1e6
    print(f'PaduavController.update: {us:.1f} us')
    # sanity bound only: the machine is shared (load varies); target 50 us (issue 7)
    assert us < 1000.0


@settings(max_examples=300, deadline=None, database=None)
@given(q=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
           lambda v: sum(c * c for c in v) > 1e-3),
       p=st.lists(st.floats(-50, 50), min_size=3, max_size=3),
       w=st.lists(st.floats(-20, 20), min_size=3, max_size=3),
       beta=st.lists(st.floats(-10, 10), min_size=2, max_size=2),
       theta=st.one_of(st.floats(-4, 4), st.floats(math.pi / 2 - 1e-6, math.pi / 2 + 1e-6)),
       psi=st.floats(-4, 4))
def test_random_states_give_finite_bounded_commands(q, p, w, beta, theta, psi):
    c = make()
    s = BodyState(p=np.array(p), q=np.array(q), omega=np.array(w), beta=np.array(beta))
    for _ in range(3):
        out = c.update(s, FlatReference(theta=theta, psi=psi), 0.005)
        for cmd in out.commands:
            assert 0.0 <= cmd.thrust <= c.thrust_max
            assert np.all(np.abs(cmd.torque) <= np.array(c.torque_max) + 1e-12)
            assert np.all(np.isfinite(cmd.q_d)) and np.all(np.isfinite(cmd.omega_d))
            assert math.isfinite(cmd.beta_d) and math.isfinite(cmd.beta_dot_d)
        R = so3.quat_to_matrix(out.setpoint.q_d)
        assert np.allclose(R @ out.setpoint.force_body, out.force_nograv, atol=1e-8 * (
            1 + np.linalg.norm(out.force_nograv)))
