"""The launch-free node-test harness the node tests share (STYLE: no launch, a private Context).

:class:`NodeHarness`: the node under test (``self.node``) and a helper node (``self.h``, which the
test's subclass gives its publishers and subscriptions) on a private rclpy Context and one
SingleThreadedExecutor, with ``spin_until``, ``settle`` and ``close``.

Sim time (opt-in, ``sim_time=True``): the nodes check every message stamp against their own
clock (too far ahead: rejected; too old: stale), so a test that publishes stamps like k * 1 ms
runs the node under test with ``use_sim_time`` (the subclass passes
``Parameter("use_sim_time", value=True)``; checked here) and sets that clock with
:meth:`clock`: the helper publishes rosgraph_msgs/Clock on /clock (rclpy's TimeSource subscribes
it) and spins until the node's clock reads exactly that time, so clock and stamps are equal and
the test stays deterministic. The node's timers (e.g. the 1 Hz /diagnostics) then fire only when
the test moves the clock past them."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock as ClockMsg


class NodeHarness:
    #: spin_once timeout inside spin_until, and spin_until's default wall-time limit (s)
    spin_period = 0.02
    spin_timeout = 10.0
    #: settle(): how many spin_once calls of which timeout
    settle_steps = 5
    settle_period = 0.01
    #: clock(): re-publish the /clock message this often (wall s) while waiting (the TimeSource
    #: subscription is best effort, depth 1)
    clock_republish_s = 0.2

    def __init__(self, make_node: Callable, *, domain_id: int | None = None,
                 helper: str = "harness", sim_time: bool = False) -> None:
        """``make_node(context)`` builds the node under test (with ``use_sim_time`` True if
        ``sim_time``)."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, **({} if domain_id is None else {"domain_id": domain_id}))
        self.node = make_node(self.ctx)
        self.h = rclpy.create_node(helper, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.h)
        self.sim_time = sim_time
        self.clock_pub = None
        if sim_time:
            assert self.node.get_parameter("use_sim_time").value, \
                "sim_time=True: build the node with use_sim_time=True"
            self.clock_pub = self.h.create_publisher(ClockMsg, "/clock", 10)
            self.spin_until(lambda: self.clock_pub.get_subscription_count() > 0)

    def spin_until(self, cond: Callable[[], bool], timeout: float | None = None) -> None:
        t_end = time.monotonic() + (self.spin_timeout if timeout is None else timeout)
        while not cond():
            self.ex.spin_once(timeout_sec=self.spin_period)
            assert time.monotonic() < t_end, "timed out"

    def settle(self, n: int | None = None) -> None:
        for _ in range(self.settle_steps if n is None else n):
            self.ex.spin_once(timeout_sec=self.settle_period)

    def now_ns(self) -> int:
        """The node under test's clock (ns)."""
        return self.node.get_clock().now().nanoseconds

    def clock(self, ns: int) -> None:
        """Publish /clock ``ns`` and spin until the node under test's clock reads exactly ``ns``
        (sim_time harnesses only)."""
        assert self.clock_pub is not None, "clock(): the harness was made without sim_time=True"
        ns = int(ns)
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        t_end = time.monotonic() + self.spin_timeout
        while self.now_ns() != ns:
            self.clock_pub.publish(msg)
            t_next = min(t_end, time.monotonic() + self.clock_republish_s)
            while self.now_ns() != ns and time.monotonic() < t_next:
                self.ex.spin_once(timeout_sec=self.spin_period)
            assert self.now_ns() == ns or time.monotonic() < t_end, \
                f"timed out waiting for the node clock to read {ns} ns (reads {self.now_ns()} ns)"

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.h.destroy_node()
        self.ctx.try_shutdown()


def domain_processes(domain: str, exclude: tuple[int, ...] = ()) -> list[int]:
    """pids of live (non-zombie) processes whose environment has ROS_DOMAIN_ID=domain (this
    test process and ``exclude`` left out): what a stopped graph must leave none of."""
    found = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit() or int(p.name) == os.getpid() or int(p.name) in exclude:
            continue
        try:
            if f"ROS_DOMAIN_ID={domain}".encode() not in (p / "environ").read_bytes().split(b"\0"):
                continue
            if (p / "stat").read_text().split()[2] != "Z":
                found.append(int(p.name))
        except OSError:
            pass
    return found


@contextlib.contextmanager
def whole_graph(scenario: str, bag_dir, probe_name: str = "_probe"):
    """Every node of ``run_all.sh --composed all`` (the launcher's own arguments, built by the
    ``site`` entry point's builder) in a private Context with a ``probe`` node, on one
    EventsExecutor; yields ``(ex, probe, {fully qualified name: node}, fqs in start order)``."""
    from eaob_teleop.launch import graph_processes
    from eaob_teleop.nodes.runtime import make_executor
    from eaob_teleop.nodes.site import build_site, parse_site_args

    (_, fqs, argv), = graph_processes("all", scenario, bag_dir=str(bag_dir), session="s", max_steps=10)
    _, specs = parse_site_args(argv[1:])
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    probe = ex = None
    try:
        build_site(specs, nodes, context=ctx)
        probe = rclpy.create_node(probe_name, context=ctx)
        ex = make_executor("events", context=ctx)
        for n in [*nodes, probe]:
            ex.add_node(n)
        yield ex, probe, {n.get_fully_qualified_name(): n for n in nodes}, list(fqs)
    finally:
        if ex is not None:
            ex.shutdown()
        for n in [probe, *reversed(nodes)]:
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown(context=ctx)
