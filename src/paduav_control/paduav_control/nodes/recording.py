"""Record the stack's topics to a rosbag2 bag, and make the scenario outputs from a bag.

Recording uses the maintained pure-Python ``rosbags`` library (no rosbag2 on PyPI): the
subscriptions take the serialized CDR bytes (``raw=True``) and write them unchanged into a
standard rosbag2 bag (MCAP or sqlite3 storage, metadata.yaml, message definitions with their
RIHS01 hashes), which ``ros2 bag info/play`` reads on a ROS installation. ``paduav_msgs`` types
are registered in the ``rosbags`` type store from their ``.msg`` files.

Usage::

    python -m paduav_control.nodes.recording record --bag BAG [--storage mcap|sqlite3]
        [--ros-args ...]

:func:`read_bag` returns the per-stamp content of such a bag;
``python -m paduav_sim.plant_node --from-bag BAG --out DIR`` (``stack --from-bag``) turns it
into the trajectory table of the headless runner (true state from the
``/paduav/sim/ground_truth/*`` topics, the reference, ``q_d`` from the attitude setpoint, the
commands) and writes ``trajectory.csv``, ``summary.json`` and the plots, like ``scenario``.
"""

import argparse
import glob
import os
import sys
import time

from paduav_control.nodes.conversions import (
    joint_state_to_arrays,
    msg_to_command,
    msg_to_reference,
    msg_to_setpoint,
    msg_to_wrench,
    odom_to_state,
)
from paduav_control.nodes.topics import TOPICS
from paduav_control.nodes.validation import Rejected

PADUAV_MSGS = ('FlatReference', 'AttitudeSetpoint', 'SubplaneCommand', 'BridgeStatus',
               'AllocationStatus')

# (topic, ROS type name) recorded by default.
RECORD_TOPICS = (
    (TOPICS['clock'], 'rosgraph_msgs/msg/Clock'),
    (TOPICS['odom'], 'nav_msgs/msg/Odometry'),
    (TOPICS['joint_states'], 'sensor_msgs/msg/JointState'),
    (TOPICS['ground_truth_odom'], 'nav_msgs/msg/Odometry'),
    (TOPICS['ground_truth_joints'], 'sensor_msgs/msg/JointState'),
    (TOPICS['reference'], 'paduav_msgs/msg/FlatReference'),
    (TOPICS['force_command'], 'geometry_msgs/msg/WrenchStamped'),
    (TOPICS['attitude_setpoint'], 'paduav_msgs/msg/AttitudeSetpoint'),
    (TOPICS['allocation'].format(i=1), 'paduav_msgs/msg/SubplaneCommand'),
    (TOPICS['allocation'].format(i=2), 'paduav_msgs/msg/SubplaneCommand'),
    (TOPICS['command'].format(i=1), 'paduav_msgs/msg/SubplaneCommand'),
    (TOPICS['command'].format(i=2), 'paduav_msgs/msg/SubplaneCommand'),
    (TOPICS['body_wrench'], 'geometry_msgs/msg/WrenchStamped'),
    (TOPICS['allocation_status'], 'paduav_msgs/msg/AllocationStatus'),
    (TOPICS['diagnostics'], 'diagnostic_msgs/msg/DiagnosticArray'),
    # the plant's 3-D view (paduav_sim.plant_visualization), for RViz and Foxglove
    (TOPICS['visualization'], 'visualization_msgs/msg/MarkerArray'),
    (TOPICS['robot_description'], 'std_msgs/msg/String'),
    (TOPICS['tf'], 'tf2_msgs/msg/TFMessage'),      # recorded where tf2_msgs is installed
)
LATCHED_TOPICS = (TOPICS['robot_description'],)   # published once: subscribed TRANSIENT_LOCAL


