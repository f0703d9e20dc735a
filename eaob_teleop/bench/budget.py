"""``eaob-bench budget``: the graph's CPU per control period by component, measured in ONE
process (the launcher's "all" composition: every node on one EventsExecutor, realtime at 1/dt),
against the period; and the cost of one message hop in one process. See
:func:`bench_graph_budget`.

Why: to know which part of the graph a control period's CPU goes to, and what one core can hold.
"""

from __future__ import annotations

import os
import tempfile
import time

from .. import native
from ..scenario import load_scenario
from ..launch import graph_processes

__all__ = ["bench_graph_budget"]

#: (component, class name, method) of the node callbacks and core calls the budget times
_BUDGET_METHODS = (
    ("plant (RK4 substeps, both devices)", "PhantomSimNode", "_step_devices"),
    ("simulator tick: encoders + truths", "PhantomSimNode", "_realtime_tick"),
    ("simulator torque in", "PhantomSimNode", "_on_torque"),
    ("device", "DeviceNode", "_on_encoder"),
    ("device", "DeviceNode", "_on_torque_cmd"),
    ("observer node (gate, Estimate message)", "ObserverNode", "_on_joint_states"),
    ("controller node (gates, packet, command)", "ControllerNode", "_on_estimate"),
    ("controller node (gates, packet, command)", "ControllerNode", "_on_inbound"),
    ("relay", "DelayRelayNode", "_on_packet"),
    ("relay", "DelayRelayNode", "_on_timer"),
    ("recorder (batched take + record)", "RecorderNode", "_drain"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "*", "_publish_diagnostics"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "DelayRelayNode", "_publish_stats"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "RecorderNode", "_discover"),
)
#: per-instance core calls timed apart from their node's callback: (component, node class, path)
_BUDGET_CORE = (
    ("observer step (IEAOB)", "ObserverNode", ("est", "step")),
    ("control law", "ControllerNode", ("law", "torque")),
    ("bag write (MCAP, zstd chunks)", "RecorderNode", ("writer", "write")),
)
PUBLISH_ALL = "publish (rclpy conversion, CDR, DDS write), all topics"
EXECUTOR = "executor + DDS delivery (take, deserialize, dispatch, DDS threads)"


def bench_graph_budget(seconds: float = 5.0, scenario: str = "thesis_5_4_3", *, hops: int = 3000,
                       log=None) -> dict:
    """The graph's CPU budget per control period, measured in ONE process (``--config all``:
    every node on one EventsExecutor, realtime at 1/dt for ``seconds``), against the period.

    Two runs: the plain one gives ``cpu_us_per_period`` (process CPU of every thread, DDS ones
    included, per simulated period); the second times every node callback, the core calls inside
    them (observer step, control law, bag write) and every ``publish`` (rclpy message conversion,
    CDR serialization, DDS write) on the thread clock, exclusive of what they call that is timed
    apart; what is left of the process CPU is the executor and DDS delivery (take, deserialize,
    the callbacks' dispatch, DDS threads). ``components``: {name: {"us_per_period", "calls_per_period",
    "us_per_call"}}; the timing itself adds ~1 us per timed call. ``hop_us`` / ``hop_raw_us``: one
    message hop in one process (publish + take + callback) alone. A period with more CPU than
    ``period_us`` cannot be kept by one core; two cores give at most twice that, split by process."""
    say = log or (lambda *a: None)
    cfg = load_scenario(scenario)
    steps = int(round(seconds / cfg.dt))
    timer = _Timer()
    with tempfile.TemporaryDirectory(prefix="eaob_budget_") as work:
        say(f"one message hop, {hops} messages")
        hop = _hop_cost(hops)
        say(f"graph in one process, plain, {seconds:g} s")
        plain = _run_in_one_process(scenario, steps, work + "/plain", None)
        say(f"graph in one process, timed, {seconds:g} s")
        timed_run = _run_in_one_process(scenario, steps, work + "/timed", timer)
    comps, pubs = _components(timer.acc, timed_run["periods"], timed_run["cpu_us"] / timed_run["periods"])
    return {
        "scenario": scenario, "seconds": seconds, "period_us": cfg.dt * 1e6, "cpus": os.cpu_count(),
        "native": native.status(),
        "cpu_us_per_period": plain["cpu_us"] / max(plain["periods"], 1),
        "cpu_us_per_period_timed": timed_run["cpu_us"] / timed_run["periods"],
        "periods": plain["periods"], "wall_s": plain["wall_s"], "overruns": plain["overruns"],
        "answered_per_period": plain["answered"] / max(plain["periods"], 1),
        "components": dict(sorted(comps.items(), key=lambda kv: -kv[1]["us_per_period"])),
        "publish_by_topic": dict(sorted(pubs.items(), key=lambda kv: -kv[1]["us_per_period"])),
        **hop,
    }


