"""Two subplane autopilots in the loop over MAVLink 2 / UDP, as PX4 SITL instances (issue 15).

``stack --actuation mavlink --profile P`` puts the real ``mavlink_bridge`` node between the
controller and the plant. In the plant process each subplane is one simulated PX4 made of the
project's two halves, composed here:

- the protocol: :class:`paduav_control.bridge.testing.sim_autopilot.SimAutopilot` (HEARTBEAT,
  ATTITUDE_QUATERNION, COMMAND_LONG arming and mode changes, PARAM_*, the offboard failsafe),
  one UDP socket per subplane sending to the bridge's ``udpin`` port, as PX4 SITL's offboard
  link does;
- the flight dynamics: the subplane flight controllers of
  :class:`paduav_sim.autopilot.chain.AutopilotActuation` (attitude and rate loops, mixer,
  motors, own estimate), whose rotor outputs act on the plant.

Clock (deterministic flight): before the flight the autopilots' clock runs with the wall clock
(boot, HEARTBEATs, the bridge's parameter reads, offboard entry, arming); from the flight's
start it is the plant's simulation time plus that pre-flight offset, so every stream and
failsafe of the flight is stepped with the plant. The bridge stamps each setpoint with the
stamp of the command it encodes (``setpoint_time: command_stamp``: ``time_boot_ms`` =
t_k in ms), so the plant knows which step a setpoint belongs to: step k advances only when both
autopilots hold a setpoint keyed t_k (:meth:`SitlAutopilots.ready`), and that setpoint is given
to the flight controller at t_k, exactly as the in-process chain gives it (``scenario
--actuation autopilot``). Keep-alive re-sends of an older step never replace a newer setpoint.

A subplane flies its setpoints only while armed and in OFFBOARD (``SimAutopilot.
flown_setpoint``); otherwise its flight controller gets nothing new and falls back on its own
rules (disarmed: motors off; no setpoint for COM_OF_LOSS_T: level at the estimated heading).
"""

import os
import time

import numpy as np

from paduav_control.bridge import frames
from paduav_control.bridge.setpoint import KIND_ACTUATOR, KIND_ATTITUDE, Setpoint
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot
from paduav_control.core import so3

from .autopilot.chain import AutopilotActuation
from .autopilot.params import load_autopilot_params

SETPOINT_MESSAGES = ('SET_ATTITUDE_TARGET', 'SET_ACTUATOR_CONTROL_TARGET')
FAULTS = ('mode_change', 'reboot', 'silent', 'disarm')


def setpoint_from_message(msg):
    """The bridge :class:`Setpoint` a SET_ATTITUDE_TARGET / SET_ACTUATOR_CONTROL_TARGET carries.

    Returns ``(key_ms, setpoint)``: ``key_ms`` is the message's ``time_boot_ms`` (or
    ``time_usec`` // 1000), the sender's time the setpoint belongs to.
    """
    if msg.get_type() == 'SET_ACTUATOR_CONTROL_TARGET':
        controls = [float(c) for c in msg.controls]
        return int(msg.time_usec) // 1000, Setpoint(kind=KIND_ACTUATOR, controls=controls,
                                                    thrust=controls[3])
    return int(msg.time_boot_ms), Setpoint(
        kind=KIND_ATTITUDE, type_mask=int(msg.type_mask), q=[float(c) for c in msg.q],
        rates=[float(msg.body_roll_rate), float(msg.body_pitch_rate),
               float(msg.body_yaw_rate)], thrust=float(msg.thrust))


def key_ms(ns):
    """The ``time_boot_ms`` key of a stamp [ns] (the bridge's rounding of the command stamp)."""
    return int(round(ns / 1e6)) & 0xFFFFFFFF


