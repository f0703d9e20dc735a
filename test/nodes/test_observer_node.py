"""The observer node against the core IEAOB on the same data; live Q/R; rejection of bad input.

Launch-free: the node and a harness node share a private rclpy Context and one executor.
"""

import math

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
Y, TAU = observer_data(80)


def reference() -> IEAOB:
    model = make_model("phantom_omni_3dof")
    return IEAOB(model, theta=PARAMS["theta"], vv=PARAMS["vv"], vc=PARAMS["vc"], R=PARAMS["R"],
                 Q=PARAMS["Q"], P0=PARAMS["P0"])


class Harness(NodeHarness):
    spin_period = 0.05

    def __init__(self, base=None, **overrides):
        params = {**(PARAMS if base is None else base), **overrides}
        super().__init__(lambda c: ObserverNode(
            context=c, namespace="/slave",
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
        self.pub = self.h.create_publisher(JointState, "/slave/joint_states", 10)
        self.got: list[EstimateMsg] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(EstimateMsg, "/slave/estimate", self.got.append, 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.params = AsyncParameterClient(self.h, "/slave/observer")
        assert self.params.wait_for_services(timeout_sec=10.0)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0)

    def send(self, k, position=None, effort=None, stamp_ns=None, expect=True):
        msg = JointState()
        ns = (k + 1) * 1_000_000 if stamp_ns is None else stamp_ns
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
    msg = harness.send(10)
    _same(msg, ref, ref.step(Y[10], TAU[10], 1e-3))
    rej = harness.node.gate.rejected
    assert (rej.non_finite, rej.size, rej.out_of_order) == (1, 1, 1)
    harness.spin_until(lambda: any(s.name == "/slave/observer" for d in harness.diag for s in d.status),
                        timeout=15.0)
    values = {kv.key: kv.value for kv in harness.diag[-1].status[0].values}
    assert values["rejected_non_finite"] == "1" and values["steps"] == "10"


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
    from eaob_teleop.config import load_scenario
    from eaob_teleop.sim.bilateral import build_side_estimator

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


def test_a_failing_estimator_step_is_counted_and_the_node_survives(harness):
    for k in range(3):
        harness.send(k)
    real = harness.node.est.step

    def boom(*a, **kw):
        raise ValueError("math domain error")

    harness.node.est.step = boom
    harness.send(3, expect=False)                     # no estimate for that sample, no crash
    assert harness.node.estimator_errors == 1
    harness.node.est.step = real
    msg = harness.send(4)                             # the next sample restarts the filter
    np.testing.assert_allclose(msg.position, Y[4], rtol=0, atol=0)   # initialized from y
