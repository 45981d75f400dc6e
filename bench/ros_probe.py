"""Probe node of the ROS stack benchmark: receive time of every stamped message of the loop.

Subscribes (same QoS as the stack: RELIABLE, KEEP_LAST 10) to the lockstep topics and records,
for each message, its header stamp and ``time.monotonic_ns()`` at the callback (CLOCK_MONOTONIC
is the same clock in every process of this host). On SIGINT/SIGTERM it writes
``{topic: [[stamp_ns, recv_ns], ...]}`` as JSON to ``--out`` and exits.

Run with the workspace's Python after ``source install/setup.bash``:
``python bench/ros_probe.py --out FILE [--executor single|events]``.
"""

import argparse
import json
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

TOPICS = (
    ('odom', '/paduav/odom', ('nav_msgs.msg', 'Odometry')),
    ('reference', '/paduav/reference', ('paduav_msgs.msg', 'FlatReference')),
    ('force_command', '/paduav/force_command', ('geometry_msgs.msg', 'WrenchStamped')),
    ('attitude_setpoint', '/paduav/attitude_setpoint', ('paduav_msgs.msg', 'AttitudeSetpoint')),
    ('allocation1', '/paduav/subplane1/allocation', ('paduav_msgs.msg', 'SubplaneCommand')),
    ('allocation2', '/paduav/subplane2/allocation', ('paduav_msgs.msg', 'SubplaneCommand')),
    ('command1', '/paduav/subplane1/command', ('paduav_msgs.msg', 'SubplaneCommand')),
    ('command2', '/paduav/subplane2/command', ('paduav_msgs.msg', 'SubplaneCommand')),
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', required=True)
    ap.add_argument('--executor', default='events', choices=('single', 'events'))
    args = ap.parse_args(argv)

    import importlib

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda s, f: stop.append(s))
    node = rclpy.create_node('bench_probe')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
    data = {name: [] for name, _, _ in TOPICS}
    clock = time.monotonic_ns
    subs = []
    for name, topic, (module, cls) in TOPICS:
        msg_type = getattr(importlib.import_module(module), cls)
        rows = data[name]

        def cb(msg, rows=rows):
            now = clock()
            st = msg.header.stamp
            rows.append((st.sec * 1_000_000_000 + st.nanosec, now))
        subs.append(node.create_subscription(msg_type, topic, cb, qos))
    executor = common.make_executor(args.executor)
    executor.add_node(node)
    print('probe: ready', flush=True)
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
    finally:
        with open(args.out, 'w', encoding='utf-8') as stream:
            json.dump(data, stream)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
