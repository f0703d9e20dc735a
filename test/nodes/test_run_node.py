"""run_node: an exception raised once the context is shut down (a stop signal inside spin_once)
is a clean stop; one raised while the context is up propagates."""

import pytest
import rclpy
from rclpy.node import Node

from eaob_teleop.nodes.runtime import run_node


class _Stopper(Node):
    """Shuts the (global) context down from a callback, then raises as rcl does on a dead
    context."""

    def __init__(self, shutdown: bool) -> None:
        super().__init__("stopper")
        self.create_timer(0.01, lambda: self._tick(shutdown))

    def _tick(self, shutdown: bool) -> None:
        if shutdown:
            rclpy.shutdown()
        raise RuntimeError("rcl: context is invalid")


def test_exception_after_shutdown_is_a_clean_stop():
    run_node(lambda: _Stopper(shutdown=True), args=[])      # returns, no exception
    assert not rclpy.ok()


def test_exception_while_running_propagates():
    with pytest.raises(RuntimeError, match="context is invalid"):
        run_node(lambda: _Stopper(shutdown=False), args=[])
    assert not rclpy.ok()                                   # still shut down in finally