class _Timer:
    """Thread-clock time per name, exclusive of the timed calls made inside (``acc``: {name:
    [ns, calls]}); ``wrap(name, f)`` is ``f`` timed; ``patch`` / ``restore`` swap attributes."""

    def __init__(self) -> None:
        self.acc: dict[str, list[int]] = {}
        self._stack: list[int] = []
        self._saved: list[tuple[object, str, object]] = []

    def wrap(self, name: str, f):
        tt, stack, acc = time.thread_time_ns, self._stack, self.acc

        def wrapper(*a, **k):
            t0 = tt()
            stack.append(0)
            try:
                return f(*a, **k)
            finally:
                inner = stack.pop()
                d = tt() - t0
                e = acc.setdefault(name, [0, 0])
                e[0] += d - inner
                e[1] += 1
                if stack:
                    stack[-1] += d
        return wrapper

    def patch(self, obj, attr: str, new) -> None:
        self._saved.append((obj, attr, getattr(obj, attr) if not isinstance(obj, type) else obj.__dict__[attr]))
        setattr(obj, attr, new)

    def restore(self) -> None:
        for obj, attr, f in reversed(self._saved):
            setattr(obj, attr, f)
        self._saved.clear()


def _node_classes() -> dict:
    from ..nodes import controller, delay_relay, device, observer, phantom_sim, recorder

    return {c.__name__: c for c in (phantom_sim.PhantomSimNode, device.DeviceNode, observer.ObserverNode,
                                    controller.ControllerNode, delay_relay.DelayRelayNode, recorder.RecorderNode)}


def _instrument_classes(timer: _Timer) -> None:
    """Every node callback of :data:`_BUDGET_METHODS` and ``Publisher.publish`` (per topic) timed."""
    from rclpy.publisher import Publisher

    for comp, cls_name, meth in _BUDGET_METHODS:
        for cname, cls in _node_classes().items():
            if cls_name in ("*", cname) and meth in cls.__dict__:
                timer.patch(cls, meth, timer.wrap(comp, cls.__dict__[meth]))
    orig_publish = Publisher.publish

    def publish(self, msg):
        return timer.wrap(f"publish {self.topic_name.rsplit('/', 1)[-1]}", orig_publish)(self, msg)
    timer.patch(Publisher, "publish", publish)


def _instrument_cores(timer: _Timer, nodes: list) -> None:
    """The core calls of :data:`_BUDGET_CORE` timed on each node instance."""
    for node in nodes:
        for comp, cname, (attr, meth) in _BUDGET_CORE:
            if type(node).__name__ == cname:
                obj = getattr(node, attr)
                setattr(obj, meth, timer.wrap(comp, getattr(obj, meth)))


