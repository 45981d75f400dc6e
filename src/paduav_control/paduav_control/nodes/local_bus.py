"""In-process delivery of the loop topics between the nodes of one process (``--layout direct``).

In the composed layout every node of the stack lives in one process and one executor, yet each
message still goes through the middleware: serialised, handed to DDS, deserialised and
dispatched by the executor, six times in series per control period, plus one ``/clock`` delivery
per node for its time source. On a 2-core machine that is most of a control period's CPU. The
direct layout keeps the same nodes and the same code, but a message published on a topic the
bus carries is handed to the subscription callbacks of the same process as the same Python
object (no copy: subscribers never modify a message), in publication order, from the executor:
``post`` queues it and wakes a zero-period timer; the timer's callback delivers the queued
messages (the ones queued meanwhile wait for the next wake-up, so timers still run between
control periods).

Other processes still see every message: a carried topic is also published on DDS whenever a
subscriber outside the process is matched (a probe, ``ros2 topic echo``, a recorder); only they
cannot publish INTO the loop topics (the nodes of a direct process do not subscribe to them on
DDS). The topics that stay on DDS are the ones with other processes or latched semantics on
the other side: ``/diagnostics``, the run status, ``reference_in``, the ground truth.

ROS-free except for the objects passed in (a publisher with ``publish``,
``get_subscription_count`` and ``topic_name``; a timer with ``reset`` and ``cancel``).
"""

from collections import deque

_CURRENT = []


def current():
    """The bus of this process, or None (every topic on DDS)."""
    return _CURRENT[0] if _CURRENT else None


def install(bus):
    """Make ``bus`` the bus of this process (before the nodes are constructed); returns it."""
    _CURRENT[:] = [bus]
    return bus


def uninstall():
    """No bus any more (nodes constructed afterwards use DDS only)."""
    _CURRENT[:] = []


class LocalBus:
    """Deliver messages of ``topics`` (resolved names) to this process's subscribers.

    Parameters
    ----------
    topics : iterable of str
        Fully qualified topic names carried in-process.
    """

    def __init__(self, topics):
        self.topics = frozenset(topics)
        self._subs = {}
        self._queue = deque()
        self._timer = None
        self._armed = False
        self.delivered = 0

    def carries(self, topic):
        """True when ``topic`` is delivered in-process."""
        return topic in self.topics

    def set_timer(self, timer):
        """The wake-up: a zero-period timer whose callback is :meth:`drain` (cancelled here)."""
        self._timer = timer
        timer.cancel()
        self._armed = False
        if self._queue:
            self._arm()

    def subscribe(self, topic, callback):
        """Register ``callback(msg)`` for ``topic``; returns a handle with ``topic_name``."""
        self._subs.setdefault(topic, []).append(callback)
        return LocalSubscription(self, topic, callback)

    def unsubscribe(self, topic, callback):
        """Remove a callback registered with :meth:`subscribe`."""
        subs = self._subs.get(topic, [])
        if callback in subs:
            subs.remove(callback)

    def count(self, topic):
        """Number of in-process subscribers of ``topic``."""
        return len(self._subs.get(topic, ()))

    def post(self, topic, msg):
        """Queue ``msg`` for every in-process subscriber of ``topic`` (delivered by drain)."""
        for callback in self._subs.get(topic, ()):
            self._queue.append((callback, msg))
        if self._queue and not self._armed:
            self._arm()

    def _arm(self):
        if self._timer is not None:
            self._armed = True
            self._timer.reset()

    def drain(self):
        """Deliver the messages queued before this call, in order; re-arm if more came."""
        if self._timer is not None:
            self._timer.cancel()
        self._armed = False
        for _ in range(len(self._queue)):
            callback, msg = self._queue.popleft()
            self.delivered += 1
            callback(msg)
        if self._queue and not self._armed:
            self._arm()

    @property
    def pending(self):
        """Messages queued and not yet delivered."""
        return len(self._queue)

    def publisher(self, dds_publisher):
        """Wrap a DDS publisher of a carried topic (see :class:`LocalPublisher`)."""
        return LocalPublisher(self, dds_publisher)


class LocalSubscription:
    """Handle of an in-process subscription (what ``create_subscription`` returns)."""

    def __init__(self, bus, topic, callback):
        self._bus = bus
        self.topic_name = topic
        self.callback = callback

    def destroy(self):
        """Stop the delivery."""
        self._bus.unsubscribe(self.topic_name, self.callback)

    def get_publisher_count(self):
        """Publishers are in-process: not counted (the graph is complete by construction)."""
        return 0


class LocalPublisher:
    """A publisher of a carried topic: in-process subscribers, plus DDS when others listen."""

    def __init__(self, bus, dds_publisher):
        self._bus = bus
        self._pub = dds_publisher
        self.topic_name = dds_publisher.topic_name

    def publish(self, msg):
        """Post ``msg`` on the bus; publish it on DDS too if a subscriber elsewhere is matched."""
        self._bus.post(self.topic_name, msg)
        if self._pub.get_subscription_count() > 0:
            self._pub.publish(msg)

    def get_subscription_count(self):
        """In-process subscribers plus matched DDS subscribers."""
        return self._bus.count(self.topic_name) + self._pub.get_subscription_count()

    def dds_subscription_count(self):
        """Matched DDS subscribers only (other processes, or raw subscriptions)."""
        return self._pub.get_subscription_count()

    def __getattr__(self, name):
        return getattr(self._pub, name)
