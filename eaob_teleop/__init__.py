"""eaob_teleop: sensorless bilateral haptic teleoperation with Improved Extended Active Observers.

The core library (everything except :mod:`eaob_teleop.nodes`) imports no rclpy.
"""

__version__ = "0.1.0"
