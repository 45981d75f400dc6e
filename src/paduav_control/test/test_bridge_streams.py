"""Stream links: serial (through a pseudo-terminal) and TCP (loopback), with a hand-made peer."""

import os
import random
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge.bridge import Bridge
from paduav_control.bridge.config import config_from_tree
from paduav_control.core.types import SubplaneCommand


def _exchange(bridge, write, read, duration=3.0):
    """Play a PX4 (system 1) on a byte stream; return the messages the bridge sent to it."""
    ap = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    rng = random.Random(5)
    got = []
    end = time.monotonic() + duration
    next_hb = 0.0
    while time.monotonic() < end:
        now = time.monotonic()
        if now >= next_hb:
            next_hb = now + 0.2
            write(ap.heartbeat_encode(2, 12, 1, 3 << 16, 3).pack(ap))
            write(rng.randbytes(40))                 # line noise between frames
        bridge.submit_command(SubplaneCommand(subplane=1, thrust=20.0, torque=np.zeros(3)))
        data = read()
        if data:
            got.extend(m for m in parser.parse_buffer(data) or [] if m.get_type() != 'BAD_DATA')
        time.sleep(0.01)
    return got


def _tree(url):
    return {'subplane1': {'url': url, 'thrust_calibration': {'type': 'linear',
                                                             'thrust_max_n': 40.0}},
            'subplane2': {'url': 'udpin:127.0.0.1:0'}}


def test_serial_link_over_pty():
    master, slave = os.openpty()
    os.set_blocking(master, False)
    bridge = Bridge(config_from_tree(_tree(f'serial:{os.ttyname(slave)}:921600')))
    bridge.start()

    def read():
        try:
            return os.read(master, 65536)
        except BlockingIOError:
            return b''

    try:
        got = _exchange(bridge, lambda b: os.write(master, b), read)
        assert bridge.status(1).link_up
    finally:
        bridge.stop()
        os.close(master)
        os.close(slave)
    setpoints = [m for m in got if m.get_type() == 'SET_ATTITUDE_TARGET']
    assert len(setpoints) > 20
    assert all(abs(m.thrust - 0.5) < 1e-6 and m.target_system == 1 for m in setpoints)
    assert any(m.get_type() == 'HEARTBEAT' and m.type == 18 for m in got)


def test_tcp_link():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(('127.0.0.1', 0))
    server.listen(1)
    port = server.getsockname()[1]
    bridge = Bridge(config_from_tree(_tree(f'tcp:127.0.0.1:{port}')))
    server.settimeout(10.0)
    conn, _ = server.accept()
    conn.setblocking(False)
    bridge.start()

    def read():
        try:
            return conn.recv(65536)
        except BlockingIOError:
            return b''

    try:
        got = _exchange(bridge, conn.sendall, read)
        assert bridge.status(1).link_up
    finally:
        bridge.stop()
        conn.close()
        server.close()
    setpoints = [m for m in got if m.get_type() == 'SET_ATTITUDE_TARGET']
    assert len(setpoints) > 20 and all(abs(m.thrust - 0.5) < 1e-6 for m in setpoints)
