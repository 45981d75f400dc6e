"""COMMAND_LONG ids the bridge sends, MAV_RESULT names and the ACK bookkeeping."""

import math
import threading

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_FLIGHTTERMINATION = 185
MAV_CMD_SET_MESSAGE_INTERVAL = 511
ARM_DISARM_FORCE = 21196.0   # param2 of ARM_DISARM: disarm even in flight (PX4 and ArduPilot)

RESULT_NAMES = {
    0: 'ACCEPTED', 1: 'TEMPORARILY_REJECTED', 2: 'DENIED', 3: 'UNSUPPORTED', 4: 'FAILED',
    5: 'IN_PROGRESS', 6: 'CANCELLED', 7: 'COMMAND_LONG_ONLY', 8: 'COMMAND_INT_ONLY',
}


class PendingCommand:
    """A COMMAND_LONG waiting for its COMMAND_ACK, with retries.

    Attributes
    ----------
    command : MAV_CMD id.
    params : 7 floats.
    attempts : times sent so far.
    result : MAV_RESULT of the ACK, or None (no ACK / not sent).
    reason : human-readable outcome.
    done : threading.Event set when finished.
    """

    def __init__(self, command, params):
        self.command = int(command)
        self.params = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.attempts = 0
        self.sent_t = -math.inf
        self.result = None
        self.reason = ''
        self.done = threading.Event()

    @property
    def accepted(self):
        """True when the autopilot answered MAV_RESULT_ACCEPTED."""
        return self.result == 0

    def finish(self, result, reason):
        """Record the outcome and wake the waiters."""
        self.result = result
        self.reason = reason
        self.done.set()

    def wait(self, timeout):
        """Block until finished or ``timeout`` [s]; return :attr:`accepted`."""
        self.done.wait(timeout)
        return self.accepted