def msg_dir():
    """Directory of the ``paduav_msgs`` ``.msg`` files (installed share dir or the repo)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('paduav_msgs'), 'msg')
        if os.path.isdir(path):
            return path
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.abspath(os.path.join(here, '..', '..', '..', 'paduav_msgs', 'msg'))


def make_typestore():
    """A ``rosbags`` type store of ROS 2 Jazzy plus the ``paduav_msgs`` types."""
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(glob.glob(os.path.join(msg_dir(), '*.msg'))):
        name = os.path.splitext(os.path.basename(path))[0]
        with open(path, 'r', encoding='utf-8') as stream:
            types.update(get_types_from_msg(stream.read(), f'paduav_msgs/msg/{name}'))
    store.register(types)
    return store


def _ros_class(type_name):
    pkg, _, name = type_name.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(module, name)


def open_writer(path, storage='mcap'):
    """Open a ``rosbags`` rosbag2 writer (bag format version 9) at ``path``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    writer.open()
    return writer


RECORDER_DEPTH = 1000  # messages per topic the recorder's subscriptions can hold back
DRAIN_QUIET = 0.5      # s (wall): after the run ends, close once nothing came for this long
DRAIN_MAX = 10.0       # s (wall): and at the latest this long after the run's end


try:
    from paduav_control.nodes.base_node import PaduavNode
    from paduav_control.nodes.executors import spin_nodes, split_executor_arg
    from paduav_control.nodes.timing import steady_clock
    from paduav_control.nodes.topics import data_qos, run_status_qos

    class RecorderNode(PaduavNode):
        """Write every message of :data:`RECORD_TOPICS` to a rosbag2 bag (receive time, sim).

        A recorder that falls behind (a loaded machine, a slow disk) loses nothing: its
        subscriptions hold up to :data:`RECORDER_DEPTH` messages per topic (the publishers'
        depth is ``nodes.qos_depth``; DDS moves samples into the reader's queue whatever the
        executor is doing). When the plant announces the end of the run
        (``/paduav/sim/run_finished``) it writes what is still queued and then finishes by
        itself (nothing for :data:`DRAIN_QUIET`, at most :data:`DRAIN_MAX`), so the bag is
        complete before anyone stops the process.
        """

        def __init__(self, bag, storage='mcap', topics=RECORD_TOPICS, **kwargs):
            super().__init__('recorder', (), **kwargs)
            self.bag = bag
            store = make_typestore()
            self._writer = open_writer(bag, storage)
            qos = data_qos(max(int(self.p('nodes.qos_depth')), RECORDER_DEPTH))
            self.finished = False
            self.drains_after_run = True   # spin_nodes waits for it in a composed process
            self._last_write = time.monotonic()
            self._end_seen = None
            self.create_timer(0.05, self._check_drained, clock=steady_clock())
            self._connections = {}
            skipped = []
            for topic, type_name in topics:
                try:
                    cls = _ros_class(type_name)
                except ImportError:   # e.g. tf2_msgs, which the PyPI wheels lack
                    skipped.append(f'{topic} ({type_name.split("/")[0]} not installed)')
                    continue
                resolved = self.resolve_topic_name(topic)
                conn = self._writer.add_connection(resolved, type_name, typestore=store)
                self._connections[resolved] = conn
                self.create_subscription(cls, topic, lambda data, c=conn: self._write(c, data),
                                         run_status_qos() if topic in LATCHED_TOPICS else qos,
                                         raw=True)
            self.counters['written'] = 0
            self.get_logger().info(f'recording {len(self._connections)} topics to {bag} '
                                   f'({storage})' + (f'; not recorded: {", ".join(skipped)}'
                                                     if skipped else ''))

        def _write(self, conn, data):
            stamp = max(0, self.get_clock().now().nanoseconds)
            self._writer.write(conn, stamp, data)
            self._last_write = time.monotonic()
            self.count('written')

        def _check_drained(self):
            if self.finished or self.run_finished_at is None:
                return
            now = time.monotonic()
            if self._end_seen is None:
                self._end_seen = now
            if now - self._last_write >= DRAIN_QUIET or now - self._end_seen >= DRAIN_MAX:
                self.get_logger().info(f'run finished: {self.counters["written"]} messages '
                                       'written, closing the bag')
                self.finished = True

        def close(self):
            """Close the bag (writes metadata.yaml)."""
            if self._writer is not None:
                self._writer.close()
                self._writer = None
                print(f'recorder: closed {self.bag} ({self.counters["written"]} messages)',
                      flush=True)
