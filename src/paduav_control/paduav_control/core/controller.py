"""The full PADUAV control chain (Figure 7) for the headless runner and the benchmarks.

position controller (eq. 55) -> position-control allocation (eqs. 31-35, singularity-free or
baseline) -> hybrid attitude controller (eqs. 24-29, 55) -> thrust allocation (Algorithm 1,
eqs. 56-63) -> joint trackers (eq. 64) -> per-subplane commands, clipped and reported.

The ROS nodes call the modules separately; this class runs them on plain floats (the modules'
``update_fast`` forms; the position controller, ``so3._quat_to_mat`` and the torque clipping
written out in :meth:`PaduavController.update`, with the same arithmetic) so that one step fits
the 50 us budget of issue 7.

NaN policy: a NaN/Inf anywhere in the state, the reference or dt raises
:class:`~paduav_control.core.errors.InvalidInput` BEFORE any memory is touched (the caller can
skip the sample and keep its last command); a non-finite internal result (never expected)
raises :class:`~paduav_control.core.errors.NumericalError`. No command with a NaN is ever
returned. Saturation (thrust at T_max, torque at torque_max) is applied and reported in
``ControlOutput.saturated`` / ``thrust_saturated`` / ``torque_saturated``.
"""

from dataclasses import dataclass, field
from functools import cached_property
import math

import numpy as np

from .allocation import AllocationMemory, BaselineAllocator, FlatnessAllocator
from .attitude import AttitudeMemory, HybridAttitudeController, residual_inertia
from .errors import InvalidInput, NumericalError
from .joint import JointTracker
from .position import PositionController
from .so3 import _mat_to_quat, _mm, _ry
from .thrust_allocation import ThrustAllocation, ThrustAllocator
from .types import AttitudeSetpoint, SubplaneCommand


@dataclass
class ControlOutput:
    """One control step.

    Attributes
    ----------
    commands : (SubplaneCommand, SubplaneCommand) for subplanes 1 (+x) and 2 (-x)
    setpoint : AttitudeSetpoint (R_0,d, omega_d, omega_dot_d, F0)
    force_world : (3,) F_ext,d [N, world, net, gravity not included]
    force_nograv : (3,) F_ext,d + m_L g e3 [N, world]
    tau_body : (3,) desired body torque tau_b,d [N m, body] (eq. 55)
    allocation : ThrustAllocation (Algorithm 1 diagnostics)
    xi_e : (3,) hybrid attitude error representative [rad]
    attitude_jumps : number of hybrid jumps since reset
    thrust_saturated, torque_saturated, saturated : bool
    valid : bool, always True for a returned output (invalid inputs raise)
    t : float, state time stamp [s]

    Notes
    -----
    :meth:`PaduavController.update` returns a subclass that builds ``setpoint``,
    ``force_world``, ``force_nograv``, ``tau_body``, ``allocation``, ``xi_e`` and the
    commands' ``q_d`` / ``omega_d`` on first access (same types and values, cached), so
    the hot path pays only for what its caller reads.
    """

    commands: tuple = ()
    setpoint: AttitudeSetpoint = field(default_factory=AttitudeSetpoint)
    force_world: np.ndarray = field(default_factory=lambda: np.zeros(3))
    force_nograv: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tau_body: np.ndarray = field(default_factory=lambda: np.zeros(3))
    allocation: ThrustAllocation = field(default_factory=ThrustAllocation)
    xi_e: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude_jumps: int = 0
    thrust_saturated: bool = False
    torque_saturated: bool = False
    saturated: bool = False
    valid: bool = True
    t: float = 0.0

    def logged(self):
        """``(q_d (4), force_world (3), tau_body (3))`` as lists of floats, for per-step logs.

        The values of ``setpoint.q_d``, ``force_world`` and ``tau_body`` (x, y, z, w; N, world;
        N m, body), without building those arrays when they were not built yet.
        """
        return self.setpoint.q_d.tolist(), self.force_world.tolist(), self.tau_body.tolist()


