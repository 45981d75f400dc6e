"""The subscriptions' delays equal the headless runner's delay lines, priming included.

(In the workspace suites because it uses both paduav_control and paduav_sim.)
"""

import numpy as np
import pytest

from paduav_control.core.types import BodyState

timing = pytest.importorskip('paduav_control.nodes.timing')


def test_delayed_signal_matches_the_headless_priming():
    # GIVEN the plant's priming sample at -100 s and samples every 5 ms from 0
    from paduav_sim.world import FeedbackDelays
    delay = 0.02
    sig = timing.DelayedSignal(delay)
    streams = ('position', 'velocity', 'attitude', 'angular_velocity', 'joint_angle',
               'joint_rate')
    lines = FeedbackDelays(dict.fromkeys(streams, delay))
    prime = BodyState(p=np.array([9.0, 0, 0]), t=0.0)
    sig.push(timing.sec_to_ns(-100.0), prime.p)
    lines.prime(prime)
    for k in range(20):
        t = k * 0.005
        sample = BodyState(p=np.array([float(k), 0, 0]), t=t)
        sig.push(timing.sec_to_ns(t), sample.p)
        lines.push(sample)
        # THEN the delayed value is the same as the runner's at every step
        value = sig.get(timing.sec_to_ns(t))[1][0]
        assert value == lines.get(t).p[0]
        # the prime until 0.02 s, then the sample of t - 0.02 s
        assert value == (9.0 if k < 4 else k - 4)
