"""Staleness of a node's inputs, judged against the plant's heartbeat (ROS-free).

A node reports an input stale when it has been silent for longer than its timeout (wall clock).
Two kinds of silence are not faults, and this is where they are told apart:

- an input that never delivered anything is *waiting* (start-up order, discovery), not stale;
- in lockstep the whole graph legitimately stops while the plant waits: for the graph to be
  complete, for the first step's commands to come back (DDS endpoints still matching), or for a
  slow node's command. The plant publishes a heartbeat (``/paduav/sim/heartbeat``, a few per
  second on a steady timer) carrying the sim time of the step it is on. While that heartbeat is
  fresh and an input's newest stamp is at (or past) the plant's step, the input has delivered
  everything there is: its silence is the plant's wait, not a fault.

So an input is stale when it has been silent for its timeout AND either no fresh heartbeat is
heard (the plant is dead or hung, or there is no simulated plant at all: a vehicle behind the
MAVLink bridge, plain wall-clock staleness) OR the plant has moved past the input's newest
stamp (the input's publisher stopped while the run goes on, e.g. a dead controller or, in
realtime, anything that falls behind). After the plant announced the end of its run
(``finished``), nothing is stale.

Times are seconds of a monotonic wall clock passed in by the caller; stamps are integer
nanoseconds of sim time.
"""


class InputWatch:
    """Inputs of one node: when each was last seen (wall) and the newest stamp it delivered.

    Parameters
    ----------
    default_timeout : float
        Silence [s, wall] after which an input with no timeout of its own is stale.
    """

    def __init__(self, default_timeout):
        self.default_timeout = float(default_timeout)
        self.finished = False
        self._inputs = {}
        self._heartbeat = None  # (wall s, plant stamp ns)

    def add(self, name, timeout=None):
        """Watch input ``name`` (``timeout`` [s] overrides the default)."""
        self._inputs[name] = {'last': None, 'stamp': None, 'stale': False, 'timeout': timeout}

    def __contains__(self, name):
        return name in self._inputs

    def seen(self, name, now, stamp_ns=None):
        """Input ``name`` delivered a valid message at wall ``now`` [s] (stamped ``stamp_ns``).

        Returns True when the input was stale until now (alive again).
        """
        info = self._inputs.get(name)
        if info is None:
            return False
        was_stale = info['stale']
        info['last'] = now
        info['stale'] = False
        if stamp_ns is not None and (info['stamp'] is None or stamp_ns > info['stamp']):
            info['stamp'] = int(stamp_ns)
        return was_stale

    def heartbeat(self, now, plant_ns):
        """The plant is alive at wall ``now`` [s], on the step stamped ``plant_ns``."""
        self._heartbeat = (now, int(plant_ns))

    def _covered(self, info, now, timeout):
        """True when the input's silence is the plant's wait (see the module docstring)."""
        if self._heartbeat is None or info['stamp'] is None:
            return False
        wall, plant_ns = self._heartbeat
        return now - wall <= timeout and info['stamp'] >= plant_ns

    def check(self, now):
        """Judge every input at wall ``now`` [s].

        Returns
        -------
        (list of (name, silence s), list of str)
            The inputs that became stale at this check (with how long they have been silent),
            and every input that is stale now.
        """
        if self.finished:
            return [], []
        newly, stale = [], []
        for name, info in self._inputs.items():
            if info['last'] is None:
                continue  # waiting, not stale
            timeout = info['timeout'] or self.default_timeout
            silence = now - info['last']
            if silence <= timeout or self._covered(info, now, timeout):
                continue
            if not info['stale']:
                info['stale'] = True
                newly.append((name, silence))
            stale.append(name)
        return newly, stale

    def waiting(self):
        """Inputs that have not delivered a valid message yet."""
        return [name for name, info in self._inputs.items() if info['last'] is None]
