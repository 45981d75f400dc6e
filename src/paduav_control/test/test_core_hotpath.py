"""The hot paths' written-out arithmetic against the so3 helpers it replaces, bit for bit.

``allocation._singularity_free``, ``_AllocatorBase.update_fast``,
``HybridAttitudeController.update_fast``, ``thrust_allocation._min_dbeta`` and
``PaduavController.update`` inline the small so3 helpers (``_mm``, ``_mtm``, ``_mtv``, ``_exp``,
``_log``, ``_quat_to_mat``) and the candidates' costs of Algorithm 1; the references below
compose the helpers as the modules did before, and the results must be the same floats
(``repr`` compares signed zeros too).
"""

import math
import random

import numpy as np

from paduav_control.core import thrust_allocation as ta
from paduav_control.core.allocation import _singularity_free, BaselineAllocator, FlatnessAllocator
from paduav_control.core.attitude import (
    AttitudeMemory,
    hybrid_representative,
    HybridAttitudeController,
)
from paduav_control.core.controller import PaduavController
from paduav_control.core.params import load_params
from paduav_control.core.so3 import _exp, _log, _mm, _mtm, _mtv, _quat_to_mat, _ry, _rz
from paduav_control.core.types import BodyState, FlatReference

SPECIAL = [0.0, -0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi]


def ref_singularity_free(F, theta, psi, z3_prev, eps, max_step=None):
    Rl = _mm(_rz(psi), _ry(theta))
    fx, fy, fz = _mtv(Rl, F)
    pn = math.hypot(fx, fz)
    a, c = z3_prev
    lag = 0.0
    if pn > 1e-12 * eps:
        na, nc = fx / pn, fz / pn
        if max_step is None:
            a, c = na, nc
        else:
            ang = math.atan2(c * na - a * nc, a * na + c * nc)
            lim = max_step * min(1.0, pn / eps)
            step = lim if ang > lim else (-lim if ang < -lim else ang)
            lag = ang - step
            if step == ang:
                a, c = na, nc
            else:
                cs, sn = math.cos(step), math.sin(step)
                a, c = cs * a + sn * c, cs * c - sn * a
                n = math.hypot(a, c)
                a, c = a / n, c / n
    phibar = math.atan2(-fy, fx * a + fz * c)
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fn < eps:
        phibar *= fn / eps
    Q = _exp((phibar * c, 0.0, -phibar * a))
    fb = _mtv(Q, (fx, fy, fz))
    return _mm(Rl, Q), (fb[0], 0.0, fb[2]), (a, c), phibar, lag, fn < eps


def _angle(rnd):
    return rnd.choice(SPECIAL) if rnd.random() < 0.3 else rnd.uniform(-7.0, 7.0)


def _force(rnd):
    return rnd.choice([0.0, -0.0]) if rnd.random() < 0.2 else rnd.uniform(-30.0, 30.0)


def test_singularity_free_matches_the_helpers():
    rnd = random.Random(0)
    for _ in range(20000):
        F = (_force(rnd), _force(rnd), _force(rnd))
        args = (F, _angle(rnd), _angle(rnd), rnd.choice([(0.0, 1.0), (0.6, 0.8), (-1.0, 0.0)]),
                rnd.choice([0.1, 1.0]), rnd.choice([None, 0.1, 0.0]))
        assert repr(_singularity_free(*args)) == repr(ref_singularity_free(*args))


def test_allocator_rates_match_the_helpers():
    rnd = random.Random(1)
    for cls in (FlatnessAllocator, BaselineAllocator):
        alloc = cls(2.0, 9.81)
        mem = alloc.initial_memory()
        theta = 0.0
        for _ in range(5000):
            theta += rnd.uniform(-0.05, 0.08)
            F = (0.3 * _force(rnd), 0.3 * _force(rnd), 0.3 * _force(rnd))
            dt = rnd.choice([0.005, 0.005, 0.0])
            R0d, F0, new = alloc.update_fast(F, theta, 0.2, mem, dt)
            om, omd = mem.omega_d, mem.omega_dot_d
            if mem.R_prev is not None and dt > 0.0:
                r = _log(_mtm(mem.R_prev, R0d))
                al = dt / (alloc.omega_filter_tau + dt)
                om1 = [om[i] + al * (r[i] / dt - om[i]) for i in range(3)]
                n = math.sqrt(sum(x * x for x in om1))
                if n > alloc.omega_d_max:
                    om1 = [x * (alloc.omega_d_max / n) for x in om1]
                al = dt / (alloc.omega_dot_filter_tau + dt)
                omd = [omd[i] + al * ((om1[i] - om[i]) / dt - omd[i]) for i in range(3)]
                n = math.sqrt(sum(x * x for x in omd))
                if n > alloc.omega_dot_d_max:
                    omd = [x * (alloc.omega_dot_d_max / n) for x in omd]
                om = om1
            assert repr((tuple(om), tuple(omd))) == repr((new.omega_d, new.omega_dot_d))
            assert new.R_prev is R0d
            mem = new


