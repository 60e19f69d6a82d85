"""ROS 2 Jazzy nodes for simulating and controlling the PUMA 560 arm."""