class SitlAutopilots:
    """The two simulated PX4 SITL instances of a plant (see the module docstring).

    Parameters
    ----------
    world : paduav_sim.world.SimWorld
    ports : (2,) UDP ports of the bridge's ``udpin`` links, subplane 1 and 2
    profile, tune : bridge profile and ``config/autopilot.yaml`` tune
    seed : autopilot sensor-noise seed (as ``scenario``'s)
    host : the bridge's host
    autopilot_config : path of the autopilot YAML (default config/autopilot.yaml)
    """

    def __init__(self, world, ports, profile='attitude_thrust', tune='stock', seed=0,
                 host='127.0.0.1', autopilot_config=None):
        self.world = world
        params = load_autopilot_params(autopilot_config)
        self.chain = AutopilotActuation(world, profile, tune, params, seed=seed)
        self.flying = False
        self._wall0 = time.monotonic()
        self._offset = 0.0
        loss = float(params.offboard.com_of_loss_t)
        self.sims = []
        for i, port in zip((1, 2), ports):
            sim = SimAutopilot(f'udpout:{host}:{int(port)}', sysid=i, autopilot='px4',
                               com_of_loss_t=loss, clock=self.now)
            sim.attitude_provider = (lambda now, i=i: self._attitude(i - 1))
            self.sims.append(sim)
        self._seen = [0, 0]
        self.keys = [None, None]          # newest setpoint key [ms] per subplane
        self.pending = [None, None]       # its Setpoint
        self.flown = [0, 0]
        self.not_flown = [0, 0]
        self._omega = [np.zeros(3), np.zeros(3)]
        self.released = [False, False]    # the bridge says it is not streaming (safe action)
        self.fault = None                 # (kind, subplane, t) to inject
        self.fault_done = None            # sim time it was injected

    def schedule_fault(self, kind, subplane, t):
        """Inject a fault into subplane ``subplane``'s autopilot at simulation time ``t`` [s].

        ``kind``: ``mode_change`` (the pilot's switch to POSCTL), ``reboot`` (silent for 2 s,
        then boots disarmed), ``silent`` (sends nothing from then on) or ``disarm`` (the
        autopilot disarms itself, e.g. a failure detector).
        """
        if kind not in FAULTS or subplane not in (1, 2):
            raise ValueError(f'fault must be one of {", ".join(FAULTS)} on subplane 1 or 2')
        self.fault = (kind, int(subplane), float(t))

    def _inject(self):
        kind, i, t = self.fault
        if self.fault_done is not None or self.world.t < t - 1e-9:
            return
        sim, now = self.sims[i - 1], self.now()
        if kind == 'mode_change':
            sim.rc_mode_change('POSCTL', now)
        elif kind == 'reboot':
            sim.reboot(2.0, now)
        elif kind == 'silent':
            sim.silent = True
        else:
            sim.armed = False
            sim.send_heartbeat()
        self.fault_done = self.world.t

    # ---------------------------------------------------------------- clock and I/O
    def now(self):
        """The autopilots' clock [s]: wall time before the flight, sim time + offset in it."""
        if self.flying:
            return self._offset + self.world.t
        return time.monotonic() - self._wall0

    def sockets(self):
        """The two UDP sockets (for a select loop)."""
        return [s.sock for s in self.sims]

    def _attitude(self, i):
        """ATTITUDE_QUATERNION of subplane ``i`` (0, 1): its own estimate and body rates (FRD).

        Before its first tick (no estimate yet) the true subplane attitude, which the estimate
        starts from.
        """
        fc = self.chain.fcs[i]
        q = fc.q_est
        if q is None:
            _, _, _, _, beta, _ = self.world.state_lists()
            R = self.world.rotation() @ so3.Ry(beta[i])
            q = frames.quat_enu_flu_to_ned_frd(so3.matrix_to_quat(R))
        return frames.xyzw_to_wxyz(q), frames.vec_flu_to_frd(self._omega[i]).tolist()

    def poll(self):
        """Read both sockets, run the protocol (streams, acks, failsafes), take new setpoints."""
        now = self.now()
        for i, sim in enumerate(self.sims):
            sim.step(now)
            with sim.lock:
                new = sim.received[self._seen[i]:]
                self._seen[i] = len(sim.received)
            for _, msg in new:
                if msg.get_type() not in SETPOINT_MESSAGES or \
                        getattr(msg, 'target_system', sim.sysid) not in (0, sim.sysid):
                    continue
                key, sp = setpoint_from_message(msg)
                if self.keys[i] is None or key >= self.keys[i] or not self.flying:
                    self.keys[i], self.pending[i] = key, sp

    # ---------------------------------------------------------------- lockstep
    def engaged(self):
        """True when both autopilots are armed and in OFFBOARD."""
        return all(s.armed and s.in_offboard for s in self.sims)

    def ready(self, ns):
        """True when both autopilots hold the setpoint of the step stamped ``ns`` [ns]."""
        if not self.flying and not self.engaged():
            return False
        k = key_ms(ns)
        return all(key == k or not self.waits_for(i) for i, key in enumerate(self.keys))

    def waits_for(self, i):
        """True when a setpoint for subplane ``i`` (0, 1) is to be expected at each step.

        Not when its autopilot flies none (disarmed, out of OFFBOARD, rebooting) or the bridge
        has said it stopped streaming to it (:attr:`released`, its safe action after a fault).
        """
        sim = self.sims[i]
        return (not self.released[i] and sim.down_until is None
                and sim.flown_setpoint() is not None)

    def start_flight(self):
        """From now on the autopilots' clock is the simulation time (plus the offset)."""
        if not self.flying:
            self._offset = self.now() - self.world.t
            self.flying = True

    def command(self, cmd1, cmd2):
        """Give each flight controller the setpoint it holds for this step (``_apply`` hook).

        The controller's commands ``cmd1``, ``cmd2`` reached the autopilots through the bridge;
        here only what the autopilots received counts.
        """
        first = not self.flying
        self.start_flight()
        t = self.world.t
        k = key_ms(round(t * 1e9))
        for i, (sim, fc) in enumerate(zip(self.sims, self.chain.fcs)):
            fc.set_armed(sim.armed)
            sp = self.pending[i]
            if sim.flown_setpoint() is None or sp is None or self.keys[i] != k:
                self.not_flown[i] += 1
                continue
            if first:   # start airborne: rotors spun up to the first thrust, as the chain does
                fc.reset(t, rotor_thrust=min(max(float(sp.thrust), 0.0), 1.0)
                         * fc.mixer.rotor_thrust_max)
            fc.set_setpoint(sp, t)
            self.flown[i] += 1
        return True

    def advance(self, duration):
        """Advance the plant and the flight controllers, then step the protocol (``_advance``)."""
        world = self.world
        self.chain.advance(duration)
        if self.fault is not None:
            self._inject()
        _, _, _, omega, beta, beta_dot = world.state_lists()
        w = np.array(omega)
        for i in range(2):
            self._omega[i] = so3.Ry(beta[i]).T @ w + np.array([0.0, beta_dot[i], 0.0])
        self.poll()

    def summary(self):
        """``summary.json`` additions: the chain's figures and the protocol's."""
        out = self.chain.summary()
        out['actuation'] = 'mavlink'
        # the companion shaping is the bridge's here (its rate_feedback, heading_alignment:
        # bridge_ros_args); the chain's own shaper and heading estimates are unused
        out['heading_offset_estimates_deg'] = None
        out['injected_fault'] = None if self.fault is None else {
            'kind': self.fault[0], 'subplane': self.fault[1], 'at_s': self.fault_done}
        for i, (sim, sub) in enumerate(zip(self.sims, out['subplanes'])):
            sub.update(protocol_mode=sim.mode, armed=bool(sim.armed),
                       steps_flown=self.flown[i], steps_not_flown=self.not_flown[i],
                       failovers=len(sim.failovers),
                       setpoints_received=sum(1 for _, m in sim.received
                                              if m.get_type() in SETPOINT_MESSAGES))
        return out

    def close(self):
        """Close both sockets."""
        for sim in self.sims:
            sim.stop()


