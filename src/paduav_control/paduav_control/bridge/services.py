"""The bridge's blocking services: arm, disarm, set_offboard, emergency; both or neither.

A mixin of :class:`paduav_control.bridge.bridge.Bridge` (its links, clock and locks). Each
service returns ``(success, message)``; the message says, per subplane, what happened and why.
Supervision expectations (``Supervisor.expect``) are set here: armed after a confirmed ``arm``,
in the offboard mode after a confirmed ``set_offboard``; our own disarm or mode change is never
reported as a fault. ``set_offboard`` is also how the operator re-engages after a fault: it
clears the latched faults, lets the setpoint stream run again and switches both.
"""

import math

from paduav_control.bridge.commands import (
    ARM_DISARM_FORCE,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_FLIGHTTERMINATION,
    MAV_CMD_DO_SET_MODE,
    RESULT_NAMES,
)
from paduav_control.bridge.modes import (
    custom_mode_matches,
    mode_name,
    set_mode_params,
    set_mode_params_raw,
)

GUID_OPTIONS_THRUST_AS_THRUST = 8   # ArduCopter GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust
TIMEOUT_PARAMS = {'px4': 'COM_OF_LOSS_T', 'ardupilot': 'GUID_TIMEOUT'}
TIMEOUT_TOLERANCE_S = 0.05
PRESTREAM_PERIODS = 5    # stream periods of fresh setpoints before the mode command
EMERGENCY_ACTIONS = ('disarm', 'terminate')


