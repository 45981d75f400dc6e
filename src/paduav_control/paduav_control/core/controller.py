"""The full PADUAV control chain (Figure 7) for the headless runner and the benchmarks.

position controller (eq. 55) -> position-control allocation (eqs. 31-35, singularity-free or
baseline) -> hybrid attitude controller (eqs. 24-29, 55) -> thrust allocation (Algorithm 1,
eqs. 56-63) -> joint trackers (eq. 64) -> per-subplane commands, clipped and reported. The
extensions beyond the paper (``control:``) enter through :mod:`.extensions`, at the places the
nodes apply them: the position integral after eq. 55 (updated last, with the step's saturation
and attitude error), force management before Algorithm 1, thrust projection on its thrusts.

The ROS nodes call the modules' ``update`` methods (numpy in and out, each checking its
inputs); this class checks the inputs once and chains the same modules' float forms
(``PositionController.force``, ``allocate``, ``HybridAttitudeController.torque``,
``ThrustAllocator.allocate``, ``JointTracker.torque``), which the ``update`` methods wrap, so
that one step fits the 50 us budget of issue 7 with one implementation of each equation.

NaN policy: a NaN/Inf anywhere in the state, the reference or dt raises
:class:`~paduav_control.core.errors.InvalidInput` BEFORE any memory is touched (the caller can
skip the sample and keep its last command); a non-finite internal result (never expected)
raises :class:`~paduav_control.core.errors.NumericalError`. No command with a NaN is ever
returned. Saturation (thrust at T_max, torque at torque_max) is applied and reported in
``ControlOutput.saturated`` / ``thrust_saturated`` / ``torque_saturated``.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .allocation import AllocationMemory, BaselineAllocator, FlatnessAllocator
from .attitude import AttitudeMemory, HybridAttitudeController, residual_inertia
from .errors import all_finite, finite_float, floats, InvalidInput, NumericalError
from .extensions import commanded_force, commanded_thrust, integral_hold, torque_joint_angles
from .filters import clip_abs
from .integral import IntegralMemory, PositionIntegral
from .joint import JointTracker
from .options import ControlOptions
from .position import PositionController
from .so3 import _mat_to_quat, _mm, _mtv, _quat_to_mat, _ry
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

    def __init__(self, commands, attitude_jumps, thrust_saturated, torque_saturated, t,
                 R0d, alloc_memory, F0, t_ref, F, mg, tau, xi, split):
        # the dataclass __init__ is bypassed on purpose: it would build the diagnostics
        self.commands = commands
        self.attitude_jumps = attitude_jumps
        self.thrust_saturated = thrust_saturated
        self.torque_saturated = torque_saturated
        self.saturated = thrust_saturated or torque_saturated
        self.valid = True
        self.t = t
        self._step = (R0d, alloc_memory, F0, t_ref, F, mg, tau, xi, split)

    def logged(self):
        """:meth:`ControlOutput.logged` from the step's values (no arrays built)."""
        if 'setpoint' in self.__dict__:
            q_d = self.setpoint.q_d.tolist()
        else:
            q_d = list(_mat_to_quat(self._step[0]))
        return q_d, list(self._step[4]), list(self._step[6])

    @cached_property
    def setpoint(self):
        R0d, mem, F0, t_ref = self._step[:4]
        return AttitudeSetpoint(q_d=np.array(_mat_to_quat(R0d)), omega_d=np.array(mem.omega_d),
                                omega_dot_d=np.array(mem.omega_dot_d), force_body=np.array(F0),
                                t=t_ref)

    @cached_property
    def force_world(self):
        return np.array(self._step[4])

    @cached_property
    def force_nograv(self):
        F, mg = self._step[4], self._step[5]
        return np.array((F[0], F[1], F[2] + mg))

    @cached_property
    def tau_body(self):
        return np.array(self._step[6])

    @cached_property
    def xi_e(self):
        return np.array(self._step[7])

    @cached_property
    def allocation(self):
        return ThrustAllocation.from_split(self._step[8])


