"""PADUAV control stack: control core, ROS 2 nodes and the MAVLink bridge."""
