"""The plant's realtime pacing: advance on the wall clock with the newest commands.

Mixed into :class:`paduav_sim.plant_node.PlantNode` (``nodes.plant.mode: realtime``): a timer of
one control period (steady clock) steps the plant; a command older than
``nodes.plant.max_command_age`` (sim time) is stale and replaced by the timeout action.
"""

import math


class RealtimePacing:
    """The realtime tick of the plant node."""

    def _realtime_tick(self):
        if self._finishing:
            return
        now_ns = self.current_ns
        cmds, fresh = [], True
        for i in (1, 2):
            item = self.latest[i]
            age = (now_ns - item[0]) / 1e9 if item is not None else math.inf
            if age > self.p('nodes.plant.max_command_age'):
                fresh = False
                self.count('stale_commands')
                self.count(f'command{i}.stale')
                self.get_logger().warn(f'command{i} stale (age {age:.3f} s sim)',
                                       throttle_duration_sec=1.0)
                cmds.append(self._safe(i))
            else:
                cmds.append(item[1])
        self._step(cmds[0], cmds[1], fresh)
