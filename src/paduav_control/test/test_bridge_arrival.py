"""Send on arrival: a command's setpoint leaves when the command arrives, rate-limited.

A :class:`SubplaneLink` on a fake transport and a fake clock (no threads, no sockets): every
frame written is decoded, so these checks are exact in time.
"""

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from paduav_control.bridge.config import config_from_tree
from paduav_control.bridge.link import SubplaneLink
from paduav_control.core.types import SubplaneCommand


class FakeTransport:
    can_send = True

    def __init__(self):
        self.frames = []
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True

    def write(self, buf):
        for msg in self.parser.parse_buffer(bytes(buf)) or []:
            self.frames.append(msg)

    def read(self):
        return []

    def pin(self, addr):
        pass

    def fileno(self):
        return None


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _link(**top):
    cfg = config_from_tree({**top, 'subplane1': {'profile': 'attitude_thrust'}})
    clock = Clock()
    tr = FakeTransport()
    link = SubplaneLink(cfg.subplanes[0], cfg, tr, clock=clock)
    link.last_heartbeat_t = clock.t          # as if the autopilot's HEARTBEAT had arrived
    link.tick(clock.t)
    assert link.link_up
    return link, tr, clock


def _setpoints(tr):
    return [m for m in tr.frames if m.get_type() == 'SET_ATTITUDE_TARGET']


def _cmd(thrust):
    return SubplaneCommand(subplane=1, thrust=thrust, torque=np.zeros(3),
                           q_d=np.array([0.0, 0.0, 0.0, 1.0]), omega_d=np.zeros(3))


def test_setpoint_leaves_on_arrival_and_the_timer_waits_a_period():
    link, tr, clock = _link(stream_rate_hz=50.0)
    link.tick(clock.t)                        # the stream tick of t0: no command yet
    assert not _setpoints(tr)
    clock.t += 0.003
    assert link.submit_command(_cmd(10.0), now=clock.t) is None
    sent = _setpoints(tr)
    assert len(sent) == 1 and link.arrival_sends == 1
    assert sent[0].time_boot_ms == link.time_boot_ms(clock.t)   # built at the arrival
    # the keep-alive timer is pushed back one stream period: nothing more until then
    clock.t += 0.019
    link.tick(clock.t)
    assert len(_setpoints(tr)) == 1
    clock.t += 0.0015
    link.tick(clock.t)
    assert len(_setpoints(tr)) == 2           # the timer re-sends the (still fresh) command


def test_rate_limit_defers_to_the_end_of_the_gap_and_sends_the_newest():
    link, tr, clock = _link(max_send_rate_hz=500.0)
    link.submit_command(_cmd(10.0), now=clock.t)
    assert len(_setpoints(tr)) == 1
    t_first = clock.t
    clock.t += 0.0005                         # < 2 ms: too soon
    link.submit_command(_cmd(11.0), now=clock.t)
    clock.t += 0.0005
    link.submit_command(_cmd(12.0), now=clock.t)
    assert len(_setpoints(tr)) == 1
    assert abs(link.next_stream_t - (t_first + 0.002)) < 1e-12
    clock.t = t_first + 0.002
    link.tick(clock.t)
    sent = _setpoints(tr)
    assert len(sent) == 2
    assert sent[1].thrust > sent[0].thrust    # the newest command (12 N), not the deferred one
    assert link.arrival_sends == 1


def test_off_means_the_stream_timer_alone():
    link, tr, clock = _link(send_on_arrival=False)
    link.tick(clock.t)
    clock.t += 0.001
    link.submit_command(_cmd(10.0), now=clock.t)
    assert not _setpoints(tr) and link.arrival_sends == 0
    clock.t = link.next_stream_t
    link.tick(clock.t)
    assert len(_setpoints(tr)) == 1


def test_nothing_on_arrival_while_the_link_is_down_or_the_command_is_bad():
    link, tr, clock = _link()
    link.link_up = False
    link.submit_command(_cmd(10.0), now=clock.t)
    assert not _setpoints(tr)
    link.link_up = True
    bad = _cmd(10.0)
    bad.thrust = float('nan')
    assert link.submit_command(bad, now=clock.t) is not None
    assert not _setpoints(tr)
