"""Input staleness against the plant heartbeat, and the latency bookkeeping (no ROS graph)."""

import math

from hypothesis import given, settings, strategies as st

from paduav_control.nodes.latency import LatencyStats, percentile, StageTimes
from paduav_control.nodes.liveness import InputWatch

MS = 1_000_000  # ns


def test_an_input_never_received_is_waiting_never_stale():
    watch = InputWatch(2.0)
    watch.add('odom')
    assert watch.check(1e6) == ([], [])
    assert watch.waiting() == ['odom']


def test_without_a_plant_heartbeat_silence_is_plain_wall_clock_staleness():
    watch = InputWatch(2.0)
    watch.add('odom')
    watch.add('reference', timeout=5.0)
    watch.seen('odom', 10.0, 0)
    watch.seen('reference', 10.0, 0)
    assert watch.check(11.9) == ([], [])
    newly, stale = watch.check(12.5)
    assert stale == ['odom'] and newly[0][0] == 'odom' and newly[0][1] > 2.0
    assert watch.check(13.0) == ([], ['odom'])  # reported once, still stale
    assert watch.check(15.5)[1] == ['odom', 'reference']
    assert watch.seen('odom', 16.0, 5 * MS)  # alive again
    assert watch.check(16.1)[1] == ['reference']


def test_the_plant_waiting_on_the_step_an_input_delivered_is_not_staleness():
    """Lockstep: the plant waits (graph, first step, a slow node) with a fresh heartbeat."""
    watch = InputWatch(2.0)
    watch.add('odom')
    watch.seen('odom', 10.0, -100_000 * MS)  # the priming sample
    watch.seen('odom', 10.0, 0)  # step 0
    for k in range(40):  # 20 s of a plant waiting for step 0, heartbeat every 0.5 s
        now = 10.0 + 0.5 * k
        watch.heartbeat(now, 0)
        assert watch.check(now + 0.25) == ([], [])
    # the plant dies: its heartbeat stops, the silence becomes staleness
    assert watch.check(29.5 + 1.9)[1] == []
    assert watch.check(29.5 + 2.1)[1] == ['odom']


def test_the_plant_moving_past_an_input_makes_it_stale_despite_the_heartbeat():
    """A dead controller: the plant times out and advances, the input stays behind."""
    watch = InputWatch(1.0)
    watch.add('force_command')
    watch.seen('force_command', 5.0, 100 * MS)
    watch.heartbeat(6.5, 105 * MS)
    assert watch.check(6.6)[1] == ['force_command']


def test_after_the_announced_end_nothing_is_stale():
    watch = InputWatch(1.0)
    watch.add('odom')
    watch.seen('odom', 0.0, 0)
    watch.finished = True
    assert watch.check(100.0) == ([], [])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=1, max_size=300))
def test_percentiles_are_order_statistics(values):
    stats = LatencyStats()
    for v in values:
        stats.add(v)
    out = stats.summary()
    s = sorted(values)
    assert out['n'] == len(values) and out['max_s'] == s[-1]
    assert s[0] <= out['p50_s'] <= out['p99_s'] <= s[-1]
    assert percentile(s, 0.5) == out['p50_s']


def test_latency_stats_window_and_key_values():
    stats = LatencyStats(window=3)
    assert stats.summary()['p50_s'] is None and stats.key_values('e2e')['e2e.p50_ms'] == '-'
    for v in (1.0, 0.001, 0.002, 0.003, math.nan):
        stats.add(v)
    out = stats.summary()
    assert out['n'] == 4 and out['max_s'] == 1.0 and out['p50_s'] == 0.002  # window: last 3
    assert stats.key_values('e2e') == {'e2e.n': 4, 'e2e.p50_ms': 2.0, 'e2e.p99_ms': 2.98,
                                       'e2e.max_ms': 1000.0}


def test_stage_times_end_to_end_is_the_later_command_and_repeats_count_once():
    times = StageTimes(('reference', 'command1', 'command2'), ('command1', 'command2'), keep=2)
    times.published(0, 10.0)
    times.published(0, 10.5)  # a re-sent step: the first publication counts
    assert times.arrived('reference', 0, 10.001) is None
    assert times.arrived('command1', 0, 10.003) is None
    assert times.arrived('command2', 0, 10.002) == 10.003 - 10.0
    assert times.arrived('command2', 0, 10.6) is None  # the answer to the re-send
    assert times.arrived('command1', 99, 11.0) is None  # never published: not timed
    times.published(5 * MS, 11.0)
    times.published(10 * MS, 12.0)  # forgets stamp 0
    assert times.arrived('command1', 0, 12.0) is None
    out = times.summary()
    assert out['end_to_end']['n'] == 1
    assert out['stages']['reference']['n'] == 1 and out['stages']['command2']['n'] == 1
    assert abs(out['stages']['reference']['p50_s'] - 0.001) < 1e-12
