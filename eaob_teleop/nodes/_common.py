"""What every node's ``main()`` does (the Jazzy pattern of ros2/demos)."""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

__all__ = ["run_node", "make_executor"]


def make_executor(kind: str = "single", context=None):
    """``"events"``: rclpy's EventsExecutor (4-5x the message rate of the single-threaded one
    here); ``"single"``: SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(node_cls, args=None, executor: str = "single") -> None:
    """Init, spin ``node_cls()`` until Ctrl-C or shutdown, then destroy and shut down cleanly.

    The spin is a loop of ``spin_once(timeout_sec=0.1)``: in these wheels
    ``EventsExecutor.spin()`` busy-waits at 100 % of a core, a spin_once loop does not.

    A stop signal (SIGINT / SIGTERM: rclpy's handler shuts the context down) that arrives inside
    ``spin_once`` can make it raise (RCLError, RuntimeError, ...) on the already shut-down
    context: any exception raised once ``rclpy.ok()`` is false is a clean stop (exit 0); one
    raised while the context is still up is a real failure and propagates.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_cls()
        ex = make_executor(executor)
        ex.add_node(node)
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # the context was shut down under spin_once: a stop, not a failure
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
