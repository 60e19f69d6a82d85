"""
Test isolation for ROS: every test process gets its own ROS domain on loopback, so two test
runs at once (or a demo) never see each other's topics. Set before rclpy is imported.
"""

import os
import random

# Domain ids 1..200 keep Fast DDS's ports valid; the pid makes parallel runs differ.
os.environ['ROS_DOMAIN_ID'] = str(random.Random(os.getpid()).randint(1, 200))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