# ------------------------------------------------------------------------ the stack's side
def _param_list(values):
    return '[' + ','.join(repr(float(v)) for v in values) + ']'


def bridge_ros_args(profile, tune, ports, host='127.0.0.1', autopilot_config=None):
    """``-p`` overrides of ``config/bridge.yaml`` for the bridge of a SITL run.

    The airframe's normalisation, as the in-process chain uses it
    (:func:`paduav_sim.autopilot.chain.bridge_subplanes`: ``torque_max_nm`` = the mixer's
    full-scale torque, a linear thrust calibration up to 4 rotor maxima), the profile, the links
    on ``host:ports``, ``setpoint_time: command_stamp`` (the lockstep key), the companion shaping
    of the tune as the chain applies it (``heading_alignment: rotate`` when its companion heading
    alignment is on and the profile is ``attitude_thrust``, else ``off``; ``rate_feedback`` with
    ``companion_k_attitude`` and the tune's rate limits for ``rates_thrust``) and
    ``clock: lockstep`` (in the flight the bridge measures its timeouts in
    simulation time, as the autopilots do; the bridge's defaults stay as on the vehicle).
    """
    from .autopilot.chain import bridge_subplanes
    params = load_autopilot_params(autopilot_config)
    tune_obj = params.tune(tune)
    sub = bridge_subplanes(params, profile)[0]
    curve = sub.thrust_curve
    heading = 'rotate' if (tune_obj.companion_heading_alignment
                           and profile == 'attitude_thrust') else 'off'
    args = ['-p', 'setpoint_time:=command_stamp', '-p', 'clock:=lockstep',
            '-p', f"heading_alignment:='{heading}'",
            '-p', f'offboard_loss_timeout_s:={float(params.offboard.com_of_loss_t)!r}',
            '-p', f'rate_feedback:={str(bool(tune_obj.companion_rate_feedback)).lower()}',
            '-p', f'rate_feedback_k:={_param_list(tune_obj.companion_k_attitude)}',
            '-p', f'rate_feedback_max:={_param_list(tune_obj.rate_max)}']
    for i, port in zip((1, 2), ports):
        pre = f'subplane{i}.'
        args += ['-p', f'{pre}url:=udpin:{host}:{int(port)}', '-p', f'{pre}autopilot:=px4',
                 '-p', f'{pre}profile:={profile}',
                 '-p', f'{pre}torque_max_nm:={_param_list(sub.torque_max_nm)}',
                 '-p', f'{pre}thrust_calibration.type:=table',
                 '-p', f'{pre}thrust_calibration.u:=[0.0,1.0]',
                 '-p', f'{pre}thrust_calibration.thrust_n:=[0.0,{float(curve.thrust_max)!r}]']
    return args


