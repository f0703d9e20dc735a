"""run_node / run_nodes: an exception raised once the context is shut down (a stop signal inside
spin_once) is a clean stop; one raised while the context is up propagates. A first stop signal
only ends the spin loop (never a KeyboardInterrupt in the middle of a callback or of rclpy's
bookkeeping, which left a half-built rclpy Task whose __del__ printed a traceback at exit); a
second one interrupts at once; either way every node is destroyed and the handlers restored."""

import os
import signal

import pytest
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from eaob_teleop.nodes.runtime import run_node, run_nodes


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


class _Ticker(Node):
    """Publishes from a 1 ms timer (it would fail on a shut-down context) and sends this process
    ``signals`` stop signals at its 20th tick; counts what it did after them."""

    def __init__(self, name: str, signals: list, made: list, destroyed: list, after: list) -> None:
        super().__init__(name)
        self.pub = self.create_publisher(JointState, "x", 10)
        self.create_timer(0.001, self._tick)
        self._n, self._signals, self._destroyed, self._after = 0, signals, destroyed, after
        made.append(self)

    def _tick(self) -> None:
        self._n += 1
        self.pub.publish(JointState())
        if self._n > 20:
            self._after.append(self.get_name())
        if self._n == 20 and self._signals:
            for sig in self._signals:
                os.kill(os.getpid(), sig)
            self._signals.clear()

    def destroy_node(self):
        self._destroyed.append(self.get_name())
        super().destroy_node()


@pytest.mark.parametrize("executor", ["single", "events"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_the_loop_and_destroys_every_node(executor, sig):
    made, destroyed, after = [], [], []
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signals = [sig]
    run_nodes(lambda nodes: nodes.extend(_Ticker(n, signals, made, destroyed, after) for n in "ab"),
              args=[], executor=executor)
    assert len(made) == 2 and sorted(destroyed) == ["a", "b"]
    assert not rclpy.ok()
    assert {s: signal.getsignal(s) for s in before} == before
    assert signals == []                                   # the signal was sent


@pytest.mark.parametrize("executor", ["single", "events"])
def test_a_second_stop_signal_interrupts_at_once(executor):
    """Two SIGINTs inside one callback (a tired user's double Ctrl-C): the second raises
    KeyboardInterrupt out of that callback, so no further callback runs; the nodes are still
    destroyed and run_nodes returns normally."""
    made, destroyed, after = [], [], []
    signals = [signal.SIGINT, signal.SIGINT]
    run_nodes(lambda nodes: nodes.append(_Ticker("a", signals, made, destroyed, after)),
              args=[], executor=executor)
    assert destroyed == ["a"] and after == []
    assert not rclpy.ok()
