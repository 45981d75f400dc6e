"""Simulated world: the PADUAV plant, actuator model, disturbance and sensors (Section 5).

:class:`SimWorld` is the one object the headless scenario runner and the ROS plant node drive:

- ``reset(initial)``, ``t``, ``apply(cmd1, cmd2)`` (commands held until the next call),
  ``advance(duration)`` (fixed physics substeps, RKMK4 at ``sim.physics_rate_hz``),
  ``true_state()`` and ``sense()`` (a noisy, UNDELAYED sample stamped at ``t``).
- :class:`FeedbackDelays` applies the per-stream delays of the ``delays:`` section to ``sense()``
  samples with :class:`paduav_control.core.delay.DelayLine`. The ROS plant publishes the
  undelayed samples and each subscription applies the same DelayLine, so both paths give the
  same measurements for the same seed.

The plant's true vehicle (:class:`PlantModel`: mass, inertia, arm length, thrust and torque
limits, rotor lag, hinge stops and friction) defaults to the controller's model and is set
separately by a scenario's ``plant:`` block. Scenario events act here, so that the headless
runner and the plant node share them: gusts add to the disturbance (sampled at the middle of
each :meth:`SimWorld.advance` call), a thrust loss scales the thrust and torque of one
subplane's rotor group, a sensor dropout holds the last sample of its streams in
:meth:`SimWorld.sense`.

Randomness comes from ``numpy.random.SeedSequence(seed)`` spawned into independent generators
for the sensor noise and the disturbance, so the disturbance does not depend on how often the
sensors are read, and a run with the same seed and call sequence repeats bit for bit.

The plant's truth (:class:`PlantModel`, :func:`plant_model`) is :mod:`paduav_sim.plant_truth`
and the delays :mod:`paduav_sim.feedback_delays`; both are re-exported here.
"""

import array
import math
import warnings

import numpy as np

from paduav_control.core import so3
from paduav_control.core.schema import STREAMS
from paduav_control.core.types import BodyState

from .dynamics import PaduavDynamics
from .feedback_delays import FeedbackDelays
from .integrator import mul_exp, rkmk4_step
from .plant_truth import plant_model, plant_tree, PlantModel  # noqa: F401 - re-exported

try:  # the compiled kernel (setup.py builds it); the Python reference works without it
    from . import _physics
except ImportError:  # pragma: no cover - exercised only where the extension is not built
    _physics = None

PHYSICS_BACKENDS = ('auto', 'compiled', 'python')

FIELDS = {'position': 'p', 'velocity': 'v', 'attitude': 'q', 'angular_velocity': 'omega',
          'joint_angle': 'beta', 'joint_rate': 'beta_dot'}   # stream -> BodyState field



