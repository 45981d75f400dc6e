"""Supervision, pair policy, heading alignment and firmware checks, deterministic.

The bridge and the simulated autopilots run on one simulated clock (``bridge.testing.rig``),
no sockets.

Every latency claim is measured in the simulation's time from the frames themselves: the time
the stand-in sent the first frame that shows the change (``SimAutopilot.sent``) or its last
frame before a silence, against the time the bridge latched the fault (``Fault.t``).
"""

import math

import numpy as np
import pytest

from paduav_control.bridge.modes import custom_mode_matches, px4_custom_mode
from paduav_control.bridge.testing.rig import Rig

REPORT_S = 0.5   # s, the required report latency
LATENCIES = {}   # name -> s, printed at the end of the module (pytest -s)

px4_mode = {'POSCTL': px4_custom_mode(3), 'AUTO.LAND': px4_custom_mode(4, 6),
            'AUTO.LOITER': px4_custom_mode(4, 3), 'OFFBOARD': px4_custom_mode(6)}
MIXED = {'subplane2': {'autopilot': 'ardupilot'}}


def _record(name, value):
    LATENCIES[name] = value
    print(f'report latency {name}: {value * 1000:.1f} ms (sim time)')
    assert 0.0 <= value <= REPORT_S, (name, value)


def _engaged(tree=None, sims=None):
    rig = Rig(tree, sims)
    rig.engage()
    rig.run(0.3)
    assert all(lk.sup.expect_armed and lk.sup.expect_offboard for lk in rig.bridge.links)
    return rig


def _setpoints_after(sim, t):
    return [m for (ts, m) in sim.received if ts > t and m.get_type() == 'SET_ATTITUDE_TARGET']


def test_rc_mode_change_reported_and_partner_lands():
    rig = _engaged()
    b, (s1, s2) = rig.bridge, rig.sims
    t_change = rig.clock()
    s2.rc_mode_change('POSCTL')
    assert rig.run_until(lambda: b.link(2).fault is not None, 2.0)
    t_frame = s2.first_sent('HEARTBEAT', t_change, lambda a, m: m == px4_mode['POSCTL'])
    fault = b.link(2).fault
    assert fault.kind == 'mode_left' and 'POSCTL' in fault.text
    _record('rc_mode_change', fault.t - t_frame)
    st = b.status(2)
    assert st.fault.startswith('ERROR mode_left') and st.safe_reason.startswith('ERROR')
    # Both or neither: subplane 1 latches 'partner' and is commanded to its failsafe mode.
    assert b.link(1).fault.kind == 'partner'
    assert rig.run_until(lambda: s1.custom_mode == px4_mode['AUTO.LAND'], 2.0)
    assert s2.custom_mode == px4_mode['POSCTL']     # the pilot's choice is left alone
    t = rig.clock()
    rig.run(1.0)
    assert not _setpoints_after(s1, t) and not _setpoints_after(s2, t)
    assert all('re-engage' in b.status(i).safe_reason for i in (1, 2))


def test_one_way_link_loss_px4_failsafe_reported():
    """The bridge's frames to subplane 1 are lost: PX4 leaves OFFBOARD after COM_OF_LOSS_T."""
    rig = _engaged()
    b, (s1, s2) = rig.bridge, rig.sims
    t_cut = rig.clock()
    rig.transports[0].cut_to_sim = True
    assert rig.run_until(lambda: b.link(1).fault is not None, 3.0)
    t_frame = s1.first_sent('HEARTBEAT', t_cut, lambda a, m: m == px4_mode['AUTO.LOITER'])
    assert t_frame is not None and t_frame - t_cut >= 0.99   # COM_OF_LOSS_T
    assert b.link(1).fault.kind == 'mode_left'
    _record('one_way_loss', b.link(1).fault.t - t_frame)
    assert b.link(1).link_up     # the link itself still looks up: supervision is what tells
    assert rig.run_until(lambda: s2.custom_mode == px4_mode['AUTO.LAND'], 2.0)


def test_one_way_loss_towards_the_bridge_is_silence():
    """Subplane 1's frames no longer reach the bridge (it still hears us): silent, both act."""
    rig = _engaged()
    b, (s1, s2) = rig.bridge, rig.sims
    t_cut = rig.clock()
    rig.transports[0].cut_from_sim = True
    assert rig.run_until(lambda: b.link(1).fault is not None, 2.0)
    last = max(t for (t, *_rest) in s1.sent if t <= t_cut)
    assert b.link(1).fault.kind == 'silent'
    _record('one_way_loss_to_bridge', b.link(1).fault.t - last)
    assert rig.run_until(lambda: s2.custom_mode == px4_mode['AUTO.LAND'], 2.0)
    # The bridge stopped streaming to subplane 1 too, so its own failsafe follows.
    assert rig.run_until(lambda: s1.failovers, 3.0)