class _Command(SubplaneCommand):
    """The :class:`~paduav_control.core.types.SubplaneCommand` of one subplane in a step.

    Thrust, torque, joint references, flag and stamp are set in the step; the attitude
    references ``q_d = R_0,d Ry(beta_d)`` and ``omega_d = Ry(beta_d)^T omega_0,d + beta_dot_d
    e2`` (in {S_i}), which only the attitude-level autopilot interfaces read, are computed on
    first access (then cached).
    """

    def __init__(self, i, thrust, torque, beta_d, beta_dot_d, saturated, R0d, omega_0d, stamp):
        # the dataclass __init__ is bypassed on purpose: it would build q_d and omega_d
        self.subplane = i
        self.thrust = thrust
        self.torque = np.array(torque)
        self.beta_d = beta_d
        self.beta_dot_d = beta_dot_d
        self.saturated = saturated
        self.t = stamp
        self._ref = (R0d, omega_0d)

    @cached_property
    def q_d(self):
        return np.array(_mat_to_quat(_mm(self._ref[0], _ry(self.beta_d))))

    @cached_property
    def omega_d(self):
        w = _mtv(_ry(self.beta_d), self._ref[1])
        return np.array((w[0], w[1] + self.beta_dot_d, w[2]))


# the vector inputs of PaduavController.update: (name, 0 = state / 1 = ref, field, length)
_VECTORS = (('state.p', 0, 'p', 3), ('state.v', 0, 'v', 3), ('state.q', 0, 'q', 4),
            ('state.omega', 0, 'omega', 3), ('state.beta', 0, 'beta', 2),
            ('state.beta_dot', 0, 'beta_dot', 2), ('ref.p', 1, 'p', 3), ('ref.v', 1, 'v', 3),
            ('ref.a', 1, 'a', 3))