def test_attitude_update_fast_matches_the_helpers():
    rnd = random.Random(2)
    M = np.diag([0.05, 0.08, 0.1])
    M[0, 1] = M[1, 0] = 0.003
    ctl = HybridAttitudeController(M, 5.0, 3.0, 0.3)
    Mf = ctl.M
    mem = AttitudeMemory()
    for i in range(5000):
        R = _quat_to_mat(tuple(rnd.gauss(0.0, 1.0) for _ in range(4)))
        Rd = _quat_to_mat(tuple(rnd.gauss(0.0, 1.0) for _ in range(4)))
        if i % 50 == 0:   # an error angle of exactly pi (the symmetric-part branch of _log)
            R = _mm(Rd, _exp((math.pi, 0.0, 0.0)))
        om, wd, wdd = ([rnd.uniform(-3.0, 3.0) for _ in range(3)] for _ in range(3))
        tau, new = ctl.update_fast(R, tuple(om), Rd, tuple(wd), tuple(wdd), mem)
        Re = _mtm(Rd, R)
        xi, jumped = hybrid_representative(_log(Re), mem.xi, ctl.delta)
        w, v = _mtv(Re, wd), _mtv(Re, wdd)
        oe = tuple(om[k] - w[k] for k in range(3))
        cr = (om[1] * w[2] - om[2] * w[1], om[2] * w[0] - om[0] * w[2],
              om[0] * w[1] - om[1] * w[0])
        a = [-ctl.k_xi * xi[k] - ctl.k_omega * oe[k] + v[k] - cr[k] for k in range(3)]
        Mo = [Mf[3 * k] * om[0] + Mf[3 * k + 1] * om[1] + Mf[3 * k + 2] * om[2] for k in range(3)]
        Ma = [Mf[3 * k] * a[0] + Mf[3 * k + 1] * a[1] + Mf[3 * k + 2] * a[2] for k in range(3)]
        ref = (Ma[0] + om[1] * Mo[2] - om[2] * Mo[1], Ma[1] + om[2] * Mo[0] - om[0] * Mo[2],
               Ma[2] + om[0] * Mo[1] - om[1] * Mo[0])
        assert repr(tau) == repr(ref)
        assert repr(new) == repr(AttitudeMemory(tuple(xi), mem.jumps + jumped, jumped, oe))
        mem = new


def test_min_dbeta_angle_errors_are_those_of_cost():
    rnd = random.Random(3)
    for _ in range(20000):
        F, a, b = (rnd.uniform(-20.0, 20.0) for _ in range(3))
        p1, p2 = _angle(rnd), _angle(rnd)
        reg = rnd.choice([2.5e-5, 1e-4, 1.0])
        t, it, e1, e2 = ta._min_dbeta(F, a, b, p1, p2, reg)
        assert (t, it) == ta.min_dbeta_split(F, a, b, p1, p2, reg)
        assert repr((e1, e2)) == repr(ta._cost(t, F, a, b, p1, p2, reg)[1:])


def test_controller_step_matches_the_chain_of_update_fast_forms():
    params = load_params()
    full, chain = PaduavController(params), PaduavController(params)
    rnd = random.Random(4)
    theta = 0.0
    for i in range(2000):
        theta = min(theta + 0.002, math.pi / 2)

        def vec(n, s):
            return np.array([rnd.gauss(0.0, s) for _ in range(n)])
        q = np.array([0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)]) + vec(4, 0.02)
        s = BodyState(p=vec(3, 0.1), v=vec(3, 0.1), q=q, omega=vec(3, 0.2),
                      beta=vec(2, 0.05), beta_dot=vec(2, 0.1), t=0.005 * i)
        r = FlatReference(theta=theta, t=0.005 * i)
        out = full.update(s, r, 0.005)
        c = chain
        F = c.position.update_tuple(s.p.tolist(), s.v.tolist(), r.p.tolist(), r.v.tolist(),
                                     r.a.tolist())
        R0d, F0, amem = c.allocator.update_fast(F, theta, 0.0, c.alloc_memory, 0.005)
        tau, attmem = c.attitude.update_fast(_quat_to_mat(tuple(q.tolist())),
                                             tuple(s.omega.tolist()), R0d, amem.omega_d,
                                             amem.omega_dot_d, c.att_memory)
        tmem = c.thrust_memory or c.thrust.initial_memory(s.beta)
        res, tmem = c.thrust.update_fast(F0[0], F0[2], *tau, tmem, 0.005)
        c.alloc_memory, c.att_memory, c.thrust_memory = amem, attmem, tmem
        assert repr(out.force_world.tolist()) == repr(list(F))
        assert repr(out.tau_body.tolist()) == repr(list(tau))
        for k, cmd in enumerate(out.commands):
            ty = c.joint.update_one(float(s.beta[k]), float(s.beta_dot[k]), res[2 + k],
                                    res[4 + k])
            tq = [res[6 + k], ty, res[8 + k]]
            tq = [max(-lim, min(lim, x)) for x, lim in zip(tq, c.torque_max)]
            assert repr(cmd.torque.tolist()) == repr(tq)
            assert repr((cmd.thrust, cmd.beta_d)) == repr((res[k], res[2 + k]))


def test_logged_values_are_those_of_the_diagnostics():
    """``ControlOutput.logged`` (raw, no arrays) equals the arrays' values.

    Before and after the diagnostics were built; the eager dataclass gives the same through
    the base method.
    """
    from paduav_control.core.controller import ControlOutput
    params = load_params()
    ctrl = PaduavController(params)
    rnd = random.Random(9)
    for i in range(300):
        theta = min(0.01 * i, math.pi / 2)
        q = np.array([0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)])
        s = BodyState(p=np.array([rnd.gauss(0.0, 0.1) for _ in range(3)]), q=q, t=0.005 * i)
        out = ctrl.update(s, FlatReference(theta=theta, t=0.005 * i), 0.005)
        first = out.logged()
        want = (out.setpoint.q_d.tolist(), out.force_world.tolist(), out.tau_body.tolist())
        assert repr(first) == repr(want) and repr(out.logged()) == repr(want)
        assert all(type(x) is float for part in first for x in part)
        eager = ControlOutput(setpoint=out.setpoint, force_world=out.force_world,
                              tau_body=out.tau_body)
        assert repr(eager.logged()) == repr(want)
