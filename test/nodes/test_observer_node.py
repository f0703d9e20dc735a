"""The observer node against the core IEAOB on the same data; live Q/R within their stated
ranges; rejection of bad input (sizes, non-finite, physical bounds, stamps against the node
clock); the automatic reset of a failing, non-finite, unhealthy or diverged estimator and the
healthy = false estimates until it re-converged.

Launch-free: the node and a harness node share a private rclpy Context and one executor. The node
runs on sim time; the harness sets its clock to each sample's stamp before publishing it.
"""

import dataclasses
import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from eaob_teleop.bench import observer_data
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.models import make_model
from eaob_teleop.models.phantom_omni_3dof import FRICTION_TABLE_5_1, THETA_TABLE_5_1
from eaob_teleop.nodes.observer import ObserverNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg

from node_harness import NodeHarness

THETA0 = np.asarray(THETA_TABLE_5_1, dtype=float)
PARAMS = {
    "model": "phantom_omni_3dof",
    "role": "slave",
    "theta": THETA0.tolist(),
    "vv": list(FRICTION_TABLE_5_1["vv"]),
    "vc": list(FRICTION_TABLE_5_1["vc"]),
    "R": [1e-4] * 3,
    "Q": [1e-7] * 3 + [1e-4] * 3 + [1e-7] * 10 + [1e-8] * 6 + [5e-7] * 3,
    "P0": np.r_[[1e-4] * 6, (0.25 * THETA0) ** 2, [4e-6] * 6, [1e-4] * 3].tolist(),
}
Y, TAU = observer_data(240)


def reference() -> IEAOB:
    model = make_model("phantom_omni_3dof")
    return IEAOB(model, theta=PARAMS["theta"], vv=PARAMS["vv"], vc=PARAMS["vc"], R=PARAMS["R"],
                 Q=PARAMS["Q"], P0=PARAMS["P0"])


