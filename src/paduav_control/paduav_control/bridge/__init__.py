"""MAVLink bridge core (ROS-free): frames, calibration, profiles, links, safety, services."""
