"""Bridge against simulated PX4/ArduPilot autopilots over real UDP sockets on 127.0.0.1.

Time-dependent checks wait on events with generous timeouts; send times are read from the frames
themselves (time_boot_ms is the bridge's clock) rather than from receipt times.
"""

import math
import socket
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2
import pytest
from scipy.spatial.transform import Rotation

from paduav_control.bridge.testing.harness import Loopback, wait_for
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot
from paduav_control.core.types import SubplaneCommand

T_NED_ENU = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])


@pytest.fixture
def loop(request):
    params = getattr(request, 'param', {}) or {}
    lb = Loopback(params.get('tree'), params.get('sims'))
    assert lb.wait_up(30.0), 'links did not come up'
    yield lb
    lb.close()


class Feeder:
    """Sends commands to the bridge at ~50 Hz from a thread, like the controller would."""

    def __init__(self, bridge, make):
        self.bridge, self.make = bridge, make
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        end = time.monotonic() + 60.0
        while not self._stop.is_set() and time.monotonic() < end:
            for i in (1, 2):
                self.bridge.submit_command(self.make(i))
            time.sleep(0.02)

    def stop(self):
        self._stop.set()
        self.thread.join(2.0)


def _cmd(i, thrust=20.0, q=None, omega=(0.1, 0.2, 0.3), torque=(0.1, 0.2, 0.3)):
    if q is None:
        q = Rotation.from_euler('ZYX', [20.0 * i, -35.0, 5.0], degrees=True).as_quat()
    return SubplaneCommand(subplane=i, thrust=thrust, torque=np.array(torque, float),
                           q_d=np.asarray(q, float), omega_d=np.array(omega, float))


def _send_time(link, msg):
    """Bridge clock time [s] at which the setpoint frame was built."""
    if msg.get_type() == 'SET_ACTUATOR_CONTROL_TARGET':
        return link.t0 + msg.time_usec * 1e-6
    return link.t0 + msg.time_boot_ms * 1e-3


def test_attitude_thrust_frames_in_ned_frd(loop):
    """Decoded SET_ATTITUDE_TARGET: q is the commanded attitude in NED/FRD, rates FRD, u = T/40."""
    br, sims = loop.bridge, loop.sims
    t0 = time.monotonic()
    cmds = {i: _cmd(i, thrust=10.0 * i) for i in (1, 2)}
    feeder = Feeder(br, lambda i: cmds[i])
    try:
        for i, sim in zip((1, 2), sims):
            assert wait_for(lambda sim=sim: len(sim.messages('SET_ATTITUDE_TARGET', t0)) >= 20)
    finally:
        feeder.stop()
    n = 0
    for i, sim in zip((1, 2), sims):
        r_expected = T_NED_ENU @ Rotation.from_quat(cmds[i].q_d).as_matrix() @ T_FLU_FRD
        for m in sim.messages('SET_ATTITUDE_TARGET', t0):
            assert m.target_system == i and m.target_component == 1
            assert m.get_srcSystem() == i and m.get_srcComponent() == 191
            assert m.type_mask == 7          # attitude + thrust, rates ignored (no feed-forward)
            w, x, y, z = m.q
            np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).as_matrix(), r_expected,
                                       atol=1e-6)
            np.testing.assert_allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate],
                                       [0.0, 0.0, 0.0], atol=1e-6)
            assert math.isclose(m.thrust, 10.0 * i / 40.0, abs_tol=1e-6)
            n += 1
    assert n >= 40


@pytest.mark.parametrize('loop', [{'tree': {
    'subplane1': {'profile': 'actuator_controls', 'torque_max_nm': [2.0, 2.0, 0.5]},
    'subplane2': {'profile': 'rates_thrust',
                  'thrust_calibration': {'type': 'table', 'u': [0, 0.5, 1],
                                         'thrust_n': [0, 10, 40]}}}}], indirect=True)