class Harness(NodeHarness):
    spin_period = 0.05

    def __init__(self, base=None, **overrides):
        params = {**(PARAMS if base is None else base), "use_sim_time": True, **overrides}
        super().__init__(lambda c: ObserverNode(
            context=c, namespace="/slave",
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]), sim_time=True)
        self.pub = self.h.create_publisher(JointState, "/slave/joint_states", 10)
        self.got: list[EstimateMsg] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(EstimateMsg, "/slave/estimate", self.got.append, 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.params = AsyncParameterClient(self.h, "/slave/observer")
        assert self.params.wait_for_services(timeout_sec=10.0)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0)

    def send(self, k, position=None, effort=None, stamp_ns=None, expect=True):
        """Sample k (stamp (k + 1) ms, the node clock set to it first; with ``stamp_ns`` the
        clock stays where it is)."""
        msg = JointState()
        ns = (k + 1) * 1_000_000 if stamp_ns is None else stamp_ns
        if stamp_ns is None:
            self.clock(ns)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.position = list(Y[k]) if position is None else position
        msg.effort = list(TAU[k]) if effort is None else effort
        before = len(self.got)
        self.pub.publish(msg)
        if expect:
            self.spin_until(lambda: len(self.got) > before)
        else:  # give the node time to (not) answer
            for _ in range(10):
                self.ex.spin_once(timeout_sec=0.01)
            assert len(self.got) == before
        return self.got[-1] if self.got else None

    def diagnostics(self, at_ns=1_000_000_000):
        """Move the node clock to ``at_ns`` (the 1 Hz diagnostics timer runs on it) and return
        the observer's next status values."""
        self.diag.clear()
        self.clock(at_ns)
        self.spin_until(lambda: any(s.name == "/slave/observer" for d in self.diag for s in d.status),
                        timeout=5.0)
        status = next(s for d in self.diag for s in d.status if s.name == "/slave/observer")
        return {kv.key: kv.value for kv in status.values}

    def set(self, name, value):
        fut = self.params.set_parameters([Parameter(name, value=value)])
        self.spin_until(fut.done)
        return fut.result().results[0]


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def _same(msg: EstimateMsg, ref: IEAOB, e):
    np.testing.assert_allclose(msg.external_torque, e.te, rtol=0, atol=1e-15)
    np.testing.assert_allclose(msg.position, e.q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(msg.theta, e.theta, rtol=0, atol=1e-15)
    assert msg.nis == pytest.approx(e.nis, rel=1e-12, abs=1e-15)


def test_node_equals_core_on_the_same_samples(harness):
    ref = reference()
    for k in range(40):
        msg = harness.send(k)
        e = ref.step(Y[k], TAU[k], 1e-3)
        _same(msg, ref, e)
    assert msg.role == "slave" and msg.estimator == "ieaob1" and msg.healthy
    assert len(msg.covariance_diagonal) == 25


def test_live_q_takes_effect_on_the_next_step_and_bad_q_is_rejected(harness):
    ref, ref_changed = reference(), reference()
    for k in range(20):
        harness.send(k)
        ref.step(Y[k], TAU[k], 1e-3)
        ref_changed.step(Y[k], TAU[k], 1e-3)
    # invalid: wrong length, negative entry, NaN -> rejected with a reason, nothing changes
    for bad, why in ((PARAMS["Q"][:-1], "expected 25"), ([-1.0] + PARAMS["Q"][1:], "negative"),
                     ([math.nan] + PARAMS["Q"][1:], "non-finite")):
        result = harness.set("Q", bad)
        assert not result.successful and why in result.reason
    # outside the stated ranges (Q, P0 in [0, 1e8], R in [1e-14, 1e2], x0 in [-1e6, 1e6])
    nx = harness.node.est.nx
    for name, bad in (("Q", [1e300] * nx), ("Q", PARAMS["Q"][:-1] + [1.1e8]), ("R", [1e-300] * 3),
                      ("R", [1e3] * 3), ("P0", [1e9] * nx), ("x0", [2e6] + [0.0] * (nx - 1))):
        result = harness.set(name, bad)
        assert not result.successful and "outside the stated range" in result.reason, (name, bad)
    np.testing.assert_array_equal(np.diag(harness.node.est.Q), PARAMS["Q"])
    np.testing.assert_array_equal(np.diag(harness.node.est.R), PARAMS["R"])
    assert not harness.set("use_sim_time", False).successful     # the clock source is fixed
    msg = harness.send(20)
    _same(msg, ref, ref.step(Y[20], TAU[20], 1e-3))          # unchanged
    ref_changed.step(Y[20], TAU[20], 1e-3)
    new_q = list(PARAMS["Q"])
    new_q[-3:] = [1000.0] * 3
    assert harness.set("Q", new_q).successful
    ref_changed.set_noise(Q=new_q)
    for k in range(21, 40):
        msg = harness.send(k)
        e_changed = ref_changed.step(Y[k], TAU[k], 1e-3)
        e_old = ref.step(Y[k], TAU[k], 1e-3)
        _same(msg, ref_changed, e_changed)                    # from the very next step
    assert np.max(np.abs(np.array(msg.external_torque) - e_old.te)) > 1e-6


def test_bad_samples_are_rejected_counted_and_do_not_reach_the_filter(harness):
    ref = reference()
    for k in range(10):
        harness.send(k)
        ref.step(Y[k], TAU[k], 1e-3)
    harness.send(10, position=[0.1, math.nan, 0.0], expect=False)
    harness.send(10, position=[0.1, 0.2], expect=False)
    harness.send(10, stamp_ns=5 * 1_000_000, expect=False)     # older than the last accepted
    # physical bounds: position beyond the joint range + 1 rad, |effort| > 20 N m
    lo, hi = harness.node.model.joint_limits()
    harness.send(10, position=[0.0, float(hi[1]) + 1.01, 0.0], expect=False)
    harness.send(10, effort=[0.0, 0.0, -20.5], expect=False)
    # stamps against the node clock: far ahead (+1e6 s), beyond the 5 ms tolerance, older than
    # max_sample_age_s (1 s); none of them is remembered
    harness.send(10, stamp_ns=10**6 * 10**9, expect=False)
    harness.send(10, stamp_ns=11 * 1_000_000 + 5 * 1_000_000 + 1, expect=False)
    msg = harness.send(10)
    _same(msg, ref, ref.step(Y[10], TAU[10], 1e-3))
    rej = harness.node.gate.rejected
    assert (rej.non_finite, rej.size, rej.out_of_order, rej.bound, rej.future) == (1, 1, 1, 2, 2)
    msg = harness.send(11)                                       # the next genuine one
    _same(msg, ref, ref.step(Y[11], TAU[11], 1e-3))
    harness.clock(1_012 * 1_000_000 + 1)
    harness.send(12, stamp_ns=12 * 1_000_000, expect=False)      # 1 s + 1 ns old
    assert rej.stale == 1
    values = harness.diagnostics(2_000_000_000)
    assert values["rejected_non_finite"] == "1" and values["steps"] == "11"
    assert values["accepted"] == "12"
    assert values["rejected_bound"] == "2" and values["rejected_future"] == "2"
    assert values["rejected_stale"] == "1" and values["last_rejection"].startswith("stale")
    assert values["resets_total"] == "0" and values["callback_errors"] == "0"


def test_x0_waits_for_reset_and_parameters_are_described(harness):
    ref = reference()
    for k in range(5):
        harness.send(k)
        ref.step(Y[k], TAU[k], 1e-3)
    x0 = list(ref.x0)
    x0[-1] = 0.25                                                # T_e3 starts at 0.25 N m
    assert harness.set("x0", x0).successful
    _same(harness.send(5), ref, ref.step(Y[5], TAU[5], 1e-3))    # not yet
    fut = harness.h.create_client(Trigger, "/slave/observer/reset").call_async(Trigger.Request())
    harness.spin_until(fut.done)
    assert fut.result().success
    msg = harness.send(6)                                        # first sample after reset
    assert msg.external_torque[2] == pytest.approx(0.25)
    described = harness.params.describe_parameters(["Q", "model"])
    harness.spin_until(described.done)
    q_desc, model_desc = described.result().descriptors
    assert "process noise" in q_desc.description and model_desc.read_only
    result = harness.set("model", "planar_2dof")
    assert not result.successful


def test_params_file_loads(tmp_path):
    """The shipped parameter file configures the node as --params-file does for `ros2 run`."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "config" / "nodes" / "observer_slave.yaml"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(path)])
    try:
        node = ObserverNode(context=ctx, namespace="/slave")
        assert node.get_parameter("role").value == "slave"
        assert node.est.nx == 25
        np.testing.assert_allclose(np.diag(node.est.Q), PARAMS["Q"])
        np.testing.assert_allclose(node.est.theta_fixed, PARAMS["theta"])
        node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_scenario_builds_the_runners_estimator():
    """``scenario`` + ``role``: the estimator is the scenario's estimators.<role> entry, built by
    the offline runner's own helper; an explicit Q with the scenario overrides it."""
    from eaob_teleop.scenario import load_scenario
    from eaob_teleop.scenario.assemble import build_side_estimator

    cfg = load_scenario("thesis_5_4_3", overrides=["duration_s=0.1"])
    rng = np.random.default_rng(7)
    y = 0.01 * rng.standard_normal((30, 2))
    tau = 0.01 * rng.standard_normal((30, 2))
    for role in ("master", "slave"):
        ref, kind, _ = build_side_estimator(cfg, role)
        h = Harness(base={}, scenario="thesis_5_4_3", scenario_overrides=["duration_s=0.1"], role=role)
        try:
            assert h.node.model.name == "phantom_omni_2dof" and h.node.est.nx == 18 and kind == "ieaob"
            np.testing.assert_array_equal(np.diag(h.node.est.Q), np.diag(ref.Q))
            np.testing.assert_array_equal(h.node.get_parameter("x0").value, ref.x0)
            for k in range(30):
                msg = h.send(k, position=y[k].tolist(), effort=tau[k].tolist())
                e = ref.step(y[k], tau[k], 1e-3)
                np.testing.assert_array_equal(msg.external_torque, e.te)
                np.testing.assert_array_equal(msg.theta, e.theta)
                np.testing.assert_array_equal(msg.covariance_diagonal, e.p_diag)
            assert msg.role == role and msg.estimator == ref.name
        finally:
            h.close()
    q = list(np.diag(ref.Q))
    q[-1] = 7.0
    h = Harness(base={}, scenario="thesis_5_4_3", role="slave", Q=q)
    try:
        assert np.diag(h.node.est.Q)[-1] == 7.0
    finally:
        h.close()
    with pytest.raises(ValueError, match="master or slave"):
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            ObserverNode(context=ctx, parameter_overrides=[Parameter("scenario", value="thesis_5_4_3")])
        finally:
            ctx.try_shutdown()


@pytest.mark.parametrize("name", ["Q", "R", "P0", "x0"])
def test_tunables_outside_the_stated_ranges_are_refused_at_start(name):
    x0 = list(reference().x0)
    x0[0] = 2e6
    bad = {"Q": [1e300] * 25, "R": [1e-300] * 3, "P0": [1e9] * 25, "x0": x0}[name]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(ValueError, match="outside the stated range"):
            node = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=[
                Parameter(k, value=v) for k, v in {**PARAMS, name: bad}.items()])
            node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_a_failing_estimator_step_is_counted_and_the_node_survives(harness):
    for k in range(3):
        harness.send(k)
    real = harness.node.est.step

    def boom(*a, **kw):
        raise ValueError("math domain error")

    harness.node.est.step = boom
    harness.send(3, expect=False)                     # no estimate for that sample, no crash
    assert harness.node.estimator_errors == 1
    assert harness.node.resets == {"step_failed": 1}
    assert harness.node.last_reset_cause.startswith("step_failed: ValueError")
    harness.node.est.step = real
    msg = harness.send(4)                             # the next sample restarts the filter
    np.testing.assert_allclose(msg.position, Y[4], rtol=0, atol=0)   # initialized from y
    assert not msg.healthy and not harness.node.estimates_valid       # not re-converged yet


