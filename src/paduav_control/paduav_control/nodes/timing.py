"""Time in the node layer: stamps, lockstep pairing, subscription delays, the steady clock.

Integer nanoseconds are the lockstep keys (exact, no float comparison).
:class:`StampSynchronizer` pairs inputs that carry the same stamp (the lockstep protocol,
``docs/node_stack.md``); :class:`DelayedSignal` applies a configured subscription delay with
:class:`paduav_control.core.delay.DelayLine`; :func:`steady_clock` runs the watchdogs while sim
time is frozen.
"""

from paduav_control.core.delay import DelayLine

try:  # ROS pieces are imported lazily so the pure helpers stay testable without rclpy.
    from builtin_interfaces.msg import Time as TimeMsg
    from rclpy.clock import Clock, ClockType
except ImportError:  # pragma: no cover - exercised only without a ROS environment
    pass

NS_PER_S = 1_000_000_000


def sec_to_ns(t):
    """Seconds (float) to integer nanoseconds, rounded to the nearest."""
    return int(round(float(t) * NS_PER_S))


def ns_to_sec(ns):
    """Integer nanoseconds to float seconds."""
    return ns / NS_PER_S


def stamp_to_ns(stamp):
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns):
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    msg = TimeMsg()
    msg.sec = int(ns // NS_PER_S)
    msg.nanosec = int(ns % NS_PER_S)
    return msg



class StampSynchronizer:
    """Fire ``callback(ns, values)`` once every named input has a sample with stamp ``ns``.

    Stamps at or before the last fired one are refused (``add`` returns False: a late or
    duplicate sample); a repeated sample of the last fired stamp calls ``on_repeat(ns)``
    instead (the node re-sends the outputs it computed for it: a plant retrying a step gets the
    same answer, nothing is computed twice). At most ``max_pending`` incomplete stamps are kept
    (oldest dropped, counted in ``dropped``).
    """

    def __init__(self, names, callback, max_pending=50, on_repeat=None):
        self.names = tuple(names)
        self._callback = callback
        self._on_repeat = on_repeat
        self._max_pending = int(max_pending)
        self._pending = {}
        self.last_fired = None
        self.dropped = 0
        self.not_ready = 0

    def add(self, name, ns, value):
        """Offer one input sample; returns False when it is late or a duplicate.

        When the callback returns False (not ready: a delayed input has no sample old enough
        for ``ns`` yet), the stamp is not fired: it stays pending, complete, and fires again
        when one of its inputs is offered again (the plant re-sends the step).
        """
        if name not in self.names:
            raise KeyError(name)
        if self.last_fired is not None and ns <= self.last_fired:
            if ns == self.last_fired and self._on_repeat is not None:
                self._on_repeat(ns)
                return True
            return False
        slot = self._pending.setdefault(ns, {})
        slot[name] = value
        if len(slot) == len(self.names):
            previous, self.last_fired = self.last_fired, ns
            if self._callback(ns, slot) is False:
                self.last_fired = previous
                self.not_ready += 1
                return True
            for key in [k for k in self._pending if k <= ns]:
                del self._pending[key]
        elif len(self._pending) > self._max_pending:
            del self._pending[min(self._pending)]
            self.dropped += 1
        return True

    @property
    def pending(self):
        """Number of incomplete stamps waiting for an input."""
        return len(self._pending)


class DelayedSignal:
    """A :class:`DelayLine` on integer-nanosecond stamps: the value seen ``delay`` later.

    :meth:`get` returns the newest sample at least ``delay`` old, or None while there is none:
    the node cannot compute that stamp yet, and must not guess with a newer sample (the headless
    runner never does). The lockstep plant sends a priming sample stamped -100 s before t_0, as
    the headless runner primes its delay lines, so the first steps never wait. A subscriber
    matched between the priming sample and t_0's receives the priming sample after t_0's (the
    plant re-sends it): until the line has released anything, the oldest sample received counts,
    so the late subscriber still sees what the headless runner's primed line holds.
    """

    def __init__(self, delay):
        self.line = DelayLine(delay)
        self._delay_ns = sec_to_ns(self.line.delay)
        self._first = None
        self._released = False

    @property
    def delay(self):
        """Delay [s]."""
        return self.line.delay

    def push(self, ns, value):
        """Add a sample stamped ``ns``; returns False when older than the newest one."""
        if self._first is None or (ns < self._first[0] and not self._released):
            self._first = (ns, value)
        return self.line.push(ns_to_sec(ns), value)

    def get(self, ns):
        """``(stamp s, value)`` seen at time ``ns``, or None when no sample is old enough."""
        out = self.line.get(ns_to_sec(ns))
        if out is not None:
            self._released = True
            return out
        if self._first is not None and self._first[0] <= ns - self._delay_ns:
            return ns_to_sec(self._first[0]), self._first[1]
        return None


def steady_clock():
    """A wall-clock (steady) clock for watchdogs that must run while sim time is frozen."""
    return Clock(clock_type=ClockType.STEADY_TIME)

