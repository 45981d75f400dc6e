"""Outgoing setpoints of one subplane link: on arrival, the keep-alive stream, the safe action.

A mixin of :class:`paduav_control.bridge.link.SubplaneLink` (its state and lock); split out so
that each module holds one responsibility. Rules: a setpoint is sent only from a validated
command younger than ``command_timeout_s``, only while the link is up and no supervision fault is
latched; otherwise the subplane is in its safe action (``stop_streaming`` or ``level_hover``,
nothing at all under a fault) and says why.
"""

import math

from paduav_control.bridge import frames, heading, setpoint as sp

ATTITUDE_FRESH_S = 1.0  # s, max ATTITUDE_QUATERNION age for the level-hover heading


class SetpointStream:
    """Setpoint streaming for :class:`~paduav_control.bridge.link.SubplaneLink`."""

    # ----------------------------------------------------------------- commands in
    def submit_command(self, cmd, now=None):
        """Take the controller's latest command for this subplane.

        Parameters
        ----------
        cmd : paduav_control.core.types.SubplaneCommand
        now : float, optional
            Receipt time [s, the link's clock]; staleness is measured from it.

        Returns
        -------
        str or None
            None when accepted, else the rejection reason (the command is not sent and the
            subplane goes to its safe action until a valid command arrives).
        """
        now = self.clock() if now is None else now
        with self.lock:
            self.commands_received += 1
            reason = sp.validate(cmd, self.cfg)
            setpoint = None
            if reason is None:
                try:
                    setpoint = sp.encode(cmd, self.cfg, self.heading_correction(now))
                except (ValueError, FloatingPointError) as exc:
                    reason = f'cannot encode: {exc}'
            if reason is not None:
                self.commands_rejected += 1
                self.command = None
                self.command_setpoint = None
                self.command_t = None
                self.rejected_reason = reason
                self.events.append((now, f'command rejected: {reason}'))
                self._safe(now, 'rejected command: ' + reason)
                if self.cfg.safe_action == 'stop_streaming':
                    self.streaming = False
                return reason
            if setpoint.saturated or bool(cmd.saturated):
                self.saturations += 1
            self.command = cmd
            self.command_t = now
            self.command_setpoint = setpoint
            self.rejected_reason = ''
            if self.bcfg.send_on_arrival and self.link_up:
                self._send_on_arrival(now)
            return None

    def _send_on_arrival(self, now):
        """Send the new command's setpoint now, at most ``max_send_rate_hz``.

        The stream timer stays the keep-alive and the staleness guard: it is pushed back one
        stream period after this send, so with commands arriving faster than
        ``stream_rate_hz`` every setpoint leaves on arrival and the timer never fires. A command
        arriving sooner than ``1 / max_send_rate_hz`` after the last setpoint waits for the
        timer, moved to the end of that gap (the newest command then goes out).
        """
        gap = 1.0 / self.bcfg.max_send_rate_hz
        # clock: lockstep (a simulation): the clock stands still while the simulation waits
        # for this very setpoint, and the simulation paces the commands (one per step), so the
        # cap is not applied: it could only hold the setpoint back for good.
        if self.last_stream_t is not None and now - self.last_stream_t < gap and \
                self.bcfg.clock != 'lockstep':
            self.next_stream_t = min(self.next_stream_t, self.last_stream_t + gap)
            return
        self._stream(now)
        if self.streaming:
            self.arrival_sends += 1
        self.next_stream_t = now + 1.0 / self.bcfg.stream_rate_hz

    def _safe(self, now, reason):
        if not self.safe_action_active or self.safe_reason != reason:
            self.events.append((now, f'safe action {self.cfg.safe_action}: {reason}'))
        self.safe_action_active = True
        self.safe_reason = reason

    def _stream_blocker(self, now):
        fault = self.sup.fault
        if fault is not None:
            return f'ERROR {fault.kind}: {fault.text}; re-engage with set_offboard'
        if not self.link_up:
            return 'link down'
        if self.rejected_reason:
            return 'rejected command: ' + self.rejected_reason
        if self.command_t is None:
            return 'no command yet'
        if now - self.command_t > self.bcfg.command_timeout_s:
            return f'stale command (older than {self.bcfg.command_timeout_s:.3g} s)'
        return None

    def _stream(self, now):
        reason = self._stream_blocker(now)
        if reason is None:
            setpoint = self.command_setpoint
            if self.safe_action_active:
                self.events.append((now, 'fresh command: streaming'))
            self.safe_action_active = False
            self.safe_reason = ''
        else:
            setpoint = None
            if (self.link_up and self.sup.fault is None
                    and self.cfg.safe_action == 'level_hover'):
                # Level at the current heading; without a fresh attitude the heading is unknown
                # and a level setpoint could command a yaw turn, so nothing is sent then.
                if self.attitude_t is not None and now - self.attitude_t <= ATTITUDE_FRESH_S:
                    yaw = frames.yaw_of(frames.quat_enu_flu_to_ned_frd(self.attitude_q))
                    setpoint = sp.level_hover(self.cfg, yaw)
                else:
                    reason += '; no fresh ATTITUDE_QUATERNION: not streaming'
            self._safe(now, reason)
        if setpoint is None:
            self.streaming = False
            return
        self._send(self._setpoint_message(setpoint, now))
        self.setpoints_sent += 1
        self.last_stream_t = now
        self.last_sent_setpoint = setpoint
        self.streaming = True

    def _setpoint_message(self, s, now):
        cfg = self.cfg
        usec, ms = int((now - self.t0) * 1e6), self.time_boot_ms(now)
        if self.bcfg.setpoint_time == 'command_stamp' and self.command is not None:
            usec = int(round(float(self.command.t) * 1e6))   # the command's stamp
            ms = int(round(float(self.command.t) * 1e3)) & 0xFFFFFFFF
        if s.kind == sp.KIND_ACTUATOR:
            return self.mav.set_actuator_control_target_encode(
                usec, 0, cfg.target_system, cfg.target_component, [float(c) for c in s.controls])
        return self.mav.set_attitude_target_encode(
            ms, cfg.target_system, cfg.target_component, s.type_mask,
            [float(c) for c in s.q], float(s.rates[0]), float(s.rates[1]), float(s.rates[2]),
            float(s.thrust))

    def heading_correction(self, now):
        """Heading offset [rad] to rotate ``q_d`` by (``heading_alignment: rotate``), else 0."""
        if self.bcfg.heading_alignment != 'rotate' or not self.heading.samples:
            return 0.0
        return self.heading.offset

    def _send_external_heading(self, now):
        """``external_heading``: tell the autopilot its attitude with the body's heading.

        ODOMETRY (PX4 EKF2 external vision yaw, ArduPilot VISO) with the position and velocity
        unknown (NaN) and ``q`` = the autopilot's own attitude rotated by ``-offset`` (FRD->NED).
        """
        if self.attitude_q is None or not self.heading.known(now):
            return
        q_ros = heading.to_autopilot_frame(self.attitude_q, -self.heading.offset)
        q = frames.mavlink_q_from_ros(q_ros)
        nan = math.nan
        cov = [nan] + [0.0] * 20
        self._send(self.mav.odometry_encode(
            int((now - self.t0) * 1e6), 1, 12, nan, nan, nan, [float(c) for c in q], nan, nan,
            nan, nan, nan, nan, cov, cov, 0, 0, 100))
        self.external_heading_sent += 1
