"""The MAVLink bridge node, unchanged, with two timestamps added from outside (bench only).

Runs ``paduav_control.nodes.mavlink_bridge`` as its ``main()`` does (its node class and its
``BridgeExecutor``; ``--executor multi|events`` swaps in a ``MultiThreadedExecutor(4)``, the
earlier ``main()``, or an ``EventsExecutor``, for comparison), after wrapping two methods at
class level:

- ``MavlinkBridgeNode._on_command``: CLOCK_MONOTONIC when a ROS command reaches the node's
  subscription callback (before any conversion);
- ``SubplaneLink._send``: CLOCK_MONOTONIC right after the frame's ``sendto`` returned, with the
  message type and, for setpoints, the thrust [N] of the command the frame was encoded from.

Once the links are up it writes ``{"ports": [p1, p2]}`` to ``--ports``; on SIGINT/SIGTERM it
writes the timestamps to ``--out`` and exits. ROS arguments follow ``--ros-args``.
"""

import argparse
import json
import signal
import sys
import threading
import time


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ros_args = []
    if '--ros-args' in argv:
        k = argv.index('--ros-args')
        argv, ros_args = argv[:k], argv[k:]
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', required=True)
    ap.add_argument('--ports', required=True)
    ap.add_argument('--executor', default='shipped', choices=('shipped', 'multi', 'events'),
                    help="shipped: the executor of the node's main() (BridgeExecutor); "
                         'multi: MultiThreadedExecutor(4), the earlier main(); '
                         'events: an EventsExecutor (experiment)')
    args = ap.parse_args(argv)

    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from paduav_control.bridge import link as link_mod
    from paduav_control.nodes import mavlink_bridge as mb

    clock = time.monotonic_ns
    arrivals = []   # (subplane, thrust, t_ns)
    sends = []      # (subplane, type, thrust or None, t_ns)
    orig_on_command = mb.MavlinkBridgeNode._on_command
    orig_send = link_mod.SubplaneLink._send

    def on_command(self, msg, i):
        arrivals.append((i, float(msg.thrust), clock()))
        return orig_on_command(self, msg, i)

    def send(self, msg):
        out = orig_send(self, msg)
        t = clock()
        name = msg.get_type()
        thrust = None
        if name in ('SET_ATTITUDE_TARGET', 'SET_ACTUATOR_CONTROL_TARGET') and self.command:
            thrust = float(self.command.thrust)
        sends.append((self.cfg.index, name, thrust, t))
        return out

    mb.MavlinkBridgeNode._on_command = on_command
    link_mod.SubplaneLink._send = send

    rclpy.init(args=['bridge_node_probe'] + ros_args,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda s, f: stop.set())
    node = mb.MavlinkBridgeNode()
    if args.executor == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    elif args.executor == 'shipped' and hasattr(mb, 'BridgeExecutor'):
        executor = mb.BridgeExecutor(node.service_group)
    else:
        executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    ports = [lk.transport.local_address[1] for lk in node.bridge.links]
    with open(args.ports, 'w', encoding='utf-8') as stream:
        json.dump({'ports': ports}, stream)
    print(f'bridge probe: ports {ports}', flush=True)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    with open(args.out, 'w', encoding='utf-8') as stream:
        json.dump({'arrivals': arrivals, 'sends': sends}, stream)
    executor.shutdown(timeout_sec=1.0)
    node.close()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
