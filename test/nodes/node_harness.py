"""The launch-free node-test harness the node tests share (STYLE: no launch, a private Context).

:class:`NodeHarness`: the node under test (``self.node``) and a helper node (``self.h``, which the
test's subclass gives its publishers and subscriptions) on a private rclpy Context and one
SingleThreadedExecutor, with ``spin_until``, ``settle`` and ``close``."""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor


class NodeHarness:
    #: spin_once timeout inside spin_until, and spin_until's default wall-time limit (s)
    spin_period = 0.02
    spin_timeout = 10.0
    #: settle(): how many spin_once calls of which timeout
    settle_steps = 5
    settle_period = 0.01

    def __init__(self, make_node: Callable, *, domain_id: int | None = None,
                 helper: str = "harness") -> None:
        """``make_node(context)`` builds the node under test."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, **({} if domain_id is None else {"domain_id": domain_id}))
        self.node = make_node(self.ctx)
        self.h = rclpy.create_node(helper, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.h)

    def spin_until(self, cond: Callable[[], bool], timeout: float | None = None) -> None:
        t_end = time.monotonic() + (self.spin_timeout if timeout is None else timeout)
        while not cond():
            self.ex.spin_once(timeout_sec=self.spin_period)
            assert time.monotonic() < t_end, "timed out"

    def settle(self, n: int | None = None) -> None:
        for _ in range(self.settle_steps if n is None else n):
            self.ex.spin_once(timeout_sec=self.settle_period)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.h.destroy_node()
        self.ctx.try_shutdown()
