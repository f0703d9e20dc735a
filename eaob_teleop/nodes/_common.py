"""What every node's ``main()`` does (the Jazzy pattern of ros2/demos)."""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException

__all__ = ["run_node"]


def run_node(node_cls, args=None) -> None:
    """Init, spin ``node_cls()`` until Ctrl-C or shutdown, then destroy and shut down cleanly."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_cls()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
