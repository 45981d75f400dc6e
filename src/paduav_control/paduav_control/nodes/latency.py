"""Latency bookkeeping of the node stack's deadline watch (ROS-free).

- :class:`LatencyStats`: the latencies of a run (a bounded window of the newest samples),
  with percentiles for ``/diagnostics`` and the run summary.
- :class:`StageTimes`: per stamp, the wall time a plant published a state and the time each
  stage's output of the same stamp arrived back; gives the end-to-end latency (odometry
  published -> command arrival) and the cumulative latency of every stage on the way.

All times are seconds of a monotonic wall clock (the caller's), stamps integer nanoseconds.
"""

from collections import deque, OrderedDict
import math

WINDOW = 120_000  # samples kept (10 min at 200 Hz)


def percentile(sorted_values, q):
    """The ``q``-quantile (0..1) of sorted values, linear interpolation (NaN when empty)."""
    n = len(sorted_values)
    if n == 0:
        return math.nan
    pos = q * (n - 1)
    lo = int(pos)
    hi = min(lo + 1, n - 1)
    return sorted_values[lo] + (sorted_values[hi] - sorted_values[lo]) * (pos - lo)


class LatencyStats:
    """Latencies [s] of a run: count, p50, p99 and max over the newest ``window`` samples."""

    def __init__(self, window=WINDOW):
        self._values = deque(maxlen=int(window))
        self.count = 0
        self.max = 0.0

    def add(self, seconds):
        """Add one latency [s] (non-finite values are ignored)."""
        seconds = float(seconds)
        if not math.isfinite(seconds):
            return
        self._values.append(seconds)
        self.count += 1
        self.max = max(self.max, seconds)

    def summary(self):
        """``{'n', 'p50_s', 'p99_s', 'max_s'}`` [s] (None before the first sample)."""
        s = sorted(self._values)
        if not s:
            return {'n': 0, 'p50_s': None, 'p99_s': None, 'max_s': None}
        return {'n': self.count, 'p50_s': percentile(s, 0.5), 'p99_s': percentile(s, 0.99),
                'max_s': self.max}

    def key_values(self, prefix):
        """``{prefix.n, prefix.p50_ms, prefix.p99_ms, prefix.max_ms}`` ('-' before a sample)."""
        s = self.summary()
        out = {f'{prefix}.n': s['n']}
        for key in ('p50', 'p99', 'max'):
            value = s[f'{key}_s']
            out[f'{prefix}.{key}_ms'] = '-' if value is None else round(value * 1e3, 3)
        return out


class StageTimes:
    """Per stamp: when the state was published and when each stage's output came back.

    Parameters
    ----------
    stages : sequence of str
        Names of the outputs timed (e.g. ``reference``, ``force_command``, ``command1``).
    final : sequence of str
        The outputs that complete a stamp (both subplane commands): the end-to-end latency is
        the later of their arrivals minus the publication.
    keep : int
        Stamps remembered (older ones are forgotten; late arrivals for them are not timed).
    """

    def __init__(self, stages, final, keep=64, window=WINDOW):
        self.stages = {name: LatencyStats(window) for name in stages}
        self.final = tuple(final)
        self.e2e = LatencyStats(window)
        self._keep = int(keep)
        self._published = OrderedDict()  # ns -> wall s
        self._pending = {}  # ns -> {final name: arrival wall s}

    def published(self, ns, now):
        """The state stamped ``ns`` left at wall ``now`` (the first publication counts)."""
        if ns in self._published:
            return
        self._published[ns] = now
        while len(self._published) > self._keep:
            old, _ = self._published.popitem(last=False)
            self._pending.pop(old, None)

    def arrived(self, name, ns, now):
        """Output ``name`` stamped ``ns`` arrived at wall ``now``.

        Returns the end-to-end latency [s] when this arrival completes the stamp, else None.
        """
        sent = self._published.get(ns)
        if sent is None:
            return None
        got = self._pending.setdefault(ns, {})
        if name in got:
            return None  # a repeated answer (a re-sent step): the first arrival counts
        got[name] = now
        stats = self.stages.get(name)
        if stats is not None:
            stats.add(now - sent)
        if name not in self.final or not all(f in got for f in self.final):
            return None
        latency = max(got[f] for f in self.final) - sent
        self.e2e.add(latency)
        return latency

    def summary(self):
        """``{'end_to_end': ..., 'stages': {name: ...}}`` of :meth:`LatencyStats.summary`."""
        return {'end_to_end': self.e2e.summary(),
                'stages': {name: s.summary() for name, s in self.stages.items()}}
