"""ROS-free control core of the PADUAV stack (numpy/scipy only)."""