class _StepOutput(ControlOutput):
    """The :class:`ControlOutput` returned by :meth:`PaduavController.update`.

    The commands and the flags are built in the step; the diagnostics (``setpoint``,
    ``force_world``, ``force_nograv``, ``tau_body``, ``allocation``, ``xi_e``) are built from
    the step's values on first access (then cached), so a caller that needs only the commands
    does not pay for about 20 small numpy arrays per step. Every attribute has the type and
    value it has in the eagerly built dataclass; ``dataclasses.fields``, ``repr`` and ``==``
    work as for :class:`ControlOutput`.
    """

    def __init__(self, commands, attitude_jumps, thrust_saturated, torque_saturated, saturated,
                 t, raw):
        # the dataclass __init__ is bypassed on purpose: it would build the diagnostics
        self.commands = commands
        self.attitude_jumps = attitude_jumps
        self.thrust_saturated = thrust_saturated
        self.torque_saturated = torque_saturated
        self.saturated = saturated
        self.valid = True
        self.t = t
        self._raw = raw

    def logged(self):
        """:meth:`ControlOutput.logged` from the step's raw values (no arrays built)."""
        d = self.__dict__
        raw = self._raw
        q_d = d['setpoint'].q_d.tolist() if 'setpoint' in d else list(_mat_to_quat(raw[0]))
        return q_d, list(raw[5]), list(raw[7])

    @cached_property
    def setpoint(self):
        R0d, wd, wdd, F0, t_ref = self._raw[:5]
        return AttitudeSetpoint(q_d=np.array(_mat_to_quat(R0d)), omega_d=np.array(wd),
                                omega_dot_d=np.array(wdd), force_body=np.array(F0), t=t_ref)

    @cached_property
    def force_world(self):
        return np.array(self._raw[5])

    @cached_property
    def force_nograv(self):
        F, mg = self._raw[5], self._raw[6]
        return np.array((F[0], F[1], F[2] + mg))

    @cached_property
    def tau_body(self):
        return np.array(self._raw[7])

    @cached_property
    def xi_e(self):
        return np.array(self._raw[8])

    @cached_property
    def allocation(self):
        r = self._raw[9]
        sat1, sat2 = r[10], r[11]
        return ThrustAllocation(
            thrust=np.array(r[0:2]), beta_d=np.array(r[2:4]), beta_dot_d=np.array(r[4:6]),
            tau_x=np.array(r[6:8]), tau_z=np.array(r[8:10]), saturated=bool(sat1 or sat2),
            saturated_each=(bool(sat1), bool(sat2)), thrust_unclipped=np.array(r[12:14]),
            T_x=np.array(r[14:16]), T_z=np.array(r[16:18]))


_F64 = np.dtype(np.float64)
_ND = np.ndarray


class _Floats:
    """``float(x[i])`` on indexing: how :meth:`PaduavController.update` reads a field.

    A 1-D float64 array (the normal case) is read by one ``tolist()`` instead, which gives
    exactly ``float(x[i])``; anything else (a list, another dtype or shape) through this class,
    element by element as ``float(x[i])``, so errors and values are those of the per-element
    reads.
    """

    __slots__ = ('x',)

    def __init__(self, x):
        self.x = x

    def __getitem__(self, i):
        return float(self.x[i])


class _Command(SubplaneCommand):
    """The :class:`~paduav_control.core.types.SubplaneCommand` of one subplane in a step.

    Thrust, torque, joint references, flag and stamp are set in the step; the attitude
    references ``q_d = R_0,d Ry(beta_d)`` and ``omega_d`` (in {S_i}), which only the
    attitude-level autopilot interfaces read, are computed on first access (then cached),
    with the same arithmetic as when they were built in the step.
    """

    def __init__(self, i, T, b, bd, tx, ty, tz, sat, R0d, wd, stamp):
        # the dataclass __init__ is bypassed on purpose: it would build q_d and omega_d
        self.subplane = i
        self.thrust = T
        self.torque = np.array((tx, ty, tz))
        self.beta_d = b
        self.beta_dot_d = bd
        self.saturated = bool(sat)
        self.t = stamp
        self._ref = (R0d, wd)

    @cached_property
    def q_d(self):
        return np.array(_mat_to_quat(_mm(self._ref[0], _ry(self.beta_d))))

    @cached_property
    def omega_d(self):
        wd = self._ref[1]
        Ryb = _ry(self.beta_d)
        c, s = Ryb[0], Ryb[2]
        # subplane angular velocity in {S_i}: Ry(beta)^T omega_d + beta_dot e2
        return np.array((c * wd[0] - s * wd[2], wd[1] + self.beta_dot_d, s * wd[0] + c * wd[2]))


