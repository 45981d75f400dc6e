"""Drop accounting, signing clock, configuration checks and exclusive ports."""

import io
import math
import random
import socket

from pymavlink.dialects.v20 import common as mavlink2
import pytest

from paduav_control.bridge.config import config_from_tree, ConfigError
from paduav_control.bridge.seqtrack import SeqTracker
from paduav_control.bridge.signing import setup_signing, SIGNING_EPOCH, SigningClock, UNITS_PER_S
from paduav_control.bridge.testing.harness import Loopback, wait_for
from paduav_control.bridge.transport import TransportError, UdpTransport

KEY = bytes(range(32))


# ----------------------------------------------------------------- sequence numbers
@pytest.mark.parametrize('seed', range(20))
def test_seq_tracker_counts_losses_duplicates_and_reordering(seed):
    rng = random.Random(seed)
    n = rng.randint(300, 3000)
    start = rng.randrange(256)
    sent = list(range(n))
    dropped = {k for k in sent[1:-1] if rng.random() < 0.1}
    arrivals = [k for k in sent if k not in dropped]
    # Duplicates right after their original; swaps of neighbours (late by one frame).
    out, dups = [], 0
    for k in arrivals:
        out.append(k)
        if rng.random() < 0.05:
            out.append(k)
            dups += 1
    swaps = 0
    i = 1
    while i < len(out) - 2:
        a, b = out[i], out[i + 1]
        if a != b and out[i - 1] != a and out[i + 2] != b and rng.random() < 0.05:
            out[i], out[i + 1] = b, a
            swaps += 1
            i += 3
        else:
            i += 1
    tr = SeqTracker()
    for k in out:
        tr.update((start + k) & 0xFF)
    assert tr.lost == len(dropped)
    assert tr.duplicates == dups
    assert tr.reordered == swaps


def test_seq_tracker_wrap_and_one_duplicate_is_not_255_drops():
    tr = SeqTracker()
    for s in [250, 251, 252, 253, 254, 255, 0, 1, 1, 2]:
        tr.update(s)
    assert (tr.lost, tr.duplicates, tr.reordered) == (0, 1, 0)
    tr.update(10)       # 3..9 missing
    assert tr.lost == 7
    tr.update(5)        # one of them, late
    assert (tr.lost, tr.reordered) == (6, 1)


# ----------------------------------------------------------------- signing
def _signed_timestamps(buf):
    """Signature timestamps (10 us units) of the signed MAVLink 2 frames in ``buf``."""
    out, i = [], 0
    while i < len(buf):
        assert buf[i] == 0xFD
        n = buf[i + 1]
        end = i + 10 + n + 2 + 13
        out.append(int.from_bytes(buf[end - 12:end - 6], 'little'))
        i = end
    return out


def test_signing_timestamp_follows_the_wall_clock_strictly_increasing():
    wall = [1.80e9]
    clock = SigningClock(lambda: wall[0])
    sink = io.BytesIO()
    mav = mavlink2.MAVLink(sink, srcSystem=1, srcComponent=191)
    setup_signing(mav, KEY, 1, True, False, lambda: wall[0])
    steps = [0.02] * 3000 + [-5.0] + [0.0] * 50 + [0.02] * 100   # 60 s, a step back, a burst
    for dt in steps:
        wall[0] += dt
        clock.before_send(mav)
        mav.send(mav.heartbeat_encode(18, 8, 0, 0, 4))
    ts = _signed_timestamps(sink.getvalue())
    assert len(ts) == len(steps)
    assert all(b > a for a, b in zip(ts, ts[1:]))              # strictly increasing
    # On the wall clock while it runs forward (the old per-frame increment would have
    # fallen ~60 s behind after these 3000 frames) ...
    assert abs(ts[2999] - (1.80e9 + 60.0 - SIGNING_EPOCH) * UNITS_PER_S) < 100   # 1 ms
    # ... and never moved back when the wall clock steps back: +1 per frame until it catches up.
    assert ts[-1] == ts[2999] + 151
    assert clock.problem() == ''


def test_signing_clock_far_off_is_reported():
    assert 'implausible' in SigningClock(lambda: 1.6e9).problem()     # 2020: no RTC/NTP
    clock = SigningClock(lambda: 1.80e9)
    clock.observe_peer((1.80e9 + 300.0 - SIGNING_EPOCH) * UNITS_PER_S)
    assert 'far off' in clock.problem() and '+300 s' in clock.problem()


