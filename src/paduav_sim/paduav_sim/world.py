"""Simulated world: the PADUAV plant, actuator model, disturbance and sensors (Section 5).

:class:`SimWorld` is the one object the headless scenario runner and the ROS plant node drive:

- ``reset(initial)``, ``t``, ``apply(cmd1, cmd2)`` (commands held until the next call),
  ``advance(duration)`` (fixed physics substeps, RKMK4 at ``sim.physics_rate_hz``),
  ``true_state()`` and ``sense()`` (a noisy, UNDELAYED sample stamped at ``t``).
- :class:`FeedbackDelays` applies the per-stream delays of the ``delays:`` section to ``sense()``
  samples with :class:`paduav_control.core.delay.DelayLine`. The ROS plant publishes the
  undelayed samples and each subscription applies the same DelayLine, so both paths give the
  same measurements for the same seed.

Randomness comes from ``numpy.random.SeedSequence(seed)`` spawned into independent generators
for the sensor noise and the disturbance, so the disturbance does not depend on how often the
sensors are read, and a run with the same seed and call sequence repeats bit for bit.
"""

import math

import numpy as np

from paduav_control.core import so3
from paduav_control.core.delay import DelayLine
from paduav_control.core.types import BodyState

from .dynamics import PaduavDynamics
from .integrator import expm_so3, matmul3, rkmk4_step

STREAMS = ('position', 'velocity', 'attitude', 'angular_velocity', 'joint_angle', 'joint_rate')

SIM_DEFAULTS = {
    'physics_rate_hz': 1000.0,      # Hz, RKMK4 step rate
    'control_rate_hz': 200.0,       # Hz, controller rate (headless runner, plant node)
    'rotor_time_constant': 0.0,     # s, first-order thrust/torque lag; 0 disables
    'clip_torque': True,            # clip tau_i to +-vehicle.torque_max at the plant
    'divergence_position_error': 5.0,  # m, runner stops when |p - p_d| exceeds this
}
DELAY_DEFAULTS = {                  # s, Section 5
    'position': 0.02, 'velocity': 0.02, 'attitude': 0.01, 'angular_velocity': 0.01,
    'joint_angle': 0.01, 'joint_rate': 0.01,
}
NOISE_DEFAULTS = {                  # standard deviations, white Gaussian per sample
    'position': 0.005,              # m
    'velocity': 0.01,               # m/s
    'attitude': math.radians(0.2),  # rad, rotation vector about body axes
    'angular_velocity': 0.01,       # rad/s
    'joint_angle': math.radians(0.2),  # rad
    'joint_rate': 0.02,             # rad/s
}
DISTURBANCE_DEFAULTS = {
    'force': [0.0, 0.0, 0.0],        # N, constant world force at the body centre
    'torque': [0.0, 0.0, 0.0],       # N m, constant body torque
    'force_std': 0.0,                # N, Gaussian part, per world axis
    'torque_std': 0.0,               # N m, Gaussian part, per body axis
    'resample_period': 0.1,          # s, the Gaussian part is held this long
}


def _section(raw, name, defaults):
    out = {k: (list(v) if isinstance(v, list) else v) for k, v in defaults.items()}
    given = raw.get(name) or {}
    if not isinstance(given, dict):
        raise ValueError(f'{name}: expected a mapping')
    for key, value in given.items():
        if key not in out:
            raise ValueError(f'{name}.{key}: unknown parameter')
        out[key] = value
    return out


class FeedbackDelays:
    """Per-stream transport delays of sensor samples (Section 5) built on DelayLine.

    Parameters
    ----------
    delays : dict stream -> delay [s] (keys of :data:`STREAMS`)
    """

    def __init__(self, delays):
        self.lines = {name: DelayLine(float(delays[name])) for name in STREAMS}

    def push(self, sample):
        """Add a ``BodyState`` sample (stamped ``sample.t``) to every stream."""
        for line in self.lines.values():
            line.push(sample.t, sample)

    def prime(self, sample):
        """Fill every stream with ``sample`` as if it had been held since ``-inf``."""
        for line in self.lines.values():
            line.push(sample.t - line.delay - 1.0, sample)

    def get(self, now):
        """Delayed measurement at ``now`` [s], or None until every stream has a sample.

        p from the position stream, v from the velocity stream, q from attitude, omega from
        angular_velocity, beta from joint_angle, beta_dot from joint_rate; ``t`` is the stamp
        of the attitude sample.
        """
        got = {}
        for name, line in self.lines.items():
            item = line.get(now)
            if item is None:
                return None
            got[name] = item[1]
        return BodyState(p=got['position'].p, v=got['velocity'].v, q=got['attitude'].q,
                         omega=got['angular_velocity'].omega, beta=got['joint_angle'].beta,
                         beta_dot=got['joint_rate'].beta_dot, t=got['attitude'].t)


