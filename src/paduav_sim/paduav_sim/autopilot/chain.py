"""The deploy chain in-process: controller -> bridge setpoint mapping -> two autopilots -> plant.

``scenario --actuation autopilot --profile P`` replaces "apply the controller's thrust and
torque to the plant" with this chain, without sockets:

1. each :class:`~paduav_control.core.types.SubplaneCommand` (ENU/FLU, SI) goes through the
   bridge's own ROS-free functions, :func:`paduav_control.bridge.setpoint.validate` and
   :func:`~paduav_control.bridge.setpoint.encode` (FLU/ENU -> FRD/NED, thrust normalised by the
   calibration curve, type_mask of the profile), exactly what ``mavlink_bridge`` puts on the wire;
   a rejected command is not sent (the bridge's policy), so the autopilot keeps its last setpoint
   until COM_OF_LOSS_T;
2. each subplane's :class:`~paduav_sim.autopilot.flight_controller.SubplaneFlightController`
   receives the setpoint at the command's time (send on arrival, no link latency) and runs its
   loops on its own sensors, stepped with every physics step of the plant (1 kHz);
3. the rotors' summed thrust and torque are applied through
   :meth:`paduav_sim.world.SimWorld.apply_actuator_outputs` (no clipping or lag there: the
   motor model has them).

The bridge configuration is ``config/bridge.yaml``'s subplanes with the profile given and the
two values that must describe the real airframe: ``torque_max_nm`` = the allocator's full-scale
torque per axis (:attr:`QuadXMixer.torque_per_unit`, used by ``actuator_controls``) and a linear
thrust calibration up to 4 x ``rotor_thrust_max`` (the thrust-stand curve of this model).
"""

import dataclasses
import math
import os

import numpy as np

from paduav_control.bridge import frames, setpoint as bridge_setpoint
from paduav_control.bridge.calibration import ThrustCurve
from paduav_control.bridge.companion import CompanionShaper, RateAttitudeFeedback
from paduav_control.bridge.config import load_config, PROFILES, SubplaneConfig
from paduav_control.bridge.heading import HeadingOffset
from paduav_control.core import so3

from .flight_controller import SubplaneFlightController
from .params import load_autopilot_params

ACTUATIONS = ('direct', 'autopilot')


def default_bridge_config_path():
    """``config/bridge.yaml`` beside the located ``config/paduav.yaml``."""
    from paduav_control.core.params import default_config_path
    return os.path.join(os.path.dirname(default_config_path()), 'bridge.yaml')


def bridge_subplanes(params, profile, bridge_config=None):
    """The two bridge :class:`SubplaneConfig` of the chain (see the module docstring)."""
    if profile not in PROFILES:
        raise ValueError(f'profile must be one of {", ".join(PROFILES)}, got {profile!r}')
    path = bridge_config or default_bridge_config_path()
    subs = load_config(path).subplanes if os.path.isfile(path) else \
        [SubplaneConfig(index=i) for i in (1, 2)]
    af = params.airframe
    from .mixer import QuadXMixer
    per_unit = QuadXMixer(af.arm_length, af.rotor_thrust_max, af.rotor_moment_ratio)\
        .torque_per_unit
    curve = ThrustCurve.linear(4.0 * af.rotor_thrust_max)
    return [dataclasses.replace(s, profile=profile, torque_max_nm=per_unit.copy(),
                                thrust_curve=curve) for s in subs]


