"""The observer node recovers by itself from a non-finite or diverged estimate: it resets the
filter (counted, with the cause), publishes nothing for that sample and marks the next
``reconverge_samples`` estimates invalid (healthy = false), then healthy again."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eaob_teleop.nodes.observer import ObserverNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg

MS = 1_000_000
RECONVERGE = 20


class Rig:
    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = ObserverNode(context=self.ctx, namespace="/slave", parameter_overrides=[
            Parameter("role", value="slave"), Parameter("scenario", value="thesis_5_4_3"),
            Parameter("reconverge_samples", value=RECONVERGE), Parameter("use_sim_time", value=True)])
        self.h = rclpy.create_node("rig", context=self.ctx)
        self.clock = self.h.create_publisher(Clock, "/clock", 10)
        self.js = self.h.create_publisher(JointState, "/slave/joint_states", 10)
        self.out: list[EstimateMsg] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(EstimateMsg, "/slave/estimate", self.out.append, 100)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.h)
        self.spin_until(lambda: self.js.get_subscription_count() > 0
                        and self.node.pub.get_subscription_count() > 0)

    def spin_until(self, cond, timeout=10.0):
        t_end = time.monotonic() + timeout
        while not cond():
            self.ex.spin_once(timeout_sec=0.01)
            assert time.monotonic() < t_end, "timed out"

    def sample(self, k: int) -> None:
        ns = k * MS
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock.publish(c)
        self.spin_until(lambda: self.node.get_clock().now().nanoseconds == ns)
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        m.position = [0.0, 0.0]
        m.effort = [0.0, 0.0]
        accepted = self.node.gate.accepted
        self.js.publish(m)
        self.spin_until(lambda: self.node.gate.accepted > accepted)
        for _ in range(3):
            self.ex.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.h.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


@pytest.mark.parametrize("fault", ["nan", "diverged", "raises"])
def test_a_bad_estimate_resets_the_filter_and_marks_estimates_invalid_until_reconverged(rig, fault):
    real = rig.node.est.step
    bad_k = 10
    calls = {"k": 0}

    def step(y, tau, dt):
        e = real(y, tau, dt)
        calls["k"] += 1
        if calls["k"] == bad_k + 1:
            if fault == "raises":
                raise ValueError("math domain error")
            q = np.array([np.nan, 0.0]) if fault == "nan" else np.array([50.0, 0.0])
            return dataclasses.replace(e, q=q)
        return e

    rig.node.est.step = step
    resets = []
    real_reset = rig.node.est.reset

    def reset():
        resets.append(calls["k"])
        real_reset()

    rig.node.est.reset = reset
    for k in range(bad_k + RECONVERGE + 10):
        rig.sample(k)
    healthy = [m.healthy for m in rig.out]
    stamps = [m.header.stamp.nanosec // MS for m in rig.out]
    assert bad_k not in stamps                           # nothing published for the bad sample
    i = stamps.index(bad_k + 1)
    assert all(healthy[:i])                              # healthy before
    assert not any(healthy[i:i + RECONVERGE])            # invalid while re-converging
    assert all(healthy[i + RECONVERGE:])                 # valid again
    cause = {"nan": "non_finite", "diverged": "diverged", "raises": "step_failed"}[fault]
    assert rig.node.resets == {cause: 1} and rig.node.last_reset_cause.startswith(cause)
    if fault == "nan":                                   # the index and the value, not the array
        assert rig.node.last_reset_cause == "non_finite: q[0] = nan"
    elif fault == "diverged":
        assert rig.node.last_reset_cause.startswith("diverged: q[0] = 50 rad outside")
    assert rig.node.estimates_valid
    # the filter was reset at the start (first sample) and right after the bad step
    assert resets[0] == 0 and bad_k + 1 in resets


def test_diagnostics_say_invalid_and_why(rig):
    real = rig.node.est.step
    state = {"n": 0}

    def step(y, tau, dt):
        e = real(y, tau, dt)
        state["n"] += 1
        return dataclasses.replace(e, qd=np.array([1e3, 0.0])) if state["n"] == 3 else e

    rig.node.est.step = step
    for k in range(6):
        rig.sample(k)
    rig.diag.clear()
    rig.node._publish_diagnostics()
    rig.spin_until(lambda: any(s.name == "/slave/observer" for d in rig.diag for s in d.status))
    st = next(s for d in rig.diag for s in d.status if s.name == "/slave/observer")
    values = {v.key: v.value for v in st.values}
    assert st.level == b"\x02" and "estimates invalid until re-converged" in st.message
    assert "qd[0]" in st.message and values["resets_diverged"] == "1"
    assert values["estimates_valid"] == "False"
