"""Deterministic transport delay for sampled signals (sensor and topic delays, Section 5).

The paper delays each feedback loop: 0.01 s attitude and angular velocity, 0.02 s position and
velocity, 0.01 s joint angle and rate. The headless scenario runner and the ROS subscriptions use
this same class, so both apply a delay identically: the value returned at time ``t`` is the newest
sample stamped at or before ``t - delay`` (a zero-order hold of the delayed signal).
"""

from collections import deque


class DelayLine:
    """FIFO of stamped samples released after a fixed delay.

    Parameters
    ----------
    delay : float
        Transport delay [s], >= 0.
    eps : float
        Stamp tolerance [s] absorbing floating-point error on a fixed-rate grid.
    """

    def __init__(self, delay, eps=1e-9):
        delay = float(delay)
        if not delay >= 0.0:  # also rejects NaN
            raise ValueError(f'delay must be >= 0 s, got {delay!r}')
        self.delay = delay
        self._eps = float(eps)
        self._queue = deque()
        self._current = None

    def push(self, stamp, value):
        """Add a sample taken at ``stamp`` [s]; stamps older than the newest are ignored.

        Returns
        -------
        bool
            True when the sample was accepted.
        """
        stamp = float(stamp)
        if self._queue and stamp < self._queue[-1][0]:
            return False
        if not self._queue and self._current is not None and stamp < self._current[0]:
            return False
        self._queue.append((stamp, value))
        return True

    def get(self, now):
        """Return ``(stamp, value)`` of the newest sample with ``stamp <= now - delay``.

        Returns None until the first sample is old enough.
        """
        horizon = float(now) - self.delay + self._eps
        while self._queue and self._queue[0][0] <= horizon:
            self._current = self._queue.popleft()
        return self._current

    def __len__(self):
        return len(self._queue)