@pytest.mark.parametrize("cause,corrupt", [
    ("non_finite", lambda e: dataclasses.replace(e, te=np.array([0.0, math.nan, 0.0]))),
    ("unhealthy", lambda e: dataclasses.replace(e, healthy=False)),
    ("diverged", lambda e: dataclasses.replace(e, qd=np.array([0.0, 0.0, 60.0]))),
    ("diverged", lambda e: dataclasses.replace(e, q=np.array([0.0, 3.0, 0.0]))),
])
def test_a_bad_estimate_resets_the_estimator_by_itself(harness, cause, corrupt):
    """A non-finite, unhealthy or diverged estimate (position beyond the joint range + margin,
    |qd| > max_velocity): nothing published for that sample, the estimator restarts from x0/P0
    by itself (counted by cause), and the next estimates say healthy = false until re-converged."""
    for k in range(3):
        assert harness.send(k).healthy
    real = harness.node.est.step
    harness.node.est.step = lambda *a, **kw: corrupt(real(*a, **kw))
    harness.send(3, expect=False)                     # nothing for the failing sample
    harness.node.est.step = real
    assert harness.node.resets == {cause: 1} and harness.node.last_reset_cause.startswith(cause)
    assert not harness.node.estimates_valid
    msg = harness.send(4)                             # restarted: initialized from y
    np.testing.assert_allclose(msg.position, Y[4], rtol=0, atol=0)
    assert not msg.healthy
    values = harness.diagnostics()
    assert values[f"resets_{cause}"] == "1" and values["resets_total"] == "1"
    assert values["estimates_valid"] == "False" and values["last_reset_cause"].startswith(cause)


