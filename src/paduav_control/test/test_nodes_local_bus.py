"""In-process delivery (``paduav_control.nodes.local_bus``) with a fake timer and publisher."""

from paduav_control.nodes.local_bus import current, install, LocalBus, uninstall


class FakeTimer:
    def __init__(self):
        self.armed = False

    def reset(self):
        self.armed = True

    def cancel(self):
        self.armed = False


class FakePublisher:
    def __init__(self, topic, external=0):
        self.topic_name = topic
        self.external = external
        self.sent = []

    def get_subscription_count(self):
        return self.external

    def publish(self, msg):
        self.sent.append(msg)


def test_messages_are_delivered_in_order_by_the_timer_not_inside_publish():
    bus = LocalBus(['/a', '/b'])
    timer = FakeTimer()
    bus.set_timer(timer)
    got = []
    pub_b = bus.publisher(FakePublisher('/b'))

    def on_a(msg):
        got.append(('a', msg))
        pub_b.publish(msg + 1)  # a node answering: delivered at the next wake-up

    bus.subscribe('/a', on_a)
    bus.subscribe('/b', lambda m: got.append(('b', m)))
    pub_a = bus.publisher(FakePublisher('/a'))
    pub_a.publish(1)
    pub_a.publish(10)
    assert got == [] and timer.armed and bus.pending == 2  # nothing runs inside publish
    bus.drain()
    assert got == [('a', 1), ('a', 10)] and timer.armed and bus.pending == 2
    bus.drain()
    assert got[2:] == [('b', 2), ('b', 11)] and not timer.armed and bus.pending == 0
    assert bus.delivered == 4


def test_dds_publish_only_for_subscribers_elsewhere_and_counts_add_up():
    bus = LocalBus(['/a'])
    bus.set_timer(FakeTimer())
    alone = bus.publisher(FakePublisher('/a'))
    watched = bus.publisher(FakePublisher('/a', external=1))
    handle = bus.subscribe('/a', lambda m: None)
    alone.publish('x')
    watched.publish('y')
    assert alone._pub.sent == [] and watched._pub.sent == ['y']
    assert alone.get_subscription_count() == 1 and watched.get_subscription_count() == 2
    handle.destroy()
    assert bus.count('/a') == 0 and not bus.carries('/other')


def test_install_and_uninstall():
    bus = install(LocalBus(['/a']))
    assert current() is bus
    uninstall()
    assert current() is None