except ImportError:  # pragma: no cover - bag reading works without rclpy
    RecorderNode = None


def read_bag(path):
    """Per-stamp content of a bag written by :class:`RecorderNode`.

    Returns
    -------
    dict
        ``truth`` {ns: BodyState}, ``commands`` {i: {ns: SubplaneCommand}}, ``refs``,
        ``setpoints`` (q_d), ``forces``, ``wrenches`` {ns: value}, ``rejected`` count.
    """
    from rosbags.rosbag2 import Reader
    store = make_typestore()
    odom, joints = {}, {}
    out = {'commands': {1: {}, 2: {}}, 'refs': {}, 'setpoints': {}, 'forces': {},
           'wrenches': {}, 'rejected': 0}
    cmd_topics = {TOPICS['command'].format(i=i): i for i in (1, 2)}
    with Reader(path) as reader:
        for conn, _, raw in reader.messages():
            topic = conn.topic
            if topic not in (TOPICS['ground_truth_odom'], TOPICS['ground_truth_joints'],
                             TOPICS['reference'], TOPICS['attitude_setpoint'],
                             TOPICS['force_command'], TOPICS['body_wrench']) and \
                    topic not in cmd_topics:
                continue
            msg = store.deserialize_cdr(raw, conn.msgtype)
            try:
                if topic == TOPICS['ground_truth_odom']:
                    ns, state = odom_to_state(msg)
                    odom[ns] = state
                elif topic == TOPICS['ground_truth_joints']:
                    ns, beta, beta_dot = joint_state_to_arrays(msg)
                    joints[ns] = (beta, beta_dot)
                elif topic == TOPICS['reference']:
                    ns, ref = msg_to_reference(msg)
                    out['refs'][ns] = ref
                elif topic == TOPICS['attitude_setpoint']:
                    ns, sp = msg_to_setpoint(msg)
                    out['setpoints'][ns] = sp.q_d
                elif topic == TOPICS['force_command']:
                    ns, force, _ = msg_to_wrench(msg)
                    out['forces'][ns] = force
                elif topic == TOPICS['body_wrench']:
                    ns, _, torque = msg_to_wrench(msg)
                    out['wrenches'][ns] = torque
                else:
                    i = cmd_topics[topic]
                    ns, cmd = msg_to_command(msg, i)
                    out['commands'][i][ns] = cmd
            except Rejected:
                out['rejected'] += 1
    truth = {}
    for ns, state in odom.items():
        if ns in joints:
            state.beta, state.beta_dot = joints[ns]
            truth[ns] = state
    out['truth'] = truth
    return out


def main(args=None):
    """Run a recorder node (``record --bag BAG``)."""
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if args is None else args)
    ap = argparse.ArgumentParser(prog='recording', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    rec = sub.add_parser('record')
    rec.add_argument('--bag', required=True)
    rec.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    rec.add_argument('--executor', default='single', choices=('single', 'events'))
    opts = ap.parse_args(remove_ros_args(argv)[1:])
    _, argv = split_executor_arg(argv)
    ros_argv = [argv[0], '--executor', opts.executor] + (
        argv[argv.index('--ros-args'):] if '--ros-args' in argv else [])
    return spin_nodes([lambda: RecorderNode(opts.bag, opts.storage)], args=ros_argv,
                      help_text=__doc__)


if __name__ == '__main__':
    raise SystemExit(main())
