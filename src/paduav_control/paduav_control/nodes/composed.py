"""Composed mode: the whole graph (plant included) in one process and one executor.

Usage (what ``stack --composed`` runs)::

    python -m paduav_control.nodes.composed [--executor single|events] [--no-plant]
        [--record BAG [--bag-storage mcap|sqlite3]] --ros-args --params-file config/paduav.yaml
        -p nodes.plant.scenario:=case1 ...

The ``--ros-args`` apply to every node of the process (the parameters of the stack are named so
that they do not collide); the two joint trackers get ``subplane`` 1 and 2 and the names
``joint_tracker1`` / ``joint_tracker2``. The process returns when the plant finishes its run,
with the plant's exit code. Messages still travel through the middleware, as between
processes, but no process switch is needed per hop.
"""

import sys

from rclpy.parameter import Parameter

from paduav_control.nodes.attitude_controller import AttitudeControllerNode
from paduav_control.nodes.common import spin_nodes
from paduav_control.nodes.flatness_allocation import FlatnessAllocationNode
from paduav_control.nodes.joint_tracker import JointTrackerNode
from paduav_control.nodes.position_controller import PositionControllerNode
from paduav_control.nodes.reference import ReferenceNode


def _take(argv, flag, has_value=True):
    if flag not in argv:
        return None if has_value else False
    i = argv.index(flag)
    if not has_value:
        del argv[i]
        return True
    value = argv[i + 1]
    del argv[i:i + 2]
    return value


def factories(with_plant=True, record=None, storage='mcap'):
    """Node factories of the composed graph, in start order."""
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
    if with_plant:
        from paduav_sim.plant_node import PlantNode
        out.append(PlantNode)
    return out


def main(args=None):
    """Run every node in one process; returns the plant's exit code."""
    argv = list(sys.argv if args is None else args)
    with_plant = not _take(argv, '--no-plant', has_value=False)
    record = _take(argv, '--record')
    storage = _take(argv, '--bag-storage') or 'mcap'
    return spin_nodes(factories(with_plant, record, storage), args=argv,
                      until_finished=with_plant, help_text=__doc__)


if __name__ == '__main__':
    raise SystemExit(main())
