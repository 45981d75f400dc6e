"""MAVLink 2 signing: keys on a pymavlink ``MAVLink`` object and the outgoing timestamp.

The signature timestamp (``common.xml``, "Message signing") counts 10 us units since
2015-01-01 00:00 UTC and must increase strictly per link; a receiver accepts a new stream only
if its timestamp is not much older than its own. pymavlink increments ``signing.timestamp`` by
one per signed frame and never looks at the clock again, which falls behind real time by about
1 s per second of uptime. :class:`SigningClock` resynchronises it from the wall clock before
each send (never moving it back, so it stays strictly increasing) and tells when the wall clock
itself is implausible (before 2015 plus a margin, e.g. a board without a real-time clock) or far
from the timestamps the autopilot signs with.
"""

import time

SIGNING_EPOCH = 1420070400          # s, 2015-01-01 00:00 UTC in Unix time
UNITS_PER_S = 100000                # 10 us units
MIN_PLAUSIBLE_UNIX = 1704067200     # s, 2024-01-01: a wall clock before this is wrong
MAX_PEER_OFFSET_S = 60.0            # s, peer timestamp this far from ours: a clock is off


def signing_timestamp(wall=time.time):
    """Current signing timestamp (10 us units since 2015-01-01) from the wall clock."""
    return int(max(wall() - SIGNING_EPOCH, 0.0) * UNITS_PER_S)


def setup_signing(mav, key, link_id, sign_outgoing, allow_unsigned, wall=time.time):
    """Configure signing on pymavlink ``mav`` (a sender or a parser)."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = sign_outgoing
    mav.signing.link_id = link_id
    mav.signing.timestamp = signing_timestamp(wall)
    mav.signing.allow_unsigned_callback = (lambda _mav, _msgid: True) if allow_unsigned \
        else None


class SigningClock:
    """Keeps a sender's signing timestamp on the wall clock, strictly increasing.

    Parameters
    ----------
    wall : callable
        Wall-clock seconds since the Unix epoch (``time.time``).
    """

    def __init__(self, wall=time.time):
        self.wall = wall
        self.resyncs = 0
        self.peer_offset_s = None   # s, autopilot's signing time minus ours (last seen)

    def before_send(self, mav):
        """Move ``mav.signing.timestamp`` up to the wall clock (never down)."""
        now = signing_timestamp(self.wall)
        if now > mav.signing.timestamp:
            mav.signing.timestamp = now
            self.resyncs += 1

    def observe_peer(self, timestamp):
        """Record the autopilot's signing timestamp of a received frame (10 us units)."""
        self.peer_offset_s = timestamp / UNITS_PER_S - (self.wall() - SIGNING_EPOCH)

    def problem(self):
        """Why the clocks are not trustworthy for signing, or '' when they are."""
        if self.wall() < MIN_PLAUSIBLE_UNIX:
            day = time.strftime('%Y-%m-%d', time.gmtime(self.wall()))
            return (f'system clock implausible ({day}): set it (NTP/RTC), signed frames will '
                    'be rejected as too old')
        if self.peer_offset_s is not None and abs(self.peer_offset_s) > MAX_PEER_OFFSET_S:
            return (f'autopilot signing clock {self.peer_offset_s:+.0f} s from ours '
                    f'(more than {MAX_PEER_OFFSET_S:.0f} s): one of the clocks is far off')
        return ''