def _run_in_one_process(scenario: str, steps: int, work: str, timer: _Timer | None) -> dict:
    """The launcher's "all" graph built in this process on one EventsExecutor, spun from the
    first sample to the simulator's end; ``timer``: instrumented. Process CPU, wall time, periods,
    overruns, torques answered per side."""
    import rclpy

    from ..nodes import controller, phantom_sim
    from ..nodes.runtime import LOCKSTEP_DEPTH, make_executor
    from ..nodes.site import build_site, parse_site_args

    proc, = graph_processes("all", scenario, bag_dir=work, session="budget", max_steps=steps)
    _, specs = parse_site_args(list(proc.argv[1:]))
    # every sample stepped (the lockstep depth, no latest-wins skips): the budget is the cost of
    # one period's whole work, not of what an overloaded graph got round to
    specs = [(kind, [*args, "-p", f"input_depth:={LOCKSTEP_DEPTH}"]) for kind, args in specs]
    if timer is not None:
        _instrument_classes(timer)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    try:
        build_site(specs, nodes, context=ctx)
        if timer is not None:
            _instrument_cores(timer, nodes)
        sim = next(n for n in nodes if isinstance(n, phantom_sim.PhantomSimNode))
        ex = make_executor("events", context=ctx)
        for node in nodes:
            ex.add_node(node)
        while sim.k < 0:                        # until the first sample (graph up)
            ex.spin_once(timeout_sec=0.05)
        if timer is not None:
            timer.acc.clear()
        c0, w0 = time.process_time_ns(), time.monotonic()
        while not sim.finished:
            ex.spin_once(timeout_sec=0.1)
        c1, w1 = time.process_time_ns(), time.monotonic()
        return {"periods": sim.counts["steps"] - 1, "cpu_us": (c1 - c0) / 1e3, "wall_s": w1 - w0,
                "overruns": sim.counts["realtime_overruns"],
                "answered": sum(int(n.counts["torques"]) for n in nodes
                                if isinstance(n, controller.ControllerNode)) / 2}
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        if timer is not None:
            timer.restore()


def _row(us: float, calls: float) -> dict:
    return {"us_per_period": us, "calls_per_period": calls, "us_per_call": us / max(calls, 1e-9)}


def _components(acc: dict, per: int, total: float) -> tuple[dict, dict]:
    """(components, publish_by_topic) per period from the timer's totals over ``per`` periods;
    ``total``: the timed run's process CPU per period (what is not timed is the executor's)."""
    comps: dict[str, dict] = {}
    pubs: dict[str, dict] = {}
    for name, (ns, calls) in acc.items():
        row = {"us_per_period": ns / 1e3 / per, "calls_per_period": calls / per,
               "us_per_call": ns / 1e3 / max(calls, 1)}
        (pubs if name.startswith("publish ") else comps)[name] = row
    timed_us = sum(r["us_per_period"] for r in (*comps.values(), *pubs.values()))
    comps[PUBLISH_ALL] = _row(sum(r["us_per_period"] for r in pubs.values()),
                              sum(r["calls_per_period"] for r in pubs.values()))
    callbacks = sum(r["calls_per_period"] for k, r in comps.items()
                    if not k.startswith(("publish", "observer step", "control law", "bag write", "plant")))
    comps[EXECUTOR] = _row(total - timed_us, callbacks)
    return comps, pubs


def _hop_cost(n: int) -> dict:
    """CPU microseconds per message hop in one process on the EventsExecutor: a 2-joint
    JointState published and taken by one subscriber (deserialized), and by a raw one (bytes),
    one message at a time; process CPU (every thread) / messages."""
    import rclpy
    from sensor_msgs.msg import JointState

    from ..nodes.runtime import LOCKSTEP_DEPTH, make_executor

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    out = {}
    try:
        node = rclpy.create_node("_hop_bench", context=ctx)
        ex = make_executor("events", context=ctx)
        ex.add_node(node)
        msg = JointState()
        msg.name = ["joint1", "joint3"]
        msg.position = [0.1, 0.2]
        for raw in (False, True):
            out["hop_raw_us" if raw else "hop_us"] = _one_hop(node, ex, msg, n, raw)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return out


def _one_hop(node, ex, msg, n: int, raw: bool) -> float:
    """Publish ``msg`` ``n`` times, each taken before the next (a warm round first); us per hop."""
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    got = []
    topic = f"/_hop_bench/{'raw' if raw else 'msg'}"
    pub = node.create_publisher(JointState, topic, 10)
    sub = node.create_subscription(JointState, topic, got.append, QoSProfile(depth=10), raw=raw)
    t_end = time.monotonic() + 10
    while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.01)
    for _phase in ("warm", "timed"):
        got.clear()
        c0 = time.process_time_ns()
        for i in range(n):
            msg.header.stamp.nanosec = i
            pub.publish(msg)
            while len(got) <= i:
                ex.spin_once(timeout_sec=0.1)
        c1 = time.process_time_ns()
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)
    return (c1 - c0) / 1e3 / n
