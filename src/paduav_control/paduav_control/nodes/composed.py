"""Composed mode: every control node in one process and one executor.

Usage::

    python -m paduav_control.nodes.composed [--executor single|events]
        [--record BAG [--bag-storage mcap|sqlite3]] --ros-args --params-file config/paduav.yaml

runs reference, position_controller, flatness_allocation, attitude_controller and both joint
trackers (for a real vehicle behind the MAVLink bridge, or a plant elsewhere). The whole graph
with the plant in one process is ``python -m paduav_sim.plant_node --composed`` (what
``stack --composed`` runs), which adds :class:`paduav_sim.plant_node.PlantNode` to
:func:`factories` (paduav_sim depends on paduav_control, not the other way round).

The ``--ros-args`` apply to every node of the process (the parameters of the stack are named so
that they do not collide); the two joint trackers get ``subplane`` 1 and 2 and the names
``joint_tracker1`` / ``joint_tracker2``. Messages still travel through the middleware, as
between processes, but no process switch is needed per hop.
"""

import sys

from rclpy.parameter import Parameter

from paduav_control.nodes.attitude_controller import AttitudeControllerNode
from paduav_control.nodes.executors import spin_nodes
from paduav_control.nodes.flatness_allocation import FlatnessAllocationNode
from paduav_control.nodes.joint_tracker import JointTrackerNode
from paduav_control.nodes.position_controller import PositionControllerNode
from paduav_control.nodes.reference import ReferenceNode


def _take(argv, flag):
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if flag not in head:
        return None
    i = argv.index(flag)
    value = argv[i + 1]
    del argv[i:i + 2]
    return value


def factories(record=None, storage='mcap'):
    """Node factories of the control nodes (and the recorder), in start order."""
    out = [
        ReferenceNode, PositionControllerNode, FlatnessAllocationNode, AttitudeControllerNode,
        lambda: JointTrackerNode(node_name='joint_tracker1',
                                 parameter_overrides=[Parameter('subplane', value=1)]),
        lambda: JointTrackerNode(node_name='joint_tracker2',
                                 parameter_overrides=[Parameter('subplane', value=2)]),
    ]
    if record:
        from paduav_control.nodes.recording import RecorderNode
        out.insert(0, lambda: RecorderNode(record, storage))
    return out


def take_composed_args(argv):
    """Remove ``--record BAG`` and ``--bag-storage S`` from ``argv``; returns (record, storage)."""
    record = _take(argv, '--record')
    storage = _take(argv, '--bag-storage') or 'mcap'
    return record, storage


def main(args=None):
    """Run every control node in one process until interrupted."""
    argv = list(sys.argv if args is None else args)
    record, storage = take_composed_args(argv)
    return spin_nodes(factories(record, storage), args=argv, help_text=__doc__)


if __name__ == '__main__':
    raise SystemExit(main())