# ----------------------------------------------------------------- configuration
def test_duplicate_endpoints_are_an_error():
    for a, b in (('udpin:127.0.0.1:14540', 'udpin:0.0.0.0:14540'),
                 ('serial:/dev/ttyS7:921600', '/dev/ttyS7'),
                 ('udpout:10.0.0.2:14550', 'udpout:10.0.0.2:14550')):
        with pytest.raises(ConfigError, match='same endpoint'):
            config_from_tree({'subplane1': {'url': a}, 'subplane2': {'url': b}})
    config_from_tree({'subplane1': {'url': 'udpin:127.0.0.1:0'},
                      'subplane2': {'url': 'udpin:127.0.0.1:0'}})   # ephemeral: fine


def test_one_policy_and_firmware_profile_checks():
    with pytest.raises(ConfigError, match='safe_action'):
        config_from_tree({'subplane2': {'safe_action': 'level_hover'}})
    with pytest.raises(ConfigError, match='SET_ACTUATOR_CONTROL_TARGET'):
        config_from_tree({'subplane2': {'autopilot': 'ardupilot',
                                        'profile': 'actuator_controls'}})
    cfg = config_from_tree({'subplane2': {'autopilot': 'ardupilot'}})
    assert (cfg.subplanes[0].failsafe_mode, cfg.subplanes[1].failsafe_mode) == \
        ('AUTO.LAND', 'LAND')


def test_hover_thrust_derived_from_the_vehicle(tmp_path):
    cfg = config_from_tree({})
    assert all(s.hover_thrust_n == pytest.approx(0.5 * 3.753 * 9.81) for s in cfg.subplanes)
    veh = tmp_path / 'paduav.yaml'
    veh.write_text('/**:\n  ros__parameters:\n    vehicle:\n      mass_subplane: 1.0\n'
                   '      mass_body: 2.0\n      gravity: 10.0\n')
    cfg = config_from_tree({'subplane1': {'hover_thrust_n': 15.0}}, base_dir=str(tmp_path))
    assert cfg.subplanes[0].hover_thrust_n == 15.0                 # explicit wins
    assert cfg.subplanes[1].hover_thrust_n == pytest.approx(20.0)  # (2 + 2 * 1) * 10 / 2
    with pytest.raises(ConfigError, match='vehicle_file'):
        config_from_tree({'vehicle_file': str(tmp_path / 'missing.yaml')})


# ----------------------------------------------------------------- exclusive ports
def test_port_theft_is_impossible_and_the_link_keeps_running():
    lb = Loopback()
    try:
        assert lb.wait_up(30.0)
        port = lb.bridge.link(1).transport.local_address[1]
        for host in ('127.0.0.1', '0.0.0.0'):
            thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            with pytest.raises(OSError) as err:
                thief.bind((host, port))
            thief.close()
            assert err.value.errno == 98   # EADDRINUSE
        # A second bridge on the same port fails at start with the URL in the error.
        with pytest.raises(TransportError, match=str(port)):
            UdpTransport(f'udpin:127.0.0.1:{port}')
        n0 = lb.bridge.status(1).rx_counts.get('HEARTBEAT', 0)
        assert wait_for(lambda: lb.bridge.status(1).rx_counts.get('HEARTBEAT', 0) >= n0 + 2,
                        10.0)
        st = lb.bridge.status(1)
        assert st.link_up and st.drops == 0 and not st.fault
    finally:
        lb.close()


def test_heading_offset_sample_is_exact_for_any_beta():
    import numpy as np
    from scipy.spatial.transform import Rotation

    from paduav_control.bridge.heading import offset_sample, to_autopilot_frame
    rng = np.random.default_rng(3)
    for _ in range(500):
        yaw, pitch, roll = rng.uniform(-math.pi, math.pi), rng.uniform(-1.4, 1.4), \
            rng.uniform(-0.5, 0.5)
        qb = Rotation.from_euler('ZYX', [yaw, pitch, roll]).as_quat()
        beta = rng.uniform(-math.pi, math.pi)
        qs = (Rotation.from_quat(qb) * Rotation.from_euler('y', beta)).as_quat()
        delta = rng.uniform(-math.pi, math.pi)
        d = offset_sample(qb, to_autopilot_frame(qs, delta))
        assert math.isclose(math.remainder(d - delta, 2 * math.pi), 0.0, abs_tol=1e-9)