class BridgeServices:
    """arm / disarm / set_offboard / emergency of :class:`paduav_control.bridge.bridge.Bridge`."""

    def _ack_wait(self):
        return (self.cfg.command_retries + 1) * self.cfg.ack_timeout_s + 0.5

    def _wait_state(self, predicate, timeout):
        end = self.clock() + timeout
        while self.clock() < end:
            if predicate():
                return True
            self.sleep(0.01)
        return predicate()

    def _describe(self, link, pend, t_start):
        texts = link.statustexts_since(t_start)
        why = pend.reason or RESULT_NAMES.get(pend.result, 'no answer')
        if texts:
            why += ' (STATUSTEXT: ' + ' | '.join(repr(t) for t in texts[-3:]) + ')'
        return why

    def _both_up(self):
        down = [lk.cfg.index for lk in self.links if not lk.link_up]
        if down:
            return 'link down on subplane ' + ', '.join(map(str, down)) + '; nothing sent'
        return None

    def _firmware_mismatch(self):
        """Why a mode/arm command must not be sent: HEARTBEAT.autopilot not as configured."""
        bad = []
        for lk in self.links:
            ok = lk.sup.autopilot_matches
            if ok is not True:
                seen = 'no HEARTBEAT yet' if ok is None else \
                    f'HEARTBEAT.autopilot {lk.mav_autopilot}'
                bad.append(f'subplane {lk.cfg.index} is configured {lk.cfg.autopilot} but sent '
                           f'{seen}')
        return '; '.join(bad) + '; nothing sent' if bad else None

    def _arm_command(self, links, arm, force=False):
        params = [1.0 if arm else 0.0] + ([ARM_DISARM_FORCE] if force else [])
        pends = [lk.send_command(MAV_CMD_COMPONENT_ARM_DISARM, params) for lk in links]
        for pend in pends:
            pend.wait(self._ack_wait())
        return pends

    # ----------------------------------------------------------------- arm / disarm
    def arm(self):
        """Arm both subplanes, or neither.

        Returns
        -------
        (bool, str)
            Success, and what happened on each subplane. When one refuses (or does not answer,
            or does not report armed), the other is disarmed again and the message says why.
        """
        with self._service_lock:
            refused = self._both_up() or self._firmware_mismatch()
            if refused:
                return False, 'arm refused: ' + refused
            t0 = self.clock()
            pends = self._arm_command(self.links, True)
            ok = [p.accepted for p in pends]
            if all(ok):
                ok = [self._wait_state(lambda lk=lk: lk.armed, self.cfg.mode_confirm_timeout_s)
                      for lk in self.links]
                if all(ok):
                    for lk in self.links:
                        lk.sup.expect(armed=True)
                    return True, 'both subplanes armed'
                for lk, good in zip(self.links, ok):
                    if not good:
                        pends[lk.cfg.index - 1].reason = 'ACCEPTED but HEARTBEAT not armed'
                        pends[lk.cfg.index - 1].result = None
            parts = []
            for lk, pend, good in zip(self.links, pends, ok):
                if not good:
                    parts.append(f'subplane {lk.cfg.index} did not arm: '
                                 f'{self._describe(lk, pend, t0)}')
            # Every subplane that may be armed now (accepted, or no answer) is disarmed again.
            back = [lk for lk, pend in zip(self.links, pends)
                    if pend.result in (None, 0) or lk.armed]
            parts.append(self._safe_disarm(back))
            return False, 'arm failed, neither armed: ' + '; '.join(parts)

    def _safe_disarm(self, links, again=True):
        if not links:
            return 'nothing to undo'
        for lk in links:
            lk.sup.expect(armed=False, offboard=False)   # our disarm ends the engagement
        pends = self._arm_command(links, False)
        out = []
        for lk, pend in zip(links, pends):
            disarmed = pend.accepted and self._wait_state(
                lambda lk=lk: not lk.armed, self.cfg.mode_confirm_timeout_s)
            if disarmed:
                out.append(f'subplane {lk.cfg.index} disarmed' + (' again' if again else ''))
            else:
                out.append(f'WARNING subplane {lk.cfg.index} could NOT be disarmed '
                           f'({pend.reason or "not confirmed"}): check it')
        return ', '.join(out)

    def disarm(self):
        """Disarm both subplanes (both are always tried). Returns (both disarmed, message)."""
        with self._service_lock:
            links = [lk for lk in self.links if lk.link_up]
            down = [lk.cfg.index for lk in self.links if not lk.link_up]
            msg = self._safe_disarm(links, again=False) if links else ''
            ok = not down and 'NOT' not in msg
            if down:
                msg += ('; ' if msg else '') + 'link down on subplane ' + ', '.join(
                    map(str, down)) + ': not disarmed'
            return ok, msg

    # ----------------------------------------------------------------- offboard
    def offboard_blockers(self, now=None):
        """Reasons ``set_offboard`` would be refused now (empty when it may proceed).

        Checked per subplane: the firmware (HEARTBEAT.autopilot), the supervision streams
        (ATTITUDE_QUATERNION fresher than ``silence_timeout_s``), the heading offset (known and
        within ``max_heading_offset`` unless ``heading_alignment: off``), the offboard-loss
        timeout parameter (COM_OF_LOSS_T / GUID_TIMEOUT read and equal to
        ``offboard_loss_timeout_s``) and, on ArduPilot with a thrust profile, GUID_OPTIONS
        bit 3 (else the thrust field is read as a climb rate).
        """
        now = self.clock() if now is None else now
        cfg = self.cfg
        out = []
        for lk in self.links:
            i = lk.cfg.index
            with lk.lock:
                if lk.attitude_t is None or now - lk.attitude_t > cfg.silence_timeout_s:
                    out.append(f'subplane {i}: no ATTITUDE_QUATERNION stream (needed for '
                               'supervision and the heading offset)')
                if cfg.heading_alignment != 'off':
                    off = lk.heading.offset
                    if not lk.heading.known(now):
                        out.append(f'subplane {i}: heading offset unknown (needs /paduav/odom '
                                   'and the autopilot attitude)')
                    elif abs(off) > cfg.max_heading_offset:
                        out.append(f'subplane {i}: heading offset {math.degrees(off):.1f} deg '
                                   f'beyond {math.degrees(cfg.max_heading_offset):.1f} deg')
                name = TIMEOUT_PARAMS[lk.cfg.autopilot]
                value = lk.params.get(name)
                if value is None:
                    out.append(f'subplane {i}: {name} not read yet (PARAM_REQUEST_READ)')
                elif abs(value - cfg.offboard_loss_timeout_s) > TIMEOUT_TOLERANCE_S:
                    out.append(f'subplane {i}: {name} = {value:.3g} s, set it to '
                               f'offboard_loss_timeout_s = {cfg.offboard_loss_timeout_s:.3g} s '
                               'so that both autopilots time out alike')
                if lk.cfg.autopilot == 'ardupilot' and lk.cfg.profile != 'actuator_controls':
                    opts = lk.params.get('GUID_OPTIONS')
                    if opts is None:
                        out.append(f'subplane {i}: GUID_OPTIONS not read yet')
                    elif not int(opts) & GUID_OPTIONS_THRUST_AS_THRUST:
                        out.append(f'subplane {i}: GUID_OPTIONS = {int(opts)} lacks bit 3 (8): '
                                   'ArduCopter would read thrust as a climb rate')
        return out

    def set_offboard(self):
        """Switch both subplanes to their ``offboard_mode`` (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS).

        Both or neither: refused (nothing sent) while a link is down, the firmware does not
        match, or :meth:`offboard_blockers` names a reason. Latched supervision faults are
        cleared (this is the re-engage), the setpoint stream must then run on both (PX4 refuses
        offboard without it); when one refuses, the other goes back to ``fallback_mode``
        ('previous': the mode it was in). Returns (bool, message).
        """
        with self._service_lock:
            refused = self._both_up() or self._firmware_mismatch()
            if refused:
                return False, 'offboard refused: ' + refused
            blockers = self.offboard_blockers()
            if blockers:
                return False, 'offboard refused: ' + '; '.join(blockers) + '; nothing sent'
            for lk in self.links:
                with lk.lock:
                    lk.sup.clear()
            period = 1.0 / self.cfg.stream_rate_hz
            self._wait_state(lambda: all(lk.streaming and not lk.safe_action_active
                                         for lk in self.links), 3.0 * self.cfg.command_timeout_s)
            t_fresh = self.clock()
            self._wait_state(lambda: self.clock() - t_fresh >= PRESTREAM_PERIODS * period,
                             PRESTREAM_PERIODS * period + 1.0)
            quiet = [lk.cfg.index for lk in self.links
                     if not lk.streaming or lk.safe_action_active]
            if quiet:
                return False, ('offboard refused: no fresh setpoint stream on subplane '
                               + ', '.join(map(str, quiet)) + ' (send commands first); '
                               'nothing sent')
            t0 = self.clock()
            previous = [lk.custom_mode for lk in self.links]
            pends, expected = [], []
            for lk in self.links:
                params, cm = set_mode_params(lk.cfg.autopilot, lk.cfg.offboard_mode)
                expected.append(cm)
                pends.append(lk.send_command(MAV_CMD_DO_SET_MODE, params))
            for pend in pends:
                pend.wait(self._ack_wait())
            ok = []
            for lk, pend, cm in zip(self.links, pends, expected):
                good = pend.accepted and self._wait_state(
                    lambda lk=lk, cm=cm: custom_mode_matches(lk.cfg.autopilot, cm, lk.custom_mode),
                    self.cfg.mode_confirm_timeout_s)
                if pend.accepted and not good:
                    pend.reason = 'ACCEPTED but HEARTBEAT mode did not change'
                ok.append(good)
            if all(ok):
                for lk in self.links:
                    with lk.lock:
                        lk.sup.expect(offboard=True, armed=lk.armed)
                return True, 'both subplanes in ' + '/'.join(
                    lk.cfg.offboard_mode for lk in self.links)
            parts = [f'subplane {lk.cfg.index} refused {lk.cfg.offboard_mode}: '
                     f'{self._describe(lk, pend, t0)}'
                     for lk, pend, good in zip(self.links, pends, ok) if not good]
            for lk, pend, prev in zip(self.links, pends, previous):
                if pend.result in (None, 0):
                    parts.append(self._restore_mode(lk, prev))
            return False, 'offboard failed, neither switched: ' + '; '.join(parts)

    def _restore_mode(self, link, previous):
        ap = link.cfg.autopilot
        if link.cfg.fallback_mode == 'previous':
            params, target, name = set_mode_params_raw(ap, previous), previous, \
                mode_name(ap, previous)
        else:
            params, target = set_mode_params(ap, link.cfg.fallback_mode)
            name = link.cfg.fallback_mode
        pend = link.send_command(MAV_CMD_DO_SET_MODE, params)
        pend.wait(self._ack_wait())
        back = pend.accepted and self._wait_state(
            lambda: custom_mode_matches(ap, target, link.custom_mode),
            self.cfg.mode_confirm_timeout_s)
        if back:
            return f'subplane {link.cfg.index} back in {name}'
        return (f'WARNING subplane {link.cfg.index} could NOT be put back in {name} '
                f'({pend.reason or "not confirmed"}, now {link.mode()}): check it')

    # ----------------------------------------------------------------- emergency
    def emergency(self, action, confirmed):
        """Emergency stop of both subplanes: ``'terminate'`` or ``'disarm'`` (forced).

        ``terminate`` sends MAV_CMD_DO_FLIGHTTERMINATION (param1 = 1: motors off, the vehicle
        falls); ``disarm`` sends MAV_CMD_COMPONENT_ARM_DISARM with param2 = 21196 (disarm even
        in flight). Both subplanes are always tried, whatever their state, and stop streaming
        (an 'emergency' fault is latched). Nothing is sent unless ``confirmed`` is True.

        Returns
        -------
        (bool, str)
            True when both autopilots accepted.
        """
        if action not in EMERGENCY_ACTIONS:
            return False, f'unknown emergency action {action!r}; expected {EMERGENCY_ACTIONS}'
        if confirmed is not True:
            return False, f'emergency {action} not confirmed: call it with the confirmation set'
        for lk in self.links:
            lk.raise_fault('emergency', f'emergency {action} requested')
        if action == 'terminate':
            pends = [lk.send_command(MAV_CMD_DO_FLIGHTTERMINATION, [1.0]) for lk in self.links]
        else:
            pends = [lk.send_command(MAV_CMD_COMPONENT_ARM_DISARM, [0.0, ARM_DISARM_FORCE])
                     for lk in self.links]
        for pend in pends:
            pend.wait(self._ack_wait())
        parts = [f'subplane {lk.cfg.index}: {pend.reason or RESULT_NAMES.get(pend.result, "?")}'
                 for lk, pend in zip(self.links, pends)]
        ok = all(p.accepted for p in pends)
        head = f'emergency {action} ' + ('accepted by both' if ok else 'NOT accepted by both')
        return ok, head + ': ' + '; '.join(parts)