def test_reboot_in_flight_reported_never_resumed_and_reengaged():
    rig = _engaged()
    b, (s1, s2) = rig.bridge, rig.sims
    t_reboot = rig.clock()
    s1.reboot(downtime_s=3.0)
    assert rig.run_until(lambda: b.link(1).fault is not None, 2.0)
    fault = b.link(1).fault
    last = max(t for (t, *_rest) in s1.sent if t <= t_reboot)
    assert fault.kind == 'silent' and fault.evidence_t == pytest.approx(last, abs=1e-9)
    _record('reboot_silence', fault.t - last)
    assert rig.run_until(lambda: s2.custom_mode == px4_mode['AUTO.LAND'], 2.0)
    # Back from the reboot: disarmed, POSCTL, time since boot restarted. Nothing is streamed.
    assert rig.run_until(lambda: b.link(1).sup.reboots == 1, 6.0)
    t_back = rig.clock()
    assert not s1.armed and s1.custom_mode == px4_mode['POSCTL']
    assert 'rebooted' in b.link(1).fault.text
    rig.run(1.0)
    assert not _setpoints_after(s1, t_reboot)
    assert b.status(1).link_up and b.status(1).fault
    # Re-engaging takes the services again, and then streaming resumes.
    ok, msg = rig.call(b.arm)
    assert ok, msg
    ok, msg = rig.call(b.set_offboard)
    assert ok, msg
    assert _setpoints_after(s1, t_back) and s1.custom_mode == px4_mode['OFFBOARD']
    assert b.link(1).fault is None and b.link(1).sup.engaged


def test_ardupilot_reboot_streams_requested_again():
    """ArduCopter comes back from a reboot without ATTITUDE_QUATERNION: asked for it again."""
    rig = _engaged(MIXED)
    b, (s1, s2) = rig.bridge, rig.sims
    t_reboot = rig.clock()
    s2.reboot(downtime_s=2.0)
    assert rig.run_until(lambda: b.link(2).fault is not None, 2.0)
    assert b.link(2).fault.kind == 'silent'
    assert rig.run_until(lambda: s1.custom_mode == px4_mode['AUTO.LAND'], 2.0)
    assert rig.run_until(lambda: b.link(2).sup.reboots == 1, 6.0)
    # Off after the boot, on again because the bridge asked once the autopilot reappeared.
    assert [c for c in s2.commands if c[0] > t_reboot + 2.0 and c[1] == 511 and c[2][0] == 31]
    assert s2.intervals[31] == pytest.approx(1.0 / rig.cfg.attitude_rate_hz)
    assert 'rebooted' in b.link(2).fault.text


def test_unrequested_disarm_reported():
    rig = _engaged()
    b, s1 = rig.bridge, rig.sims[0]
    t0 = rig.clock()
    s1.armed = False
    s1.send_heartbeat()
    assert rig.run_until(lambda: b.link(1).fault is not None, 2.0)
    t_frame = s1.first_sent('HEARTBEAT', t0, lambda a, m: not a)
    assert b.link(1).fault.kind == 'disarmed'
    _record('disarm', b.link(1).fault.t - t_frame)


def test_our_own_disarm_is_no_fault():
    rig = _engaged()
    ok, msg = rig.call(rig.bridge.disarm)
    assert ok, msg
    rig.run(0.5)
    assert all(lk.fault is None for lk in rig.bridge.links)
    rig.commanding = False           # the engagement ended with it: stale commands are no fault
    rig.run(1.0)
    assert all(lk.fault is None for lk in rig.bridge.links)


@pytest.mark.parametrize('faulted', [1, 2])
def test_mixed_pair_mode_change_is_symmetric(faulted):
    """PX4 + ArduCopter: whichever one leaves offboard, the other goes to its LAND mode."""
    rig = _engaged(MIXED)
    b, sims = rig.bridge, rig.sims
    other = 3 - faulted
    t0 = rig.clock()
    sims[faulted - 1].rc_mode_change('POSCTL' if faulted == 1 else 'ALT_HOLD')
    assert rig.run_until(lambda: b.link(faulted).fault is not None, 2.0)
    t_frame = sims[faulted - 1].first_sent('HEARTBEAT', t0,
                                           lambda a, m: m == sims[faulted - 1].custom_mode)
    _record(f'mixed_mode_change_{faulted}', b.link(faulted).fault.t - t_frame)
    land = px4_mode['AUTO.LAND'] if other == 1 else 9
    assert rig.run_until(lambda: sims[other - 1].custom_mode == land, 2.0)


