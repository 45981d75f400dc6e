"""ROS 2 nodes of the PADUAV stack (paper Figure 7), thin glue over ``paduav_control.core``.

Each module holds one ``rclpy.node.Node`` subclass and a ``main(args=None)``; the nodes only
convert messages, read parameters, schedule and call the core library. See ``docs/node_stack.md``.
"""