class SimWorld:
    """PADUAV plant with actuator limits and lag, disturbance and noisy sensors.

    Parameters
    ----------
    params : paduav_control.core.params.PaduavParams
        ``.vehicle`` (Table 1) and ``.raw`` with optional ``sim``, ``delays``, ``noise``,
        ``disturbance`` sections (defaults above).
    seed : int
        Seed of the noise and disturbance generators.
    ideal : bool
        Turn off noise, delays, disturbance and rotor lag.
    """

    def __init__(self, params, seed=0, ideal=False):
        raw = params.raw or {}
        self.params = params
        self.vehicle = params.vehicle
        self.ideal = bool(ideal)
        self.sim_cfg = _section(raw, 'sim', SIM_DEFAULTS)
        self.delays = _section(raw, 'delays', DELAY_DEFAULTS)
        self.noise = _section(raw, 'noise', NOISE_DEFAULTS)
        self.dist_cfg = _section(raw, 'disturbance', DISTURBANCE_DEFAULTS)
        if self.ideal:
            self.delays = dict.fromkeys(self.delays, 0.0)
            self.noise = dict.fromkeys(self.noise, 0.0)
            self.dist_cfg = dict(DISTURBANCE_DEFAULTS)
            self.sim_cfg['rotor_time_constant'] = 0.0
        self.dynamics = PaduavDynamics.from_vehicle(self.vehicle)
        self.h = 1.0 / float(self.sim_cfg['physics_rate_hz'])
        self.control_period = 1.0 / float(self.sim_cfg['control_rate_hz'])
        self.t_max = float(self.vehicle.thrust_max)
        self.tau_max = [float(x) for x in self.vehicle.torque_max]
        self.seed = int(seed)
        self.reset(BodyState())

    # ------------------------------------------------------------------ state
    def reset(self, initial=None):
        """Start at ``initial`` (BodyState, v in world frame) at time ``initial.t``; reseed."""
        s = initial if initial is not None else BodyState()
        self._R = list(so3.quat_to_matrix_flat([float(c) for c in s.q]))
        R = np.array(self._R).reshape(3, 3)
        self._p = [float(x) for x in s.p]
        vb = R.T @ np.asarray(s.v, dtype=float)
        self._beta = [float(x) for x in s.beta]
        self._zeta = [float(vb[0]), float(vb[1]), float(vb[2])] + \
            [float(x) for x in s.omega] + [float(x) for x in s.beta_dot]
        self._t0 = float(s.t)
        self._steps = 0
        seq = np.random.SeedSequence(self.seed)
        noise_seq, dist_seq = seq.spawn(2)
        self.rng_noise = np.random.default_rng(noise_seq)
        self.rng_dist = np.random.default_rng(dist_seq)
        self._cmd = [0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]   # commanded (clipped)
        self._act = [0.0, 0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]   # after the rotor lag
        self.rejected = 0
        self.saturated = 0
        self._dist_next = self._t0
        self._dist_force = None
        self._dist_torque = None
        self._update_disturbance()

    @property
    def t(self):
        """Simulation time [s]."""
        return self._t0 + self._steps * self.h

    def true_state(self):
        """True state as BodyState (v world frame, omega body frame) stamped at ``t``."""
        R = self._R
        v = self._zeta
        vw = [R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
              R[6] * v[0] + R[7] * v[1] + R[8] * v[2]]
        return BodyState(p=np.array(self._p), v=np.array(vw),
                         q=np.array(so3.matrix_flat_to_quat(R)), omega=np.array(v[3:6]),
                         beta=np.array(self._beta), beta_dot=np.array(v[6:8]), t=self.t)

    def rotation(self):
        """True body-to-world rotation (3, 3)."""
        return np.array(self._R).reshape(3, 3)

    def is_finite(self):
        """False once the state has a NaN or Inf."""
        return all(map(math.isfinite, self._p + self._R + self._beta + self._zeta))

    def energy(self):
        """Total mechanical energy [J] of the true state."""
        return self.dynamics.energy(self.rotation(), self._p, self._beta, self._zeta)

    @property
    def commanded(self):
        """Held commands after validation and clipping ``(T1, T2, tau1 (3,), tau2 (3,))``."""
        c = self._cmd
        return c[0], c[1], np.array(c[2]), np.array(c[3])

    @property
    def applied(self):
        """Actuator outputs ``(T1, T2, tau1 (3,), tau2 (3,))`` acting on the plant now."""
        a = self._act
        return a[0], a[1], np.array(a[2]), np.array(a[3])

    # ------------------------------------------------------------------ inputs
    def apply(self, cmd1, cmd2):
        """Set the commands (SubplaneCommand for subplane 1 and 2) held until the next call.

        Thrust is clipped to ``[0, T_max]`` and torque to ``+-torque_max`` (if ``clip_torque``).
        A command with a NaN or Inf thrust or torque is rejected: the last valid commands stay
        and :attr:`rejected` counts it. Returns True when accepted.
        """
        vals = []
        for cmd in (cmd1, cmd2):
            thrust = float(cmd.thrust)
            torque = [float(x) for x in np.asarray(cmd.torque, dtype=float).reshape(3)]
            if not (math.isfinite(thrust) and all(math.isfinite(x) for x in torque)):
                self.rejected += 1
                return False
            vals.append((thrust, torque))
        new = []
        for thrust, torque in vals:
            tc = min(max(thrust, 0.0), self.t_max)
            if tc != thrust:
                self.saturated += 1
            if self.sim_cfg['clip_torque']:
                torque = [min(max(x, -m), m) for x, m in zip(torque, self.tau_max)]
            new.append((tc, tuple(torque)))
        self._cmd = [new[0][0], new[1][0], new[0][1], new[1][1]]
        return True

    def _update_disturbance(self):
        cfg = self.dist_cfg
        f = np.asarray(cfg['force'], dtype=float).reshape(3)
        n = np.asarray(cfg['torque'], dtype=float).reshape(3)
        if float(cfg['force_std']) > 0.0:
            f = f + self.rng_dist.normal(0.0, float(cfg['force_std']), 3)
        if float(cfg['torque_std']) > 0.0:
            n = n + self.rng_dist.normal(0.0, float(cfg['torque_std']), 3)
        self._dist_force = tuple(float(x) for x in f) if np.any(f != 0.0) else None
        self._dist_torque = tuple(float(x) for x in n) if np.any(n != 0.0) else None
        self._dist_next = self.t + float(cfg['resample_period'])

    def advance(self, duration):
        """Integrate ``round(duration / h)`` physics steps with the held commands."""
        n = int(round(float(duration) / self.h))
        tau_r = float(self.sim_cfg['rotor_time_constant'])
        alpha = 1.0 - math.exp(-self.h / tau_r) if tau_r > 0.0 else 1.0
        accel = self.dynamics.accel
        cmd = self._cmd
        act = self._act
        resample = float(self.dist_cfg['force_std']) > 0.0 or \
            float(self.dist_cfg['torque_std']) > 0.0
        for _ in range(n):
            if resample and self.t >= self._dist_next - 1e-12:
                self._update_disturbance()
            if alpha == 1.0:
                act = [cmd[0], cmd[1], list(cmd[2]), list(cmd[3])]
            else:
                act = [act[0] + alpha * (cmd[0] - act[0]), act[1] + alpha * (cmd[1] - act[1]),
                       [a + alpha * (c - a) for a, c in zip(act[2], cmd[2])],
                       [a + alpha * (c - a) for a, c in zip(act[3], cmd[3])]]
            u = (act[0], act[1], act[2], act[3], self._dist_force, self._dist_torque)
            self._p, self._R, self._beta, self._zeta = rkmk4_step(
                accel, self._p, self._R, self._beta, self._zeta, u, self.h)
            self._steps += 1
        self._act = act

    # ------------------------------------------------------------------ sensors
    def sense(self):
        """Noisy undelayed measurement of the true state, stamped at ``t`` (BodyState).

        Noise (std from ``noise:``): additive Gaussian on p, v (world), omega (body), beta,
        beta_dot; attitude ``R_meas = R exp(hat(n))`` with ``n`` Gaussian per body axis.
        The generator draws 16 normals per call in a fixed order.
        """
        s = self.true_state()
        nz = self.noise
        if self.ideal or all(float(v) == 0.0 for v in nz.values()):
            return s
        std = np.repeat([float(nz[k]) for k in STREAMS], (3, 3, 3, 3, 2, 2))
        e = self.rng_noise.standard_normal(16) * std
        rm = matmul3(self._R, expm_so3(float(e[6]), float(e[7]), float(e[8])))
        return BodyState(p=s.p + e[0:3], v=s.v + e[3:6], q=np.array(so3.matrix_flat_to_quat(rm)),
                         omega=s.omega + e[9:12], beta=s.beta + e[12:14],
                         beta_dot=s.beta_dot + e[14:16], t=s.t)

    def make_delays(self):
        """A :class:`FeedbackDelays` with this world's ``delays:`` (zero when ideal)."""
        return FeedbackDelays(self.delays)