def test_controller_stops_both_land_together():
    """Stale commands in flight: one policy for the mixed pair, both to LAND at once.

    Not PX4's 1 s versus ArduCopter's 3 s reactions: the bridge commands both.
    """
    rig = _engaged(MIXED)
    s1, s2 = rig.sims
    t_stop = rig.clock()
    rig.commanding = False
    assert rig.run_until(lambda: s1.custom_mode == px4_mode['AUTO.LAND'] and s2.custom_mode == 9,
                         3.0)
    t1 = s1.first_sent('HEARTBEAT', t_stop, lambda a, m: m == px4_mode['AUTO.LAND'])
    t2 = s2.first_sent('HEARTBEAT', t_stop, lambda a, m: m == 9)
    assert abs(t1 - t2) < 0.05, (t1, t2)
    assert t1 - t_stop < rig.cfg.command_timeout_s + 0.1
    assert not s1.failovers and not s2.failovers   # the bridge acted before either firmware


def test_stop_streaming_policy_firmware_failsafes_at_the_aligned_timeout():
    """failsafe_policy stop_streaming: each firmware reacts itself, after the same 1 s."""
    rig = _engaged(dict(MIXED, failsafe_policy='stop_streaming'))
    s1, s2 = rig.sims
    t_stop = rig.clock()
    rig.commanding = False
    assert rig.run_until(lambda: s1.failovers and s2.failovers, 3.0)
    assert abs(s1.failovers[0] - s2.failovers[0]) < 0.05
    assert 1.0 <= s1.failovers[0] - t_stop <= 1.0 + rig.cfg.command_timeout_s + 0.05
    assert s1.custom_mode == px4_mode['AUTO.LOITER']          # PX4: COM_OBL_RC_ACT mode
    flown = s2.flown_setpoint()                               # ArduCopter: level, climb 0
    assert s2.custom_mode == 20 and flown.failsafe and flown.climb_rate == 0.0
    assert np.allclose(np.abs(flown.q[1:3]), 0.0)


def test_heading_offset_estimated_rotated_and_limited():
    rig = Rig()
    b, (s1, s2) = rig.bridge, rig.sims
    s1.heading_offset = math.radians(25.0)
    assert rig.run_until(lambda: b.status(1).heading_known, 3.0)
    t_known = rig.clock()
    assert math.degrees(b.status(1).heading_offset) == pytest.approx(25.0, abs=0.05)
    assert abs(b.status(2).heading_offset) < 1e-6
    # The joint estimate is not fooled by the offset.
    beta, off = b.joint_estimate(1)
    assert abs(beta) < 1e-6 and off < 1e-6
    ok, msg = rig.call(b.set_offboard)
    assert not ok and 'heading offset 25.0 deg beyond 10.0' in msg and not s1.in_offboard
    # A change of the offset is reported within 0.5 s of the first frame showing it.
    t_change = rig.clock()
    s1.heading_offset = math.radians(6.0)
    assert rig.run_until(lambda: abs(math.degrees(b.status(1).heading_offset) - 6.0) < 0.5,
                         2.0)
    _record('heading_offset_change', rig.clock() - t_change)
    del t_known
    rig.run(1.0)
    ok, msg = rig.call(b.set_offboard)
    assert ok, msg
    # q_d (yaw 0 in ENU) reaches subplane 1 rotated by the offset, subplane 2 unrotated.
    t = rig.clock()
    rig.run(0.2)
    for sim, expect in ((s1, 6.0), (s2, 0.0)):
        m = _setpoints_after(sim, t)[-1]
        w, x, y, z = m.q
        yaw_ned = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        # ENU yaw 0 (east) is NED yaw 90 deg; a +6 deg ENU offset is -6 deg in NED.
        assert yaw_ned == pytest.approx(90.0 - expect, abs=0.3), (sim.sysid, yaw_ned)


def test_heading_unknown_without_odometry_refuses_offboard():
    rig = Rig()
    rig.bridge.set_body_attitude = lambda *a, **k: None   # no /paduav/odom
    rig.run(1.0)
    ok, msg = rig.call(rig.bridge.set_offboard)
    assert not ok and 'heading offset unknown' in msg


