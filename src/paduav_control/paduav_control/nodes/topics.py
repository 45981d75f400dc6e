"""Names and QoS of the PADUAV topics.

Every node publishes and subscribes on these absolute names (remappable with ``--ros-args -r``)
with the QoS profiles below (``docs/node_stack.md``).
"""

try:  # imported lazily so the names stay importable without rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
except ImportError:  # pragma: no cover - exercised only without a ROS environment
    pass

# Default topic names (absolute, remappable with ``--ros-args -r /paduav/odom:=/x``).
TOPICS = {
    'clock': '/clock',
    'odom': '/paduav/odom',
    'joint_states': '/paduav/joint_states',
    'reference': '/paduav/reference',
    'reference_in': '/paduav/reference_in',
    'force_command': '/paduav/force_command',
    'attitude_setpoint': '/paduav/attitude_setpoint',
    'allocation': '/paduav/subplane{i}/allocation',
    'command': '/paduav/subplane{i}/command',
    'body_wrench': '/paduav/body_wrench',
    'allocation_status': '/paduav/allocation_status',   # attitude -> position controller
    'ground_truth_odom': '/paduav/sim/ground_truth/odom',
    'ground_truth_joints': '/paduav/sim/ground_truth/joint_states',
    'diagnostics': '/diagnostics',
    'run_finished': '/paduav/sim/run_finished',
    'visualization': '/paduav/visualization',   # plant: MarkerArray of the vehicle, in world
    'tf': '/tf',                                 # plant: world -> base_link -> subplane1/2
    'robot_description': '/robot_description',   # plant: the URDF (latched)
    'heartbeat': '/paduav/sim/heartbeat',
}

# The loop topics: delivered in-process in the direct layout (:mod:`local_bus`); the others
# (diagnostics, run status, heartbeat, reference_in, ground truth) always travel on DDS.
LOOP_TOPICS = tuple(TOPICS[k] for k in (
    'clock', 'odom', 'joint_states', 'reference', 'force_command', 'attitude_setpoint',
    'body_wrench', 'allocation_status')) + tuple(
        TOPICS[k].format(i=i) for k in ('allocation', 'command') for i in (1, 2))

QOS_DEPTH = 10


def data_qos(depth=QOS_DEPTH):
    """QoS of every PADUAV data topic: RELIABLE, KEEP_LAST ``depth``, VOLATILE.

    Lockstep loses no sample (at most one message per topic is in flight per control period);
    a realtime consumer always sees the newest one.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)


def run_status_qos():
    """QoS of ``/paduav/sim/run_finished``: RELIABLE, TRANSIENT_LOCAL (latched), depth 1."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)