def test_reconverge_samples_estimates_after_a_reset_say_unhealthy(harness):
    """Exactly reconverge_samples (100) estimates after an automatic reset say healthy = false."""
    for k in range(3):
        harness.send(k)
    real = harness.node.est.step
    harness.node.est.step = lambda *a, **kw: dataclasses.replace(real(*a, **kw), healthy=False)
    harness.send(3, expect=False)
    harness.node.est.step = real
    n = harness.node.reconverge_samples
    assert n == 100
    flags = [harness.send(k).healthy for k in range(4, 4 + n + 1)]
    assert flags.count(False) == n and flags[-1]      # exactly reconverge_samples, then healthy
    assert flags == [False] * n + [True]


class RealtimeHarness(NodeHarness):
    """The observer on the wall clock (realtime: no use_sim_time)."""

    spin_period = 0.05

    def __init__(self):
        params = dict(PARAMS)
        super().__init__(lambda c: ObserverNode(
            context=c, namespace="/slave",
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
        self.pub = self.h.create_publisher(JointState, "/slave/joint_states", 10)
        self.got: list[EstimateMsg] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(EstimateMsg, "/slave/estimate", self.got.append, 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0)

    def publish(self, k, stamp_ns):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.position, msg.effort = list(Y[k]), list(TAU[k])
        self.pub.publish(msg)


def test_realtime_latest_wins_skipped_samples_counted_and_stepped_with_their_true_length():
    """In realtime the joint_states input keeps only the newest sample (depth 1): a burst of
    samples that arrived while the observer was busy is one step over the whole interval, and
    the samples it skipped are counted on /diagnostics."""
    h = RealtimeHarness()
    try:
        sub = next(s for s in h.node.subscriptions if s.topic_name == "/slave/joint_states")
        assert sub.qos_profile.depth == 1 and h.node.input_depth == 1
        t0 = h.now_ns() - 200_000_000                 # in the past, well within the sample age
        h.publish(0, t0)
        h.spin_until(lambda: len(h.got) == 1)
        for k in range(1, 6):                         # five samples while the node does not spin
            h.publish(k, t0 + k * 1_000_000)
        time.sleep(0.3)                               # all delivered into the depth-1 history
        h.spin_until(lambda: len(h.got) >= 2)
        h.settle(20)
        assert len(h.got) == 2                        # one step for the burst: the newest sample
        last = h.got[-1]
        assert last.header.stamp.nanosec == (t0 + 5_000_000) % 1_000_000_000
        ref = reference()
        ref.step(Y[0], TAU[0], 0.0)
        e = ref.step(Y[5], TAU[5], 5e-3)              # the skipped interval with its true length
        _same(last, ref, e)
        h.spin_until(lambda: any(s.name == "/slave/observer" for d in h.diag for s in d.status), 5.0)
        status = next(s for d in h.diag for s in d.status if s.name == "/slave/observer")
        values = {kv.key: kv.value for kv in status.values}
        assert values["skipped_samples"] == "4" and values["input_depth"] == "1"
    finally:
        h.close()


def test_lockstep_keeps_every_sample(harness):
    sub = next(s for s in harness.node.subscriptions if s.topic_name == "/slave/joint_states")
    assert sub.qos_profile.depth == 10 and harness.node.input_depth == 10


def test_malformed_joint_states_are_counted_rejections(harness):
    """Bytes on joint_states that are no JointState (truncated, big-endian, garbage): counted on
    /diagnostics (rejected_malformed, last_malformed), no estimate, no callback error, the filter
    untouched; the genuine samples after them step as before."""
    from rclpy.serialization import serialize_message

    harness.send(0)
    msg = JointState()
    msg.position, msg.effort = list(Y[1]), list(TAU[1])
    good = serialize_message(msg)
    garbage = [b"", good[:30], b"\x00\x00" + good[2:], bytes(range(200)),
               b"\x00\x01\x00\x00" + b"\xff" * 40]
    raw = harness.h.create_publisher(JointState, "/slave/joint_states", 10)
    harness.spin_until(lambda: raw.get_subscription_count() > 0)
    for data in garbage:
        raw.publish(data)
    harness.spin_until(lambda: harness.node.skips.malformed == len(garbage))
    harness.settle(10)
    assert len(harness.got) == 1 and harness.node.gate.accepted == 1
    assert harness.node.__dict__.get("callback_errors", {}) == {}
    harness.send(1)
    ref = reference()
    ref.step(Y[0], TAU[0], 0.0)
    _same(harness.got[-1], ref, ref.step(Y[1], TAU[1], 1e-3))
    values = harness.diagnostics()
    assert values["rejected_malformed"] == str(len(garbage))
    assert values["last_malformed"].startswith("joint_states: ") and values["callback_errors"] == "0"
