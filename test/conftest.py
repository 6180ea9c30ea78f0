"""Test-wide setup: an isolated ROS domain for this run, and shared fixtures."""

from __future__ import annotations

import os

# Each test run gets its own DDS domain on localhost only, so parallel runs and
# other ROS processes on the machine cannot cross-talk. Set before rclpy loads.
os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

# after the environment above, which rclpy reads when it loads
from ros_fixtures import ros_context  # noqa: F401  (a fixture for every test)