class PaduavController:
    """Full PADUAV controller.

    Parameters
    ----------
    params : PaduavParams (``load_params()``)
    allocation : 'singularity_free' (FlatnessAllocator, default) or 'baseline'
        (BaselineAllocator, the conventional ZYX allocation singular at pitch pi/2)
    thrust_method : 'min_dbeta' (default) or 'equal_split'
    options : ControlOptions, optional
        The extensions beyond the paper (default: the ``control:`` section of
        ``params.raw``; ``core.options.paper(options)`` is the paper's controller)
    """

    def __init__(self, params, allocation='singularity_free', thrust_method='min_dbeta',
                 options=None):
        v, g = params.vehicle, params.gains
        self.options = options or ControlOptions.from_tree(params.raw)
        self.params = params
        self.mass = float(v.mass_total)
        self.position = PositionController(self.mass, g.k_p, g.k_v)
        o = self.options
        self.integral = PositionIntegral(self.mass, o.integral_gain, o.integral_force_max,
                                         o.integral_error_clip)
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
        # per body axis (x, y, z): the roll axis has gains of its own (docs/conventions.md,
        # "Attitude gains")
        self.attitude = HybridAttitudeController(
            self.M_res, (g.k_xi_roll, g.k_xi, g.k_xi), (g.k_omega_roll, g.k_omega, g.k_omega),
            g.hysteresis_delta)
        self.torque_max = tuple(float(c) for c in v.torque_max)
        self.thrust = ThrustAllocator(
            v.arm_length, v.thrust_max, method=thrust_method,
            beta_dot_filter_tau=g.beta_dot_filter_tau, reg_weight=g.thrust_reg_weight,
            torque_limits=((self.torque_max[0], self.torque_max[2])
                           if self.options.torque_priority else None))
        self.joint = JointTracker(g.k_p_beta, g.k_d_beta)
        self.thrust_max = float(v.thrust_max)
        self.reset()

    def reset(self):
        """Forget all memories (hybrid state, previous z3/R_0,d, previous beta_d, filters)."""
        self.alloc_memory = AllocationMemory()
        self.att_memory = AttitudeMemory()
        self.thrust_memory = None       # seeded with the measured beta on the first update
        self.integral_memory = IntegralMemory()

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
        objs = (state, ref)
        vectors = [floats(name, getattr(objs[k], f), n) for name, k, f, n in _VECTORS]
        theta, psi = finite_float('ref.theta', ref.theta), finite_float('ref.psi', ref.psi)
        dt = finite_float('dt', dt)
        if not all_finite([sum(vals) for vals in vectors]):
            bad = [name for (name, _, _, _), vals in zip(_VECTORS, vectors)
                   if not all_finite(vals)]
            raise InvalidInput('non-finite input: ' + ', '.join(bad))
        p, v, q, omega, beta, beta_dot, p_d, v_d, a_d = vectors
        if q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] < 1e-12:
            raise InvalidInput('state.q has zero norm')

        o = self.options
        F = self.position.force(p, v, p_d, v_d, a_d)                                # eq. 55
        imem = self.integral_memory
        if self.integral.enabled:                          # core.integral (beyond the paper)
            Fi = self.integral.force(imem)
            F = (F[0] + Fi[0], F[1] + Fi[1], F[2] + Fi[2])
        R0d, F0, amem = self.allocator.allocate(F, theta, psi, self.alloc_memory, dt)  # 31-35
        R = _quat_to_mat(q)
        tau, attmem = self.attitude.torque(R, omega, R0d, amem.omega_d,
                                           amem.omega_dot_d, self.att_memory)        # eq. 55
        # core.extensions (beyond the paper): force management, the error for the anti-windup
        F0_cmd, _, att_err = commanded_force(o, F0, R, R0d, self.integral.enabled)
        tmem = self.thrust_memory or self.thrust.initial_memory(beta)
        split, tmem = self.thrust.allocate(F0_cmd[0], F0_cmd[2], tau, tmem, dt,
                                           torque_joint_angles(o, beta))       # Algorithm 1
        thrusts = tuple([commanded_thrust(o, split.thrust[i], beta[i], split.beta_d[i])
                         for i in (0, 1)])
        torques = []
        torque_sat = split.torque_limited                    # scaled within the limits
        for i in (0, 1):
            tau_y = self.joint.torque(beta[i], beta_dot[i], split.beta_d[i],
                                      split.beta_dot_d[i])                           # eq. 64
            tau_i, clipped = clip_abs((split.tau_x[i], tau_y, split.tau_z[i]), self.torque_max)
            torques.append(tau_i)
            torque_sat = torque_sat or clipped
        if not all_finite(thrusts + split.beta_d + split.beta_dot_d + torques[0]
                          + torques[1] + R0d + amem.omega_d + amem.omega_dot_d + tau):
            raise NumericalError('non-finite control output (internal error)')

        stamp = float(state.t)
        cmds = tuple([_Command(i + 1, thrusts[i], torques[i], split.beta_d[i],
                               split.beta_dot_d[i], split.saturated[i], R0d, amem.omega_d,
                               stamp) for i in (0, 1)])
        thrust_sat = split.saturated[0] or split.saturated[1]
        if self.integral.enabled:     # anti-windup: frozen while the force is not produced
            imem = self.integral.update(
                imem, (p[0] - p_d[0], p[1] - p_d[1], p[2] - p_d[2]), dt,
                hold=integral_hold(o, thrust_sat, att_err))
        out = _StepOutput(cmds, attmem.jumps, thrust_sat, torque_sat, stamp, R0d, amem, F0,
                          float(ref.t), F, self.mass * self.allocator.gravity, tau, attmem.xi,
                          split)
        # commit the memories only after a fully successful step
        self.alloc_memory, self.att_memory, self.thrust_memory = amem, attmem, tmem
        self.integral_memory = imem
        return out
