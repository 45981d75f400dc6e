"""ROS 2 node: the centre flight controller's ODOMETRY -> ``/paduav/odom`` (issue 15, item 3).

On the vehicle the body state comes from the flight controller in the frame's centre: it sends
MAVLink ODOMETRY (pose in MAV_FRAME_LOCAL_NED, twist in MAV_FRAME_BODY_FRD, 21-element
covariances). This node, on the companion computer beside ``mavlink_bridge``, listens on
``url`` (``udpin:HOST:PORT``) and publishes each ODOMETRY as ``nav_msgs/Odometry`` in REP-103 /
REP-105 (pose in ``world`` ENU, twist in ``base_link`` FLU, covariances converted), through the
bridge's one conversion module :mod:`paduav_control.bridge.frames`. The stamp is the message's
``time_usec`` (the autopilot's time: the simulation time in SITL, where it is the plant's step
stamp t_k). A frame that is not ODOMETRY from ``source_system``, or that carries a non-finite
value, is counted and dropped.

Parameters: ``url`` (udpin:127.0.0.1:14542), ``source_system`` (3).
"""

import math
import select
import socket
import threading

from nav_msgs.msg import Odometry
import numpy as np
from pymavlink.dialects.v20 import common as mavlink2
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from paduav_control.bridge import frames
from paduav_control.nodes.conversions import BODY_FRAME, WORLD_FRAME
from paduav_control.nodes.executors import run_single
from paduav_control.nodes.topics import data_qos, TOPICS


class MavlinkOdometryNode(Node):
    """ODOMETRY over UDP -> ``/paduav/odom`` (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('mavlink_odometry', **kwargs)
        url = self.declare_parameter('url', 'udpin:127.0.0.1:14542', ParameterDescriptor(
            description='udpin:HOST:PORT on which the centre autopilot sends ODOMETRY',
            read_only=True)).value
        self.source_system = int(self.declare_parameter('source_system', 3, ParameterDescriptor(
            description='MAVLink system id of the centre autopilot', read_only=True)).value)
        scheme, _, rest = url.partition(':')
        host, _, port = rest.rpartition(':')
        if scheme != 'udpin' or not port.isdigit():
            raise ValueError(f'url: expected udpin:HOST:PORT, got {url!r}')
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, int(port)))
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.pub = self.create_publisher(Odometry, TOPICS['odom'], data_qos(10))
        self.counts = {'published': 0, 'dropped': 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='odometry-rx', daemon=True)
        self._thread.start()
        self.get_logger().info(f'ODOMETRY of system {self.source_system} on {url} -> '
                               f'{TOPICS["odom"]}')

    def _run(self):
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.sock], [], [], 0.2)
                if not ready:
                    continue
                data = self.sock.recv(65535)
            except (OSError, ValueError):
                return
            for msg in self.parser.parse_buffer(data) or []:
                self.on_message(msg)

    def on_message(self, msg):
        """Publish one ODOMETRY as nav_msgs/Odometry; returns the message or None (dropped)."""
        if msg.get_type() != 'ODOMETRY' or msg.get_srcSystem() != self.source_system:
            self.counts['dropped'] += 1
            return None
        out = odometry_message(msg)
        if out is None:
            self.counts['dropped'] += 1
            self.get_logger().warn('non-finite ODOMETRY dropped', throttle_duration_sec=1.0)
            return None
        self.pub.publish(out)
        self.counts['published'] += 1
        return out

    def close(self):
        """Stop the receiver."""
        self._stop.set()
        self._thread.join(1.0)
        self.sock.close()


def odometry_message(msg):
    """MAVLink ODOMETRY -> nav_msgs/Odometry (ENU/FLU, covariances converted), or None."""
    vals = [msg.x, msg.y, msg.z, *msg.q, msg.vx, msg.vy, msg.vz, msg.rollspeed,
            msg.pitchspeed, msg.yawspeed]
    if not all(math.isfinite(v) for v in vals) or np.linalg.norm(msg.q) < 0.5:
        return None
    p, q, v, w = frames.odometry_from_mavlink([msg.x, msg.y, msg.z], list(msg.q),
                                              [msg.vx, msg.vy, msg.vz],
                                              [msg.rollspeed, msg.pitchspeed, msg.yawspeed])
    out = Odometry()
    out.header.frame_id, out.child_frame_id = WORLD_FRAME, BODY_FRAME
    out.header.stamp.sec, out.header.stamp.nanosec = divmod(int(msg.time_usec) * 1000,
                                                            1_000_000_000)
    pp, po, tl, ta = out.pose.pose.position, out.pose.pose.orientation, out.twist.twist.linear, \
        out.twist.twist.angular
    pp.x, pp.y, pp.z = (float(c) for c in p)
    po.x, po.y, po.z, po.w = (float(c) for c in q)
    tl.x, tl.y, tl.z = (float(c) for c in v)
    ta.x, ta.y, ta.z = (float(c) for c in w)
    for src, dst, t in ((msg.pose_covariance, out.pose, frames.T_NED_ENU),
                        (msg.velocity_covariance, out.twist, frames.T_FLU_FRD)):
        if math.isfinite(src[0]):    # NaN first element: unknown (MAVLink)
            c = frames.covariance_between(frames.covariance_from_urt(src), t)
            dst.covariance = [float(x) for x in c.reshape(-1)]
    return out


def main(args=None):
    """Run the node until shutdown."""
    return run_single(MavlinkOdometryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