def bridge_main(argv=None):
    """``python -m paduav_sim.sitl bridge --profile P --tune T --ports A,B``: the SITL bridge.

    Becomes the ``mavlink_bridge`` node (``os.execv``, the same process, so the stack's
    signals reach it) with :func:`bridge_ros_args` for the simulated autopilots on ``A`` and
    ``B`` (``stack --actuation mavlink``, :func:`paduav_control.nodes.stack.mavlink_processes`).
    """
    import argparse
    import sys
    ap = argparse.ArgumentParser(prog='python -m paduav_sim.sitl bridge')
    ap.add_argument('--profile', required=True)
    ap.add_argument('--tune', required=True)
    ap.add_argument('--ports', required=True, help='A,B: the UDP ports of the two links')
    args = ap.parse_args(argv)
    ports = [int(x) for x in args.ports.split(',')]
    argv = [sys.executable, '-m', 'paduav_control.nodes.mavlink_bridge', '--ros-args',
            '-p', 'use_sim_time:=true'] + bridge_ros_args(args.profile, args.tune, ports)
    os.execv(sys.executable, argv)


if __name__ == '__main__':
    import sys
    if sys.argv[1:2] != ['bridge']:
        raise SystemExit('usage: python -m paduav_sim.sitl bridge --profile P --tune T '
                         '--ports A,B')
    bridge_main(sys.argv[2:])
