"""What every node's ``main()`` does (the Jazzy pattern of ros2/demos)."""

from __future__ import annotations

import signal
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

__all__ = ["publish_diagnostics", "run_node", "run_nodes", "make_executor"]


def make_executor(kind: str = "single", context=None):
    """``"events"``: rclpy's EventsExecutor (4-5x the message rate of the single-threaded one
    here); ``"single"``: SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(node_cls, args=None, executor: str = "single") -> None:
    """Init, spin ``node_cls()`` until Ctrl-C or shutdown, then destroy and shut down cleanly
    (:func:`run_nodes` with one node)."""
    run_nodes(lambda nodes: nodes.append(node_cls()), args, executor)


def run_nodes(build, args=None, executor: str = "single") -> None:
    """Init, ``build(nodes)`` (appends the nodes to the list it is given, so the ones made before
    a failing one are still destroyed), spin them all on one executor until Ctrl-C or shutdown,
    then destroy every node and shut down cleanly.

    The spin is a loop of ``spin_once(timeout_sec=0.1)``: in these wheels
    ``EventsExecutor.spin()`` busy-waits at 100 % of a core, a spin_once loop does not.

    Stop signals (SIGINT / SIGTERM): with the ``"events"`` executor, called from the main thread,
    they only set a flag that ends the loop after the current ``spin_once`` (rclpy's own handlers
    are not installed: they shut the context down from another thread while callbacks still
    publish, and the EventsExecutor logs each such failure as FATAL). Otherwise rclpy's handlers
    shut the context down, and any exception raised once ``rclpy.ok()`` is false is a clean stop
    (exit 0); one raised while the context is still up is a real failure and propagates.
    """
    stop: list = []
    own = executor == "events" and threading.current_thread() is threading.main_thread()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO if own else None)
    old = {s: signal.signal(s, lambda signum, frame: stop.append(signum))
           for s in (signal.SIGINT, signal.SIGTERM)} if own else {}
    nodes: list = []
    try:
        build(nodes)
        ex = make_executor(executor)
        for node in nodes:
            ex.add_node(node)
        while rclpy.ok() and not stop:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # the context was shut down under spin_once: a stop, not a failure
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)


def publish_diagnostics(node, publisher, status, values: dict) -> None:
    """Fill ``status.values`` from ``values`` (key -> anything str() can show) and publish it
    on ``publisher`` (/diagnostics) as a one-status DiagnosticArray stamped with the node's clock."""
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue

    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.status = [status]
    publisher.publish(arr)