class SimWorld:
    """PADUAV plant with actuator limits and lag, disturbance and noisy sensors.

    Parameters
    ----------
    params : paduav_control.core.params.PaduavParams
        The controller's model: ``.vehicle`` (Table 1) and ``.raw``, the validated tree with
        the ``sim``, ``hinge``, ``delays``, ``noise`` and ``disturbance`` sections.
    seed : int
        Seed of the noise and disturbance generators.
    ideal : bool
        Turn off noise, delays, disturbance and rotor lag.
    plant : PlantModel, optional
        The true vehicle (default: :func:`plant_model` of ``params``).
    events : list of dict
        Validated scenario events (``gust``, ``thrust_loss``, ``sensor_dropout``;
        ``docs/scenarios.md``).
    """

    def __init__(self, params, seed=0, ideal=False, plant=None, events=()):
        raw = params.raw
        self.params = params
        self.plant = plant if plant is not None else plant_model(params)
        self.vehicle = self.plant.vehicle
        self.ideal = bool(ideal)
        self.sim_cfg = dict(raw['sim'])
        self.sim_cfg['rotor_time_constant'] = self.plant.rotor_time_constant
        self.sim_cfg['clip_torque'] = self.plant.clip_torque
        self.delays = dict(raw['delays'])
        self.noise = dict(raw['noise'])
        self.dist_cfg = dict(raw['disturbance'])
        if self.ideal:
            self.delays = dict.fromkeys(self.delays, 0.0)
            self.noise = dict.fromkeys(self.noise, 0.0)
            self.dist_cfg = {'force': [0.0] * 3, 'torque': [0.0] * 3, 'force_std': 0.0,
                             'torque_std': 0.0, 'resample_period': 1.0}
            self.sim_cfg['rotor_time_constant'] = 0.0
        self.events = list(events)
        self._gusts = [e for e in self.events if e['type'] == 'gust']
        self._losses = [e for e in self.events if e['type'] == 'thrust_loss']
        self._dropouts = [e for e in self.events if e['type'] == 'sensor_dropout']
        self.dynamics = PaduavDynamics.from_vehicle(self.vehicle, hinge=self.plant.hinge)
        self.physics_backend = self._choose_backend(self.sim_cfg['physics_backend'])
        self._kconst = (self.dynamics.kernel_constants()
                        if self.physics_backend == 'compiled' else None)
        self.h = 1.0 / float(self.sim_cfg['physics_rate_hz'])
        self.control_period = 1.0 / float(self.sim_cfg['control_rate_hz'])
        self.t_max = float(self.vehicle.thrust_max)
        self.tau_max = [float(x) for x in self.vehicle.torque_max]
        self.seed = int(seed)
        std = [float(self.noise[k]) for k in STREAMS]
        # per-sample standard deviations (16,) of sense(), None when there is no noise
        self._noise_std = (None if self.ideal or all(x == 0.0 for x in std)
                           else np.repeat(std, (3, 3, 3, 3, 2, 2)))
        self.reset(BodyState())

    @staticmethod
    def _choose_backend(requested):
        """``'compiled'`` or ``'python'`` for ``sim.physics_backend`` (auto | compiled | python).

        ``compiled`` runs the RKMK4 substeps in ``paduav_sim._physics`` (C, the same
        arithmetic as :func:`~paduav_sim.integrator.rkmk4_step` with
        :meth:`~paduav_sim.dynamics.PaduavDynamics.accel`, bit for bit); ``python`` runs that
        reference; ``auto`` takes the compiled kernel when it is built and warns otherwise.
        """
        if requested not in PHYSICS_BACKENDS:
            raise ValueError(f'sim.physics_backend: {requested!r} is not one of '
                             f'{", ".join(PHYSICS_BACKENDS)}')
        if requested == 'python':
            return 'python'
        if _physics is None:
            if requested == 'compiled':
                raise RuntimeError('sim.physics_backend: compiled, but the extension '
                                   'paduav_sim._physics is not built (colcon build needs a C '
                                   'compiler and the Python headers)')
            warnings.warn('paduav_sim._physics is not built: using the pure-Python physics '
                          '(about 20 times slower)', RuntimeWarning, stacklevel=3)
            return 'python'
        return 'compiled'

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
        self._eff = self._cmd     # what the rotors make (a thrust loss scales it)
        self._held = {}           # sensor dropouts: stream -> last delivered value
        self._gust = (None, None)
        self._act = [0.0, 0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]   # after the rotor lag
        self.rejected = 0
        self.saturated = 0
        self._dist_next = self._t0
        self._dist_force = None
        self._dist_torque = None
        self._base_force = self._base_torque = None
        self._update_disturbance()

    @property
    def t(self):
        """Simulation time [s]."""
        return self._t0 + self._steps * self.h

    def _world_velocity(self):
        R = self._R
        v = self._zeta
        return [R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
                R[6] * v[0] + R[7] * v[1] + R[8] * v[2]]

    def state_lists(self):
        """The true state as new lists of floats ``(p, v, q, omega, beta, beta_dot)``.

        The values of :meth:`true_state` (same units and frames) without building arrays: for
        per-step logging.
        """
        z = self._zeta
        return (list(self._p), self._world_velocity(), list(so3.matrix_flat_to_quat(self._R)),
                z[3:6], list(self._beta), z[6:8])

    def true_state(self):
        """True state as BodyState (v world frame, omega body frame) stamped at ``t``."""
        v = self._zeta
        return BodyState(p=np.array(self._p), v=np.array(self._world_velocity()),
                         q=np.array(so3.matrix_flat_to_quat(self._R)), omega=np.array(v[3:6]),
                         beta=np.array(self._beta), beta_dot=np.array(v[6:8]), t=self.t)

    def rotation(self):
        """True body-to-world rotation (3, 3)."""
        return np.array(self._R).reshape(3, 3)

    def is_finite(self):
        """False once the state has a NaN or Inf (or entries so large that their sum is)."""
        x = sum(self._p) + sum(self._R) + sum(self._beta) + sum(self._zeta)
        return x - x == 0.0     # NaN and +-Inf give NaN here

    def energy(self):
        """Total mechanical energy [J] of the true state."""
        return self.dynamics.energy(self.rotation(), self._p, self._beta, self._zeta)

    @property
    def commanded(self):
        """Held commands after validation and clipping ``(T1, T2, tau1 (3,), tau2 (3,))``."""
        c = self._cmd
        return c[0], c[1], np.array(c[2]), np.array(c[3])

    def commanded_lists(self):
        """:attr:`commanded` as floats and lists ``(T1, T2, tau1, tau2)`` (for logging)."""
        c = self._cmd
        return c[0], c[1], list(c[2]), list(c[3])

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
            torque = cmd.torque
            if type(torque) is np.ndarray and torque.dtype == np.float64 and \
                    torque.shape == (3,):
                torque = torque.tolist()        # the usual case: the same floats, cheaper
            else:
                torque = [float(x) for x in np.asarray(torque, dtype=float).reshape(3)]
            isfinite = math.isfinite
            if not (isfinite(thrust) and isfinite(torque[0]) and isfinite(torque[1]) and
                    isfinite(torque[2])):
                self.rejected += 1
                return False
            vals.append((thrust, torque))
        new = []
        clip = self.sim_cfg['clip_torque']
        m0, m1, m2 = self.tau_max
        for thrust, torque in vals:
            tc = min(max(thrust, 0.0), self.t_max)
            if tc != thrust:
                self.saturated += 1
            if clip:
                torque = [min(max(torque[0], -m0), m0), min(max(torque[1], -m1), m1),
                          min(max(torque[2], -m2), m2)]
            new.append((tc, tuple(torque)))
        self._cmd = [new[0][0], new[1][0], new[0][1], new[1][1]]
        self._eff = self._cmd
        if self._losses:
            self._eff = self._after_thrust_loss(self._cmd)
        return True

    def _after_thrust_loss(self, cmd):
        """The commands scaled by the active thrust losses (factor on T_i and tau_i)."""
        t = self.t
        scale = [1.0, 1.0]
        for e in self._losses:
            end = e['t0'] + e['duration'] if e.get('duration') is not None else math.inf
            if e['t0'] <= t + 1e-12 and t < end - 1e-12:
                scale[e['subplane'] - 1] *= e['factor']
        if scale == [1.0, 1.0]:
            return cmd
        return [cmd[0] * scale[0], cmd[1] * scale[1], tuple(x * scale[0] for x in cmd[2]),
                tuple(x * scale[1] for x in cmd[3])]

    def gust(self, t):
        """Gust force [N, world] and torque [N m, body] at ``t`` [s] (None when zero).

        ``step``: the peak during ``[t0, t0 + duration)``; ``one_cosine``: the peak times
        ``(1 - cos(2 pi (t - t0) / duration)) / 2`` over the same interval.
        """
        f = np.zeros(3)
        n = np.zeros(3)
        for e in self._gusts:
            x = (t - e['t0']) / e['duration']
            if not 0.0 <= x < 1.0:
                continue
            w = 1.0 if e['shape'] == 'step' else 0.5 * (1.0 - math.cos(2.0 * math.pi * x))
            f += w * np.asarray(e['force'], dtype=float)
            n += w * np.asarray(e['torque'], dtype=float)
        return (tuple(f.tolist()) if np.any(f != 0.0) else None,
                tuple(n.tolist()) if np.any(n != 0.0) else None)

    def _combine_disturbance(self):
        """The disturbance acting now: the persistent one plus the gust."""
        gf, gn = self._gust

        def add(a, b):
            if a is None or b is None:
                return a if b is None else b
            return (a[0] + b[0], a[1] + b[1], a[2] + b[2])
        self._dist_force = add(self._base_force, gf)
        self._dist_torque = add(self._base_torque, gn)

    def apply_actuator_outputs(self, thrusts, torques):
        """Hold thrusts (2,) [N] and torques (2, 3) [N m, subplane FLU] of an actuator model.

        The hook of ``scenario --actuation autopilot`` (:mod:`paduav_sim.autopilot.chain`):
        the simulated flight controllers' rotors are the actuators, with their own limits and
        lag, so nothing is clipped here. A non-finite value is a model fault: ValueError.
        """
        vals = [float(thrusts[0]), float(thrusts[1])] + [float(x) for x in torques[0]] + \
            [float(x) for x in torques[1]]
        if not all(map(math.isfinite, vals)):
            raise ValueError(f'actuator outputs are not finite: {vals}')
        self._cmd = [vals[0], vals[1], tuple(vals[2:5]), tuple(vals[5:8])]
        self._eff = self._after_thrust_loss(self._cmd) if self._losses else self._cmd

    def _update_disturbance(self):
        cfg = self.dist_cfg
        f = np.asarray(cfg['force'], dtype=float).reshape(3)
        n = np.asarray(cfg['torque'], dtype=float).reshape(3)
        if float(cfg['force_std']) > 0.0:
            f = f + self.rng_dist.normal(0.0, float(cfg['force_std']), 3)
        if float(cfg['torque_std']) > 0.0:
            n = n + self.rng_dist.normal(0.0, float(cfg['torque_std']), 3)
        self._base_force = tuple(float(x) for x in f) if np.any(f != 0.0) else None
        self._base_torque = tuple(float(x) for x in n) if np.any(n != 0.0) else None
        self._combine_disturbance()
        self._dist_next = self.t + float(cfg['resample_period'])

    def advance(self, duration):
        """Integrate ``round(duration / h)`` physics steps with the held commands.

        Each step first moves the actuator outputs towards the commands (first-order lag,
        ``sim.rotor_time_constant``), resamples the disturbance when its period is up, then
        takes one RKMK4 step, in the backend of :attr:`physics_backend`; both give the same
        bits.
        """
        n = int(round(float(duration) / self.h))
        tau_r = float(self.sim_cfg['rotor_time_constant'])
        alpha = 1.0 - math.exp(-self.h / tau_r) if tau_r > 0.0 else 1.0
        resample = float(self.dist_cfg['force_std']) > 0.0 or \
            float(self.dist_cfg['torque_std']) > 0.0
        if self._gusts:
            self._gust = self.gust(self.t + 0.5 * n * self.h)
            self._combine_disturbance()
        if self.physics_backend == 'compiled':
            self._advance_compiled(n, alpha, resample)
            return
        accel = self.dynamics.accel
        cmd = self._eff
        act = self._act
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

    def _advance_compiled(self, n, alpha, resample):
        """:meth:`advance` through ``_physics.advance``, in chunks between resamplings."""
        x = array.array('d', self._p + self._R + self._beta + self._zeta)
        a = self._act
        act = array.array('d', (a[0], a[1], *a[2], *a[3]))
        c = self._eff
        cmd = array.array('d', (c[0], c[1], *c[2], *c[3]))
        h = self.h
        done = 0
        while done < n:
            if resample and self.t >= self._dist_next - 1e-12:
                self._update_disturbance()
            k = n - done
            nxt = self._dist_next - 1e-12
            if resample and math.isfinite(nxt):   # (never fires at an Inf/NaN time, as above)
                # j: the first later step at which the check above fires (the same float
                # comparison as the Python loop's); this chunk stops before it
                t0, s0 = self._t0, self._steps
                j = max(1, math.ceil((nxt - t0) / h) - s0)
                while j > 1 and t0 + (s0 + j - 1) * h >= nxt:
                    j -= 1
                while not t0 + (s0 + j) * h >= nxt:
                    j += 1
                k = min(k, j)
            fd, nd = self._dist_force, self._dist_torque
            flags = (0 if fd is None else 1) | (0 if nd is None else 2)
            dist = array.array('d', (fd or (0.0, 0.0, 0.0)) + (nd or (0.0, 0.0, 0.0)))
            _physics.advance(self._kconst, x, act, cmd, dist, flags, alpha, h, k)
            self._steps += k
            done += k
        v = x.tolist()
        self._p, self._R, self._beta, self._zeta = v[0:3], v[3:12], v[12:14], v[14:22]
        v = act.tolist()
        self._act = [v[0], v[1], v[2:5], v[5:8]]

    # ------------------------------------------------------------------ sensors
    def sense(self):
        """Noisy undelayed measurement of the true state, stamped at ``t`` (BodyState).

        Noise (std from ``noise:``): additive Gaussian on p, v (world), omega (body), beta,
        beta_dot; attitude ``R_meas = R exp(hat(n))`` with ``n`` Gaussian per body axis.
        The generator draws 16 normals per call in a fixed order. During a sensor dropout the
        dropped streams repeat the last value they delivered (stamped ``t``).
        """
        sample = self._sense()
        if self._dropouts:
            self._apply_dropouts(sample)
        return sample

    def _apply_dropouts(self, sample):
        t = self.t
        dropped = set()
        for e in self._dropouts:
            if e['t0'] <= t + 1e-12 and t < e['t0'] + e['duration'] - 1e-12:
                dropped.update(e['streams'])
        for stream, name in FIELDS.items():
            if stream in dropped and stream in self._held:
                setattr(sample, name, self._held[stream].copy())
            else:
                self._held[stream] = np.array(getattr(sample, name), dtype=float)

    def _sense(self):
        std = self._noise_std
        if std is None:
            return self.true_state()
        e = (self.rng_noise.standard_normal(16) * std).tolist()
        p, b, z = self._p, self._beta, self._zeta
        v = self._world_velocity()
        rm = mul_exp(self._R, e[6], e[7], e[8])
        # float sums, the same bits as the former array sums s.p + e[0:3] etc.
        return BodyState(p=np.array([p[0] + e[0], p[1] + e[1], p[2] + e[2]]),
                         v=np.array([v[0] + e[3], v[1] + e[4], v[2] + e[5]]),
                         q=np.array(so3.matrix_flat_to_quat(rm)),
                         omega=np.array([z[3] + e[9], z[4] + e[10], z[5] + e[11]]),
                         beta=np.array([b[0] + e[12], b[1] + e[13]]),
                         beta_dot=np.array([z[6] + e[14], z[7] + e[15]]), t=self.t)

    def make_delays(self):
        """A :class:`FeedbackDelays` with this world's ``delays:`` (zero when ideal)."""
        return FeedbackDelays(self.delays)