def test_actuator_and_rates_profiles(loop):
    """actuator_controls: torque FLU -> FRD / max; rates_thrust: attitude ignored, table curve."""
    br, sims = loop.bridge, loop.sims
    t0 = time.monotonic()
    cmds = {1: _cmd(1, thrust=30.0, torque=(0.4, 0.5, -0.6)),
            2: _cmd(2, thrust=25.0, omega=(-0.5, 1.0, 2.0))}
    feeder = Feeder(br, lambda i: cmds[i])
    try:
        assert wait_for(lambda: len(sims[0].messages('SET_ACTUATOR_CONTROL_TARGET', t0)) >= 10)
        assert wait_for(lambda: len(sims[1].messages('SET_ATTITUDE_TARGET', t0)) >= 10)
    finally:
        feeder.stop()
    for m in sims[0].messages('SET_ACTUATOR_CONTROL_TARGET', t0):
        assert m.group_mlx == 0 and m.target_system == 1
        np.testing.assert_allclose(m.controls[:4], [0.2, -0.25, 1.0, 0.75], atol=1e-6)
    assert br.status(1).saturations > 0          # yaw -0.6 N m FLU = +0.6 FRD > 0.5: clipped
    assert not sims[0].messages('SET_ATTITUDE_TARGET', t0)
    for m in sims[1].messages('SET_ATTITUDE_TARGET', t0):
        assert m.type_mask == 128
        np.testing.assert_allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate],
                                   [-0.5, -1.0, -2.0], atol=1e-6)
        assert math.isclose(m.thrust, 0.5 + 0.5 * 15.0 / 30.0, abs_tol=1e-6)


def test_stale_and_nan_commands_never_reach_the_wire(loop):
    br, sims = loop.bridge, loop.sims
    link = br.link(1)
    # One command, then silence: nothing may be sent that was built after it went stale.
    t_sub = time.monotonic()
    assert br.submit_command(_cmd(1, thrust=12.0)) is None
    assert wait_for(lambda: 'stale' in br.status(1).safe_reason, 3.0)
    assert br.status(1).safe_action_active
    time.sleep(0.5)
    sent = sims[0].messages('SET_ATTITUDE_TARGET', t_sub)
    assert sent, 'the fresh command was never streamed'
    for m in sent:
        assert _send_time(link, m) <= t_sub + br.cfg.command_timeout_s + 1e-3
    assert len(sent) <= br.cfg.command_timeout_s * br.cfg.stream_rate_hz + 2
    # A NaN command replaces the last good one: streaming stops at once, NaN is never sent.
    good = _cmd(1, thrust=8.0)
    feeder = Feeder(br, lambda i: good if i == 1 else _cmd(2))
    assert wait_for(lambda: br.status(1).streaming and not br.status(1).safe_action_active)
    feeder.stop()
    t_nan = time.monotonic()
    assert 'not finite' in br.submit_command(_cmd(1, thrust=33.0, torque=(0, math.nan, 0)))
    assert br.submit_command(_cmd(1, thrust=math.inf)) is not None
    st = br.status(1)
    assert st.safe_action_active and 'rejected' in st.safe_reason and st.commands_rejected == 2
    time.sleep(0.5)
    for m in sims[0].messages('SET_ATTITUDE_TARGET', t_nan - 1.0):
        vals = [*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust]
        assert all(math.isfinite(v) for v in vals)
        assert not math.isclose(m.thrust, 33.0 / 40.0, abs_tol=1e-4)
        assert _send_time(link, m) <= t_nan + 1e-3
    assert not br.status(1).streaming


@pytest.mark.parametrize('loop', [{'tree': {
    'subplane1': {'safe_action': 'level_hover', 'hover_thrust_n': 12.0},
    'subplane2': {'safe_action': 'level_hover', 'hover_thrust_n': 12.0}}}], indirect=True)
