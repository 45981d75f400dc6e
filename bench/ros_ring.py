"""The rclpy ceiling of a lockstep loop: a ring of N processes relaying one message, no work.

Process ``i`` subscribes to ``/paduav_ring/r{i}`` and republishes every message it gets on
``/paduav_ring/r{i+1 mod N}``; process 0 (the origin) timestamps each message's return with
CLOCK_MONOTONIC and sends the next lap. The message is a ``std_msgs/Float64MultiArray`` of 32
doubles (about the size of the stack's odometry payload), RELIABLE, KEEP_LAST 1, as in the
stack's lockstep topics. A lap is N DDS deliveries in series, like the stack's lockstep period
(odometry -> reference -> position -> allocation -> attitude -> joint trackers -> plant), with
none of the stack's computation: what no lockstep loop of N Python processes can beat here.

Usage (workspace venv, ROS sourced): ``python bench/ros_ring.py --processes 6 --laps 3000
--executor events --out ring.json``; the driver is :func:`run_ring`, used by
``bench_ros_stack.py``.
"""

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402


def _node_main(args):
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = Node(f'paduav_ring_{args.index}')
    qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    n = args.processes
    pub = node.create_publisher(Float64MultiArray, f'/paduav_ring/r{(args.index + 1) % n}', qos)
    laps = []
    state = {'sent': None, 'count': 0, 'done': False}
    total = args.warmup + args.laps

    def relay(msg):
        pub.publish(msg)

    def back(msg):
        now = time.monotonic_ns()
        if state['sent'] is not None and state['count'] >= args.warmup:
            laps.append(now - state['sent'])
        state['count'] += 1
        if state['count'] >= total:
            state['done'] = True
            return
        state['sent'] = time.monotonic_ns()
        pub.publish(msg)

    node.create_subscription(Float64MultiArray, f'/paduav_ring/r{args.index}',
                             back if args.index == 0 else relay, qos)
    executor = common.make_executor(args.executor)
    executor.add_node(node)
    print('ready', flush=True)
    t_start = None
    deadline = time.monotonic() + args.timeout
    try:
        if args.index == 0:
            # wait until every hop of the ring is matched, then start the first lap
            while time.monotonic() < deadline:
                counts = [node.count_subscribers(f'/paduav_ring/r{i}') for i in range(n)]
                if all(c >= 1 for c in counts):
                    break
                executor.spin_once(timeout_sec=0.05)
            time.sleep(0.5)
            msg = Float64MultiArray()
            msg.data = [float(i) for i in range(32)]
            t_start = time.monotonic()
            state['sent'] = time.monotonic_ns()
            pub.publish(msg)
            while not state['done'] and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            wall = time.monotonic() - t_start
            measured = len(laps)
            res = {'processes': n, 'executor': args.executor, 'laps': measured,
                   'warmup': args.warmup, 'wall_s': wall, 'lap_ns': laps,
                   'complete': state['done']}
            with open(args.out, 'w', encoding='utf-8') as stream:
                json.dump(res, stream)
        else:
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def run_ring(processes, executor, laps, env, work, warmup=200, timeout=120.0):
    """Start the ring, wait for the origin's result; returns a dict with ``lap_ns``."""
    out = os.path.join(work, f'ring_{executor}_{processes}.json')
    if os.path.exists(out):
        os.remove(out)
    here = os.path.abspath(__file__)
    procs = []
    try:
        for i in range(processes - 1, -1, -1):     # the origin last
            argv = [sys.executable, here, '--index', str(i), '--processes', str(processes),
                    '--laps', str(laps), '--warmup', str(warmup), '--executor', executor,
                    '--out', out, '--timeout', str(timeout)]
            p = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, start_new_session=True)
            procs.append(p)
            line = p.stdout.readline()
            if 'ready' not in line:
                return {'error': f'ring process {i} did not start: {line.strip()}'}
        origin = procs[-1]
        try:
            origin.wait(timeout=timeout + 10.0)
        except subprocess.TimeoutExpired:
            return {'error': 'ring origin timed out'}
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    if not os.path.isfile(out):
        return {'error': 'the ring origin wrote no result'}
    with open(out, 'r', encoding='utf-8') as stream:
        return json.load(stream)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--index', type=int, default=0)
    ap.add_argument('--processes', type=int, default=6)
    ap.add_argument('--laps', type=int, default=3000)
    ap.add_argument('--warmup', type=int, default=200)
    ap.add_argument('--executor', choices=('single', 'events'), default='events')
    ap.add_argument('--out', default='ring.json')
    ap.add_argument('--timeout', type=float, default=120.0)
    return _node_main(ap.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
