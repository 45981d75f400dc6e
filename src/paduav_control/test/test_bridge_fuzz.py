"""Fuzz: >= 1e5 random and mutated MAVLink frames at a running bridge, which keeps its state.

Most frames go in-process through :meth:`SubplaneLink.ingest`, the very function the I/O thread
calls with each datagram; a further batch goes over a real UDP socket. Meanwhile the bridge is
armed, streams setpoints from a controller thread and talks to the simulated autopilots.
"""

import random
import socket
import struct
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge.testing.harness import Loopback, wait_for
from paduav_control.core.types import SubplaneCommand

IN_PROCESS_FRAMES = 100_000
SOCKET_FRAMES = 10_000
MSG_IDS = sorted(mavlink2.mavlink_map)


def _frame(rng, msgid, sysid, compid, seq, v1=False):
    """A frame with a valid CRC for ``msgid`` and a random payload (any field values)."""
    cls = mavlink2.mavlink_map[msgid]
    full = cls.unpacker.size
    n = rng.randint(1, full) if not v1 else full
    payload = rng.randbytes(n)
    if v1 and msgid < 256:
        header = bytes([0xFE, n, seq, sysid, compid, msgid])
    else:
        header = bytes([0xFD, n, 0, 0, seq, sysid, compid, msgid & 0xFF, (msgid >> 8) & 0xFF,
                        msgid >> 16])
    crc = mavlink2.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return header + payload + struct.pack('<H', crc.crc)


def _mutate(rng, frame):
    b = bytearray(frame)
    kind = rng.randrange(6)
    if kind == 0:                                   # bit flips
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif kind == 1:                                 # truncation
        b = b[:rng.randrange(1, len(b))]
    elif kind == 2:                                 # length byte lies
        b[1] = rng.randrange(256)
    elif kind == 3:                                 # signed / unknown incompat flags
        if b[0] == 0xFD:
            b[2] = rng.choice([0x01, 0x02, 0xFF])
    elif kind == 4:                                 # inserted junk
        i = rng.randrange(len(b))
        b[i:i] = rng.randbytes(rng.randint(1, 20))
    else:                                           # unknown message id
        if b[0] == 0xFD:
            b[7:10] = rng.randbytes(3)
    return bytes(b)


def _fuzz_frames(rng, count, target_sysid):
    out = []
    for k in range(count):
        r = rng.random()
        seq = k & 0xFF
        if r < 0.25:                                # valid frames from other systems
            sysid = rng.choice([s for s in range(1, 256) if s != target_sysid])
            out.append(_frame(rng, rng.choice(MSG_IDS), sysid, rng.randrange(256), seq,
                              v1=rng.random() < 0.2))
        elif r < 0.45:                              # valid frames, target system, no HEARTBEAT
            msgid = rng.choice(MSG_IDS[1:])
            out.append(_frame(rng, msgid, target_sysid, 1, seq))
        elif r < 0.8:                               # mutated frames
            out.append(_mutate(rng, _frame(rng, rng.choice(MSG_IDS), rng.randrange(256),
                                           rng.randrange(256), seq)))
        else:                                       # raw noise, with markers sprinkled in
            noise = bytearray(rng.randbytes(rng.randint(1, 300)))
            for _ in range(rng.randint(0, 3)):
                noise[rng.randrange(len(noise))] = rng.choice([0xFD, 0xFE])
            out.append(bytes(noise))
    return out


def test_fuzz_bridge_keeps_running_and_state():
    lb = Loopback()
    stop = [False]
    try:
        assert lb.wait_up(30.0), 'links did not come up'   # generous: an event, not a speed
        br, sims = lb.bridge, lb.sims
        cmd = {i: SubplaneCommand(subplane=i, thrust=16.0, torque=np.zeros(3)) for i in (1, 2)}

        def controller():          # until the test stops it: no wall-clock end to outlive
            while not stop[0]:
                for i in (1, 2):
                    br.submit_command(cmd[i])
                time.sleep(0.02)

        import threading
        feeder = threading.Thread(target=controller, daemon=True)
        feeder.start()
        assert wait_for(lambda: br.status(1).streaming and br.status(2).streaming)
        ok, msg = br.arm()
        assert ok, msg
        before = [(br.status(i).armed, br.status(i).custom_mode) for i in (1, 2)]
        peers = [lk.transport.peer for lk in br.links]
        rng = random.Random(20261212)
        frames1 = _fuzz_frames(rng, IN_PROCESS_FRAMES // 2, 1)
        frames2 = _fuzz_frames(rng, IN_PROCESS_FRAMES // 2, 2)
        t_start = time.monotonic()
        link1, link2 = br.links
        # Subplane 1: as if the garbage came from the autopilot's own address (like a noisy
        # serial line) so that target-system frames reach the handlers; subplane 2: from a
        # stranger. Several frames per call, like a datagram or a serial read.
        for k in range(0, len(frames1), 8):
            link1.ingest(b''.join(frames1[k:k + 8]), peers[0])
        for k in range(0, len(frames2), 8):
            link2.ingest(b''.join(frames2[k:k + 8]), ('127.0.0.1', 9))
        t_in = time.monotonic() - t_start
        # Real socket batch from a rogue sender at subplane 1's port.
        rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rogue.bind(('127.0.0.1', 0))
        rogue.setblocking(False)
        sock_frames = _fuzz_frames(rng, SOCKET_FRAMES, 1)
        port = link1.transport.local_address[1]
        for k in range(0, len(sock_frames), 4):
            rogue.sendto(b''.join(sock_frames[k:k + 4]), ('127.0.0.1', port))
            if k % 400 == 0:
                time.sleep(0.002)                   # let the bridge drain its socket
        t_total = time.monotonic() - t_start
        t_check = time.monotonic()
        assert wait_for(lambda: len(sims[0].messages('SET_ATTITUDE_TARGET', t_check)) > 10), (
            f'no setpoints after the fuzz ({t_total:.1f} s): faults '
            f'{[lk.fault for lk in br.links]}, events {[list(lk.events)[-5:] for lk in br.links]}')
        stop[0] = True
        feeder.join(2.0)
        n = IN_PROCESS_FRAMES + SOCKET_FRAMES
        print(f'\nfuzz: {n} frames ({IN_PROCESS_FRAMES} in-process in {t_in:.1f} s, '
              f'{IN_PROCESS_FRAMES / t_in:.0f} frames/s; {SOCKET_FRAMES} over UDP), '
              f'{t_total:.1f} s; subplane 1 rx_bad={link1.rx_bad} rx_foreign={link1.rx_foreign}'
              f' rx_errors={link1.rx_errors}; subplane 2 rx_foreign={link2.rx_foreign}')
        assert br.running and br.loop_errors == 0, br.last_loop_error
        assert all(lk.link_up for lk in br.links)
        assert [(br.status(i).armed, br.status(i).custom_mode) for i in (1, 2)] == before
        assert [lk.transport.peer for lk in br.links] == peers
        assert link1.rx_bad > 1000 and link2.rx_foreign > 1000
        for m in sims[0].messages('SET_ATTITUDE_TARGET', t_start):
            assert abs(m.thrust - 0.4) < 1e-6       # only the controller's setpoints went out
        with_sockets = sims[0].messages('SET_ATTITUDE_TARGET', t_start)
        assert len(with_sockets) > 10
        try:
            rogue.recvfrom(65535)
            raise AssertionError('the bridge answered the rogue sender')
        except BlockingIOError:
            pass
        rogue.close()
        ok, msg = br.disarm()
        assert ok, msg
    finally:
        stop[0] = True
        lb.close()