def test_level_hover_safe_action(loop):
    br, sims = loop.bridge, loop.sims
    sims[0].q = list(Rotation.from_euler('z', 40, degrees=True).as_quat()[[3, 0, 1, 2]])
    assert wait_for(lambda: br.status(1).orientation_valid)
    time.sleep(0.2)
    t0 = time.monotonic()
    assert wait_for(lambda: len(sims[0].messages('SET_ATTITUDE_TARGET', t0)) >= 10)
    assert br.status(1).safe_action_active
    for m in sims[0].messages('SET_ATTITUDE_TARGET', t0):
        w, x, y, z = m.q
        r = Rotation.from_quat([x, y, z, w])
        assert math.isclose(r.as_matrix()[2, 2], 1.0, abs_tol=1e-6)     # level
        assert math.isclose(r.as_euler('ZYX', degrees=True)[0], 40.0, abs_tol=1e-3)
        assert math.isclose(m.thrust, 0.3, abs_tol=1e-6)
    assert wait_for(lambda: len(sims[1].messages('SET_ATTITUDE_TARGET', t0)) >= 10)  # both
    # Without a fresh attitude the heading is unknown: level hover is not sent then.
    sims[0].attitude_enabled = False
    assert wait_for(lambda: 'no fresh ATTITUDE' in br.status(1).safe_reason, 5.0)
    assert not br.status(1).streaming


def test_arming_is_both_or_neither(loop):
    br, sims = loop.bridge, loop.sims
    sims[1].refuse_arm = 'Arming denied: test refusal'
    ok, msg = br.arm()
    assert not ok
    assert 'subplane 2' in msg and 'Arming denied: test refusal' in msg
    assert 'subplane 1 disarmed again' in msg
    assert wait_for(lambda: not sims[0].armed and not sims[1].armed)
    sims[1].refuse_arm = ''
    sims[0].refuse_arm = 'Arming denied: other side'
    ok, msg = br.arm()
    assert not ok and 'subplane 1' in msg and 'subplane 2 disarmed again' in msg
    assert not sims[0].armed and not sims[1].armed
    sims[0].refuse_arm = ''
    # No answer at all from subplane 2 (ACKs lost beyond the retries): neither stays armed.
    sims[1].drop_acks = br.cfg.command_retries + 1
    ok, msg = br.arm()
    assert not ok and 'no COMMAND_ACK' in msg, msg
    assert wait_for(lambda: not sims[0].armed and not sims[1].armed)
    # Lost ACKs within the retry budget: retried with increasing confirmation, then armed.
    sims[1].drop_acks = 2
    n0 = len(sims[1].commands)
    ok, msg = br.arm()
    assert ok, msg
    assert sims[0].armed and sims[1].armed and br.status(1).armed and br.status(2).armed
    assert [c[3] for c in sims[1].commands[n0:n0 + 3]] == [0, 1, 2]
    ok, msg = br.disarm()
    assert ok and not sims[0].armed and not sims[1].armed


@pytest.mark.parametrize('loop', [{'tree': {'offboard_loss_timeout_s': 0.5,
                                            'failsafe_policy': 'stop_streaming'}}],
                         indirect=True)
def test_offboard_both_or_neither_and_failover(loop):
    """failsafe_policy stop_streaming: the firmware's own offboard-loss failsafe acts."""
    br, sims = loop.bridge, loop.sims
    assert wait_for(lambda: not br.offboard_blockers(), 10.0), br.offboard_blockers()
    ok, msg = br.set_offboard()
    assert not ok and 'no fresh setpoint stream' in msg
    assert not [c for s in sims for c in s.commands if c[1] == 176]   # no mode command sent
    feeder = Feeder(br, _cmd)
    try:
        assert wait_for(lambda: br.status(1).streaming and br.status(2).streaming)
        time.sleep(1.1)                                       # PX4 wants > 2 Hz for a second
        sims[1].refuse_mode = 'Offboard refused: test'
        ok, msg = br.set_offboard()
        assert not ok and 'subplane 2 refused OFFBOARD' in msg and 'back in POSCTL' in msg, msg
        assert not sims[0].in_offboard and not sims[1].in_offboard
        sims[1].refuse_mode = ''
        ok, msg = br.set_offboard()
        assert ok, msg
        assert sims[0].in_offboard and sims[1].in_offboard
        assert br.status(1).mode == 'OFFBOARD'
    finally:
        feeder.stop()
    # Commands stop: the bridge stops streaming (0.2 s), the autopilot fails over (0.5 s).
    assert wait_for(lambda: sims[0].failovers and sims[1].failovers, 5.0)
    assert wait_for(lambda: br.status(1).mode == 'AUTO.LOITER', 5.0)
    assert 'offboard signal lost' in br.status(1).last_statustext


