"""Session-wide test settings.

DDS isolation: every node a test starts joins a domain of this pytest process's own (unless the
caller chose one), so other ROS 2 processes on the host (another test run, a demo) cannot talk
to them. rclpy reads ROS_DOMAIN_ID when a context is initialized; subprocesses inherit it.
"""

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