class AutopilotActuation:
    """Two simulated autopilots between the controller and the plant.

    Parameters
    ----------
    world : paduav_sim.world.SimWorld
    profile : 'attitude_thrust', 'rates_thrust' or 'actuator_controls'
    tune : name of a tune in ``config/autopilot.yaml`` (``stock``, ...)
    params : AutopilotParams (default: :func:`load_autopilot_params`)
    bridge_config : path of the bridge YAML (default ``config/bridge.yaml``)
    seed : seed of the autopilots' sensor noise (independent of the plant's)
    """

    def __init__(self, world, profile, tune='stock', params=None, bridge_config=None, seed=0):
        self.world = world
        self.params = params or load_autopilot_params()
        self.profile = profile
        self.tune_name = tune
        tune_obj = self.params.tune(tune)
        self.cfgs = bridge_subplanes(self.params, profile, bridge_config)
        # the motors are modelled by the autopilots: the plant's own rotor lag would double it
        world.sim_cfg['rotor_time_constant'] = 0.0
        seqs = np.random.SeedSequence([int(seed), 15]).spawn(2)
        self.fcs = [SubplaneFlightController(self.params, tune_obj, np.random.default_rng(s), i)
                    for i, s in ((1, seqs[0]), (2, seqs[1]))]
        self.h = world.h
        self.tune = tune_obj
        # the companion computer's shaping, the bridge's own code (docs/deploy_path.md)
        self.shaper = CompanionShaper(
            RateAttitudeFeedback(tune_obj.companion_k_attitude, tune_obj.rate_max)
            if tune_obj.companion_rate_feedback and profile == 'rates_thrust' else None)
        self.headings = ([HeadingOffset() for _ in range(2)]
                         if tune_obj.companion_heading_alignment and profile == 'attitude_thrust'
                         else None)
        self.measured = None
        self.rejected = [0, 0]
        self.reject_reasons = [None, None]
        self.bridge_saturated = [0, 0]
        self.commands = 0
        self._started = False

    def bind(self):
        """``(apply, advance)``: the two calls the runner makes instead of the world's."""
        return self.command, self.advance

    def observe(self, sample):
        """The step's undelayed measurement (``SimWorld.sense()``, stamped now).

        What the companion computer reads on ``/paduav/odom`` and ``/paduav/joint_states``
        (the lockstep plant publishes the same sample): the body attitude and joint angles of
        :class:`~paduav_control.bridge.companion.CompanionShaper` and the body attitude of the
        heading-offset estimate, as in ``mavlink_bridge``.
        """
        self.measured = sample
        key = self._key()
        self.shaper.attitude(key, sample.q)
        self.shaper.joints(key, sample.beta)

    def _key(self):
        return int(round(self.world.t * 1e9))

    def _heading_offset(self, i):
        """``bridge.encode``'s heading offset of subplane ``i`` [rad] (0 without alignment).

        The bridge's estimator (:class:`~paduav_control.bridge.heading.HeadingOffset`) fed with
        the autopilot's attitude estimate and the body odometry, as on ATTITUDE_QUATERNION.
        """
        if self.headings is None or self.measured is None:
            return 0.0
        q_est = self.fcs[i].q_est
        if q_est is not None:
            self.headings[i].update(self.measured.q, frames.quat_ned_frd_to_enu_flu(q_est),
                                    self.world.t)
        h = self.headings[i]
        return h.offset if h.samples else 0.0

    def command(self, cmd1, cmd2):
        """The controller's commands for the coming control period, through the bridge."""
        t = self.world.t
        self.commands += 1
        shaped = dict(self.shaper.command(1, self._key(), cmd1) +
                      self.shaper.command(2, self._key(), cmd2))
        for i, (fc, cfg) in enumerate(zip(self.fcs, self.cfgs)):
            if i + 1 not in shaped:   # no measurement at all yet: nothing sent
                continue
            cmd = shaped[i + 1]
            reason = bridge_setpoint.validate(cmd, cfg)
            if reason is not None:
                self.rejected[i] += 1
                self.reject_reasons[i] = reason
                continue
            sp = bridge_setpoint.encode(cmd, cfg, self._heading_offset(i))
            self.bridge_saturated[i] += int(sp.saturated)
            if not self._started:   # start airborne: rotors spun up to the first thrust
                fc.reset(t, rotor_thrust=min(max(float(cmd.thrust), 0.0),
                                             4.0 * fc.mixer.rotor_thrust_max) / 4.0)
            fc.set_setpoint(sp, t)
        self._started = True
        return True

    def advance(self, duration):
        """Advance the plant ``duration`` [s], the autopilots stepping with each physics step."""
        world = self.world
        n = int(round(float(duration) / self.h))
        e2 = np.array([0.0, 1.0, 0.0])
        for _ in range(n):
            _, _, _, omega, beta, beta_dot = world.state_lists()
            R = world.rotation()
            omega = np.array(omega)
            thrusts, torques = [], []
            for i, fc in enumerate(self.fcs):
                Ryb = so3.Ry(beta[i])
                thrust, torque = fc.step(self.h, R @ Ryb, Ryb.T @ omega + beta_dot[i] * e2)
                thrusts.append(thrust)
                torques.append(torque)
            world.apply_actuator_outputs(thrusts, torques)
            world.advance(self.h)

    def summary(self):
        """Per-run figures of the chain for ``summary.json``."""
        subs = []
        for i, fc in enumerate(self.fcs):
            st = fc.stats
            ticks = max(st['ticks'], 1)
            subs.append({
                'torque_saturation_pct': 100.0 * st['torque_saturated'] / ticks,
                'motor_saturation_pct': 100.0 * st['motor_saturated'] / ticks,
                'failsafe_time_s': st['failsafe_ticks'] * fc.rate_dt,
                'setpoints_accepted': st['setpoints'],
                'setpoints_ignored': st['setpoints_ignored'],
                'commands_rejected_by_bridge': self.rejected[i],
                'last_reject_reason': self.reject_reasons[i],
                'bridge_thrust_or_torque_clipped': self.bridge_saturated[i],
                'final_mode': fc.mode,
            })
        return {
            'actuation': 'autopilot', 'profile': self.profile, 'tune': self.tune_name,
            'autopilot_config': self.params.source,
            'bridge_torque_max_nm': [float(x) for x in self.cfgs[0].torque_max_nm],
            'bridge_thrust_max_n': self.cfgs[0].thrust_curve.thrust_max,
            'companion_rate_feedback': self.shaper.active,
            'companion_heading_alignment': self.headings is not None,
            'heading_offset_estimates_deg': (None if self.headings is None else
                                             [math.degrees(h.offset) if h.samples else None
                                              for h in self.headings]),
            'torque_saturation_pct': max(s['torque_saturation_pct'] for s in subs),
            'motor_saturation_pct': max(s['motor_saturation_pct'] for s in subs),
            'subplanes': subs,
        }


def make_actuation(kind, world, profile='attitude_thrust', tune='stock', config=None,
                   bridge_config=None, seed=0):
    """None for ``direct`` (the runner applies the commands itself), else the chain."""
    if kind == 'direct':
        return None
    if kind != 'autopilot':
        raise ValueError(f'actuation must be one of {", ".join(ACTUATIONS)}, got {kind!r}')
    params = load_autopilot_params(config)
    return AutopilotActuation(world, profile, tune, params, bridge_config, seed)