def test_sim_refuses_offboard_without_stream():
    """The simulated autopilot's own rule: OFFBOARD needs a setpoint stream above 2 Hz."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(('127.0.0.1', 0))
    gcs.settimeout(0.2)
    sim = SimAutopilot(f'udpout:127.0.0.1:{gcs.getsockname()[1]}', sysid=7).start()
    mav = mavlink2.MAVLink(None, srcSystem=7, srcComponent=191)
    parser = mavlink2.MAVLink(None)
    try:
        def ask():
            gcs.sendto(mav.command_long_encode(7, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(mav),
                       sim.address)
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                try:
                    data, _ = gcs.recvfrom(65535)
                except socket.timeout:
                    continue
                for m in parser.parse_buffer(data) or []:
                    if m.get_type() == 'COMMAND_ACK' and m.command == 176:
                        return m.result
            return None
        assert ask() == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        for _ in range(30):                                  # 10 Hz for 3 s
            gcs.sendto(mav.set_attitude_target_encode(0, 7, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.3)
                       .pack(mav), sim.address)
            time.sleep(0.1)
        assert ask() == mavlink2.MAV_RESULT_ACCEPTED
        assert sim.in_offboard
        assert wait_for(lambda: sim.failovers, 3.0)          # stream stopped: COM_OF_LOSS_T
    finally:
        sim.stop()
        gcs.close()


@pytest.mark.parametrize('loop', [{'tree': {'heartbeat_timeout_s': 1.0}}], indirect=True)
def test_heartbeat_loss_detected_within_timeout(loop):
    br, sims = loop.bridge, loop.sims
    feeder = Feeder(br, _cmd)
    try:
        assert wait_for(lambda: br.status(2).streaming)
        sims[1].heartbeats_enabled = False
        assert wait_for(lambda: not br.status(2).link_up, 5.0)
        link = br.link(2)
        t_down = [t for t, e in link.events if e.startswith('link down')][-1]
        delay = t_down - link.last_heartbeat_t
        assert br.cfg.heartbeat_timeout_s <= delay <= br.cfg.heartbeat_timeout_s + 1.0, delay
        st = br.status(2)
        assert st.safe_action_active and st.safe_reason == 'link down' and not st.streaming
        # the other subplane keeps its link and its stream (an event wait, not a timing bound:
        # a loaded machine may briefly stall the feeder past the 0.2 s command timeout)
        assert wait_for(lambda: br.status(1).link_up and br.status(1).streaming, 5.0)
        assert not br.status(2).link_up
        ok, msg = br.arm()
        assert not ok and 'link down on subplane 2' in msg
        assert not [c for c in sims[0].commands if c[1] == 400]   # nothing sent to arm
        sims[1].heartbeats_enabled = True
        assert wait_for(lambda: br.status(2).link_up and br.status(2).streaming, 5.0)
    finally:
        feeder.stop()


def test_foreign_system_ids_ignored_and_never_answered(loop):
    br, sims = loop.bridge, loop.sims
    rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rogue.bind(('127.0.0.1', 0))
    rogue.setblocking(False)
    mav = mavlink2.MAVLink(None, srcSystem=99, srcComponent=1)
    spoof = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)   # right id, wrong address
    port = br.link(1).transport.local_address[1]
    before = br.status(1)
    feeder = Feeder(br, _cmd)
    try:
        for _ in range(100):
            for m, src in ((mav.heartbeat_encode(2, 12, 129, 6 << 16, 4), mav),
                           (mav.command_ack_encode(400, 0, 0, 0, 1, 191), mav),
                           (spoof.heartbeat_encode(2, 12, 129, 6 << 16, 4), spoof)):
                rogue.sendto(m.pack(src), ('127.0.0.1', port))
            time.sleep(0.005)
        time.sleep(0.3)
    finally:
        feeder.stop()
    st = br.status(1)
    assert st.rx_foreign >= 300 - 5
    assert not st.armed and st.mode == before.mode
    assert br.link(1).transport.peer == sims[0].address
    with pytest.raises(BlockingIOError):
        rogue.recvfrom(65535)                                 # nothing was sent to it
    rogue.close()


def test_udpin_sends_nothing_before_the_configured_autopilot_appears():
    from paduav_control.bridge.bridge import Bridge
    from paduav_control.bridge.config import config_from_tree
    br = Bridge(config_from_tree({'subplane1': {'url': 'udpin:127.0.0.1:0', 'target_system': 5},
                                  'subplane2': {'url': 'udpin:127.0.0.1:0'}}))
    br.start()
    wrong = SimAutopilot(f'udpout:127.0.0.1:{br.link(1).transport.local_address[1]}',
                         sysid=6).start()
    try:
        br.submit_command(_cmd(1))
        time.sleep(1.5)
        assert not br.status(1).link_up
        assert br.status(1).rx_foreign > 10
        assert not wrong.received                             # not even a HEARTBEAT
        assert br.link(1).tx_counts == {}
    finally:
        br.stop()
        wrong.stop()


KEY = bytes(range(32))


def test_signing(tmp_path):
    """A bridge with a key accepts only signed frames; the shared-key peer decodes ours."""
    from paduav_control.bridge.testing.harness import Loopback as Lb
    keyfile = tmp_path / 'k.key'
    keyfile.write_text(KEY.hex())
    lb = Lb({'subplane1': {'signing_key_file': str(keyfile)},
             'subplane2': {'signing_key_file': str(keyfile)}},
            [{'signing_key': KEY}, {}])          # subplane 2's autopilot does not sign
    try:
        assert wait_for(lambda: lb.bridge.status(1).link_up, 5.0)
        time.sleep(1.5)
        assert not lb.bridge.status(2).link_up
        assert lb.bridge.status(2).rx_bad > 0
        t0 = time.monotonic()
        feeder = Feeder(lb.bridge, _cmd)
        try:
            assert wait_for(lambda: lb.sims[0].messages('SET_ATTITUDE_TARGET', t0))
        finally:
            feeder.stop()
        assert lb.sims[0].bad_frames == 0
        assert lb.bridge.status(1).rx_bad == 0
        assert not lb.sims[1].messages('SET_ATTITUDE_TARGET')
    finally:
        lb.close()


@pytest.mark.parametrize('loop', [{'tree': {'subplane2': {'autopilot': 'ardupilot'}},
                                   'sims': [{}, {}]}], indirect=True)
def test_mixed_px4_and_ardupilot_modes(loop):
    """Mode numbers follow each subplane's autopilot type: PX4 main mode 6, ArduCopter 20."""
    br, sims = loop.bridge, loop.sims
    assert br.status(2).mode == 'STABILIZE'
    feeder = Feeder(br, _cmd)
    try:
        assert wait_for(lambda: br.status(1).streaming and br.status(2).streaming)
        time.sleep(1.1)
        ok, msg = br.set_offboard()
        assert ok, msg
        assert sims[0].custom_mode == 6 << 16 and sims[1].custom_mode == 20
        assert br.status(2).mode == 'GUIDED_NOGPS' and br.status(1).mode == 'OFFBOARD'
        setmode = [c for c in sims[1].commands if c[1] == 176][-1]
        assert setmode[2][:2] == (1.0, 20.0)
    finally:
        feeder.stop()