class PaduavController:
    """Full PADUAV controller.

    Parameters
    ----------
    params : PaduavParams (``load_params()``)
    allocation : 'singularity_free' (FlatnessAllocator, default) or 'baseline'
        (BaselineAllocator, the conventional ZYX allocation singular at pitch pi/2)
    thrust_method : 'min_dbeta' (default) or 'equal_split'
    """

    def __init__(self, params, allocation='singularity_free', thrust_method='min_dbeta'):
        v, g = params.vehicle, params.gains
        self.params = params
        self.mass = float(v.mass_total)
        self.position = PositionController(self.mass, g.k_p, g.k_v)
        kw = dict(force_eps=g.force_eps, omega_filter_tau=g.omega_filter_tau,
                  omega_dot_filter_tau=g.omega_dot_filter_tau, omega_d_max=g.omega_d_max,
                  omega_dot_d_max=g.omega_dot_d_max, z3_rate_max=g.z3_rate_max)
        if allocation == 'singularity_free':
            self.allocator = FlatnessAllocator(self.mass, v.gravity, **kw)
        elif allocation == 'baseline':
            self.allocator = BaselineAllocator(self.mass, v.gravity, **kw)
        else:
            raise ValueError(f"allocation must be 'singularity_free' or 'baseline', "
                             f'got {allocation!r}')
        self.allocation_name = allocation
        self.M_res = residual_inertia(v)
        self.attitude = HybridAttitudeController(self.M_res, g.k_xi, g.k_omega,
                                                 g.hysteresis_delta)
        self.thrust = ThrustAllocator(v.arm_length, v.thrust_max, method=thrust_method,
                                      beta_dot_filter_tau=g.beta_dot_filter_tau,
                                      reg_weight=g.thrust_reg_weight)
        self.joint = JointTracker(g.k_p_beta, g.k_d_beta)
        self.torque_max = tuple(float(c) for c in v.torque_max)
        self.thrust_max = float(v.thrust_max)
        self.reset()

    def reset(self):
        """Forget all memories (hybrid state, previous z3/R_0,d, previous beta_d, filters)."""
        self.alloc_memory = AllocationMemory()
        self.att_memory = AttitudeMemory()
        self.thrust_memory = None       # seeded with the measured beta on the first update

    def update(self, state, ref, dt):
        """Run one control step.

        Parameters
        ----------
        state : BodyState (measured, possibly delayed)
        ref : FlatReference (p, v, a; theta, psi)
        dt : float, time since the previous update [s] (filters; <= 0 holds them)

        Returns
        -------
        ControlOutput

        Raises
        ------
        InvalidInput
            NaN/Inf in the state, reference or dt, or a zero quaternion; memories untouched.
        NumericalError
            A non-finite internal result (not expected).
        """
        try:
            # each field as Python floats (see _Floats)
            x = state.p
            sp_ = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = state.v
            sv = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = state.q
            sq = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = state.omega
            so = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = state.beta
            sb = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = state.beta_dot
            sbd = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = ref.p
            rp = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = ref.v
            rv = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            x = ref.a
            ra = x.tolist() if type(x) is _ND and x.dtype is _F64 and x.ndim == 1 else _Floats(x)
            px, py, pz = sp_[0], sp_[1], sp_[2]
            vx, vy, vz = sv[0], sv[1], sv[2]
            qx, qy, qz, qw = sq[0], sq[1], sq[2], sq[3]
            om = (so[0], so[1], so[2])
            beta = (sb[0], sb[1])
            bdot0, bdot1 = sbd[0], sbd[1]
            pdx, pdy, pdz = rp[0], rp[1], rp[2]
            vdx, vdy, vdz = rv[0], rv[1], rv[2]
            adx, ady, adz = ra[0], ra[1], ra[2]
            theta, psi, dt = float(ref.theta), float(ref.psi), float(dt)
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInput(f'malformed state or reference: {exc}') from exc
        total = (px + py + pz + vx + vy + vz + qx + qy + qz + qw + om[0] + om[1] + om[2]
                 + beta[0] + beta[1] + bdot0 + bdot1 + pdx + pdy + pdz + vdx + vdy + vdz + adx
                 + ady + adz + theta + psi + dt)
        if total - total != 0.0:
            self._raise_nonfinite(state, ref, dt)
        if qx * qx + qy * qy + qz * qz + qw * qw < 1e-12:
            raise InvalidInput('state.q has zero norm')

        # PositionController.update_tuple written out (eq. 55)
        pos = self.position
        m, kp, kv = pos.mass, pos.k_p, pos.k_v
        F = (m * (adx - kp[0] * (px - pdx) - kv[0] * (vx - vdx)),
             m * (ady - kp[1] * (py - pdy) - kv[1] * (vy - vdy)),
             m * (adz - kp[2] * (pz - pdz) - kv[2] * (vz - vdz)))
        R0d, F0, amem = self.allocator.update_fast(F, theta, psi, self.alloc_memory, dt)
        # so3._quat_to_mat written out
        n = qx * qx + qy * qy + qz * qz + qw * qw
        s = 2.0 / n
        xx, yy, zz = s * qx * qx, s * qy * qy, s * qz * qz
        xy, xz, yz = s * qx * qy, s * qx * qz, s * qy * qz
        wx, wy, wz = s * qw * qx, s * qw * qy, s * qw * qz
        R = (1.0 - yy - zz, xy - wz, xz + wy,
             xy + wz, 1.0 - xx - zz, yz - wx,
             xz - wy, yz + wx, 1.0 - xx - yy)
        tau, attmem = self.attitude.update_fast(R, om, R0d, amem.omega_d, amem.omega_dot_d,
                                                self.att_memory)
        tmem = self.thrust_memory
        if tmem is None:
            tmem = self.thrust.initial_memory(beta)
        r, tmem = self.thrust.update_fast(F0[0], F0[2], tau[0], tau[1], tau[2], tmem, dt)
        T1, T2, b1, b2, bd1, bd2, t1x, t2x, t1z, t2z, sat1, sat2 = r[:12]
        ju = self.joint.update_one
        t1y = ju(beta[0], bdot0, b1, bd1)
        t2y = ju(beta[1], bdot1, b2, bd2)
        # each torque clipped to +-torque_max (reported)
        tmx, tmy, tmz = self.torque_max
        torque_sat = False
        if t1x > tmx:
            t1x, torque_sat = tmx, True
        elif t1x < -tmx:
            t1x, torque_sat = -tmx, True
        if t1y > tmy:
            t1y, torque_sat = tmy, True
        elif t1y < -tmy:
            t1y, torque_sat = -tmy, True
        if t1z > tmz:
            t1z, torque_sat = tmz, True
        elif t1z < -tmz:
            t1z, torque_sat = -tmz, True
        if t2x > tmx:
            t2x, torque_sat = tmx, True
        elif t2x < -tmx:
            t2x, torque_sat = -tmx, True
        if t2y > tmy:
            t2y, torque_sat = tmy, True
        elif t2y < -tmy:
            t2y, torque_sat = -tmy, True
        if t2z > tmz:
            t2z, torque_sat = tmz, True
        elif t2z < -tmz:
            t2z, torque_sat = -tmz, True
        thrust_sat = sat1 or sat2
        wd = amem.omega_d
        wdd = amem.omega_dot_d
        chk = (T1 + T2 + b1 + b2 + bd1 + bd2 + t1x + t1y + t1z + t2x + t2y + t2z + sum(R0d)
               + sum(wd) + sum(wdd) + sum(tau))
        if chk - chk != 0.0:
            raise NumericalError('non-finite control output (internal error)')

        stamp = float(state.t)
        cmds = (_Command(1, T1, b1, bd1, t1x, t1y, t1z, sat1, R0d, wd, stamp),
                _Command(2, T2, b2, bd2, t2x, t2y, t2z, sat2, R0d, wd, stamp))
        out = _StepOutput(
            cmds, attmem.jumps, bool(thrust_sat), bool(torque_sat),
            bool(thrust_sat or torque_sat), stamp,
            (R0d, wd, wdd, F0, float(ref.t), F, self.mass * self.allocator.gravity, tau,
             attmem.xi, r))
        # commit the memories only after a fully successful step
        self.alloc_memory, self.att_memory, self.thrust_memory = amem, attmem, tmem
        return out

    @staticmethod
    def _raise_nonfinite(state, ref, dt):
        bad = []
        for name, obj, attrs in (('state', state, ('p', 'v', 'q', 'omega', 'beta', 'beta_dot')),
                                 ('ref', ref, ('p', 'v', 'a', 'theta', 'psi'))):
            for a in attrs:
                if not np.all(np.isfinite(np.asarray(getattr(obj, a), dtype=float))):
                    bad.append(f'{name}.{a}')
        if not math.isfinite(dt):
            bad.append('dt')
        raise InvalidInput('non-finite input: ' + ', '.join(bad or ['?']))