def test_external_heading_mode_aligns_the_autopilot():
    rig = Rig({'heading_alignment': 'external_heading'})
    s1 = rig.sims[0]
    s1.fuse_external_heading = True
    s1.heading_offset = math.radians(20.0)
    assert rig.run_until(lambda: abs(s1.heading_offset) < math.radians(0.5), 5.0)
    assert rig.bridge.link(1).external_heading_sent > 0
    assert rig.run_until(lambda: abs(rig.bridge.status(1).heading_offset) < math.radians(1.0),
                         3.0)


def test_ardupilot_attitude_stream_requested_and_guid_options_checked():
    rig = Rig(MIXED, [{}, {'params': {'GUID_OPTIONS': 0.0}}])
    b, s2 = rig.bridge, rig.sims[1]
    assert s2.intervals[31] == 0.0          # ArduCopter: off until asked
    assert rig.run_until(lambda: b.link(2).attitude_t is not None, 3.0)
    req = [c for c in s2.commands if c[1] == 511 and c[2][0] == 31]
    assert req and req[0][2][1] == pytest.approx(1e6 / rig.cfg.attitude_rate_hz)
    assert rig.run_until(lambda: 'GUID_OPTIONS' in b.link(2).params, 3.0)
    rig.run(0.5)
    ok, msg = rig.call(b.set_offboard)
    assert not ok and 'climb rate' in msg and s2.custom_mode == 0
    s2.params['GUID_OPTIONS'] = 8.0
    b.link(2).params.pop('GUID_OPTIONS')
    assert rig.run_until(lambda: b.link(2).params.get('GUID_OPTIONS') == 8.0, 3.0)
    ok, msg = rig.call(b.set_offboard)
    assert ok, msg
    assert s2.custom_mode == 20
    flown = s2.setpoint
    assert flown.kind == 'attitude' and math.isnan(flown.climb_rate) and flown.thrust > 0.3


def test_misaligned_offboard_loss_timeouts_refused():
    rig = Rig(MIXED, [{}, {'com_of_loss_t': 3.0}])
    rig.run(1.5)
    ok, msg = rig.call(rig.bridge.set_offboard)
    assert not ok and 'GUID_TIMEOUT = 3 s' in msg and not rig.sims[0].in_offboard


def test_firmware_mismatch_blocks_every_mode_command():
    rig = Rig(None, [{}, {'autopilot': 'ardupilot'}])   # configured px4, is an ArduCopter
    b, s2 = rig.bridge, rig.sims[1]
    assert rig.run_until(lambda: b.link(2).sup.autopilot_matches is False, 3.0)
    for service in (b.arm, b.set_offboard):
        ok, msg = rig.call(service)
        assert not ok and 'configured px4' in msg
    assert not [c for c in s2.commands if c[1] in (176, 400)]
    assert not rig.sims[0].armed


@pytest.mark.parametrize('action', ['terminate', 'disarm'])
def test_emergency_needs_confirmation_and_stops_both(action):
    rig = _engaged()
    b, sims = rig.bridge, rig.sims
    ok, msg = rig.call(b.emergency, action, False)
    assert not ok and 'not confirmed' in msg and all(s.armed for s in sims)
    ok, msg = rig.call(b.emergency, action, True)
    assert ok, msg
    assert not any(s.armed for s in sims)
    cmd = 185 if action == 'terminate' else 400
    for s in sims:
        last = [c for c in s.commands if c[1] == cmd][-1]
        assert last[2][:2] == ((1.0, 0.0) if action == 'terminate' else (0.0, 21196.0))
    assert all(lk.fault.kind == 'emergency' for lk in b.links)


def test_type_mask_as_the_firmware_reads_it():
    rig = _engaged(MIXED)
    s1, s2 = rig.sims
    for sim in (s1, s2):
        sp = sim.flown_setpoint()
        assert sp is not None and sp.kind == 'attitude' and sp.type_mask == 7
        assert np.all(np.isnan(sp.rates))     # no rate feed-forward unless chosen
    ff = _engaged({'subplane1': {'rate_feedforward': True},
                   'subplane2': {'autopilot': 'ardupilot', 'rate_feedforward': True}})
    sp1, sp2 = (s.flown_setpoint() for s in ff.sims)
    assert sp1.type_mask == 0 and sp1.rates[2] == pytest.approx(-0.1, abs=1e-6)  # PX4 yaw ff
    assert sp2.type_mask == 0 and sp2.rates == pytest.approx([0.0, 0.0, -0.1], abs=1e-6)


def test_mode_matching_helpers():
    assert custom_mode_matches('px4', px4_mode['OFFBOARD'], px4_mode['OFFBOARD'])
    assert not custom_mode_matches('px4', px4_mode['OFFBOARD'], px4_mode['POSCTL'])
