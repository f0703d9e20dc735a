"""The controller node against the core law on the same estimate and packet; engagement only when
both sides are ready; bad inbound packets rejected and counted; the outbound packet.

Launch-free: the node and a harness node share a private rclpy Context and one executor.
"""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from eaob_teleop.config import load_scenario
from eaob_teleop.control import RemoteSample, build_law
from eaob_teleop.estimation.base import Estimate
from eaob_teleop.network import Link
from eaob_teleop.nodes.controller import READY_QOS, ControllerNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg
from eaob_teleop_msgs.msg import TeleopPacket

from node_harness import NodeHarness

SCENARIO = "phantom_3dof_delayed"
N, M = 3, 10
RNG = np.random.default_rng(42)
THETA = np.array([1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3, 2.526e-3, 0.652e-3,
                  164.458e-3, 94.050e-3, 117.294e-3])


def core_estimate(k: int) -> Estimate:
    r = np.random.default_rng([7, k])
    return Estimate(q=r.uniform(-0.5, 0.5, N), qd=r.uniform(-1, 1, N), qdd=r.uniform(-5, 5, N),
                    te=r.uniform(-0.2, 0.2, N), tf=r.uniform(-0.01, 0.01, N),
                    theta=THETA * r.uniform(0.8, 1.2, M), vv=np.zeros(N), vc=np.zeros(N))


def reference_law(role: str, overrides=()):
    cfg = load_scenario(SCENARIO, overrides=list(overrides))
    link = Link.from_spec(cfg.data["channel"], cfg.seed, key="channel", base_dir=cfg.path.parent)
    return build_law(cfg.data["controller"], cfg.build_model(), role, delay_bounds=link.delay_bounds)


def _stamp(msg_stamp, ns: int) -> None:
    msg_stamp.sec, msg_stamp.nanosec = divmod(int(ns), 1_000_000_000)


class Harness(NodeHarness):
    settle_steps = 10

    def __init__(self, role="slave", **overrides):
        self.ns = f"/{role}"
        params = {"role": role, "scenario": SCENARIO, **overrides}
        super().__init__(lambda c: ControllerNode(
            context=c, namespace=self.ns,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
        self.est_pub = self.h.create_publisher(EstimateMsg, f"{self.ns}/estimate", 10)
        self.in_pub = self.h.create_publisher(TeleopPacket, f"{self.ns}/inbound", 10)
        self.ready_pub = self.h.create_publisher(Bool, f"{self.ns}/ready", READY_QOS)
        self.torques: list[JointState] = []
        self.out: list[TeleopPacket] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(JointState, f"{self.ns}/torque_cmd", self.torques.append, 10)
        self.h.create_subscription(TeleopPacket, f"{self.ns}/outbound", self.out.append, 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.spin_until(lambda: self.est_pub.get_subscription_count() > 0
                        and self.in_pub.get_subscription_count() > 0
                        and self.ready_pub.get_subscription_count() > 0)

    def ready(self, value=True):
        self.ready_pub.publish(Bool(data=value))
        self.spin_until(lambda: self.node._ready == value)

    def estimate(self, k: int, e: Estimate, **replace) -> JointState:
        msg = EstimateMsg()
        _stamp(msg.header.stamp, (k + 1) * 1_000_000)
        msg.role = self.ns.strip("/")
        msg.position, msg.velocity, msg.acceleration = e.q.tolist(), e.qd.tolist(), e.qdd.tolist()
        msg.external_torque, msg.friction_torque = e.te.tolist(), e.tf.tolist()
        msg.theta, msg.viscous, msg.coulomb = e.theta.tolist(), e.vv.tolist(), e.vc.tolist()
        msg.healthy = True
        for key, v in replace.items():
            setattr(msg, key, v)
        before = len(self.torques)
        self.est_pub.publish(msg)
        self.spin_until(lambda: len(self.torques) > before and len(self.out) > before)
        return self.torques[-1]

    def packet(self, seq: int, send_ns: int, data: dict, accepted=True, **replace) -> None:
        msg = TeleopPacket()
        _stamp(msg.header.stamp, send_ns)
        _stamp(msg.send_stamp, send_ns)
        msg.seq = seq
        msg.position, msg.velocity = list(data["q"]), list(data["qd"])
        msg.acceleration, msg.torque = list(data["qdd"]), list(data["torque"])
        for key, v in replace.items():
            setattr(msg, key, v)
        node = self.node
        before = node.pkt_gate.accepted, node.pkt_gate.rejected.total, node.pkt_seq_rejected
        self.in_pub.publish(msg)
        self.spin_until(lambda: (node.pkt_gate.accepted, node.pkt_gate.rejected.total,
                                 node.pkt_seq_rejected) != before)
        assert (node.pkt_gate.accepted > before[0]) == accepted


def remote_data(j: int) -> dict:
    r = np.random.default_rng([9, j])
    return {"q": r.uniform(-0.5, 0.5, N), "qd": r.uniform(-1, 1, N), "qdd": r.uniform(-5, 5, N),
            "torque": r.uniform(-0.2, 0.2, N)}


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


@pytest.mark.parametrize("role,variant", [("slave", "pd"), ("master", "printed"),
                                          ("master", "pd_reflection"), ("slave", "printed")])
def test_torque_equals_the_core_law_on_the_same_estimate_and_packet(role, variant):
    overrides = [f"controller.variant={variant}"]
    h = Harness(role=role, scenario_overrides=overrides)
    try:
        law = reference_law(role, overrides)
        h.ready(True)
        packets = {}
        for k in range(30):
            if k % 3 == 0:                     # a packet every third step, sent 40 steps earlier
                j = k + 100
                packets = {"seq": j, "send_ns": (k + 1) * 1_000_000 - 40_000_000, "data": remote_data(j)}
                h.packet(packets["seq"], packets["send_ns"], packets["data"])
            e = core_estimate(k)
            cmd = h.estimate(k, e)
            t = (k + 1) * 1e-3
            d = packets["data"]
            remote = RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], t - packets["send_ns"] / 1e9)
            ref = law.torque(e, remote, t)
            np.testing.assert_allclose(cmd.effort, ref, rtol=0, atol=1e-12)
            assert (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == divmod((k + 1) * 1_000_000, 10**9)
            # the outbound packet: seq counter, send stamp = estimate stamp, est q/qd/qdd/te
            out = h.out[-1]
            assert out.seq == k
            assert (out.send_stamp.sec, out.send_stamp.nanosec) == divmod((k + 1) * 1_000_000, 10**9)
            np.testing.assert_array_equal(out.position, e.q)
            np.testing.assert_array_equal(out.velocity, e.qd)
            np.testing.assert_array_equal(out.acceleration, e.qdd)
            np.testing.assert_array_equal(out.torque, e.te)
        assert h.node.engaged and h.node.counts["engaged_steps"] == 30
        # sanity: the remote data matter (the safe output differs)
        assert np.max(np.abs(np.asarray(cmd.effort) - law.safe_torque(e))) > 1e-6
    finally:
        h.close()


def test_safe_torque_until_both_sides_are_ready(harness):
    law = reference_law("slave")
    # no ready, no packet -> safe output
    e = core_estimate(0)
    np.testing.assert_allclose(harness.estimate(0, e).effort, law.safe_torque(e), rtol=0, atol=1e-12)
    # a remote packet but the device not ready -> still safe
    harness.packet(0, 0, remote_data(0))
    e = core_estimate(1)
    np.testing.assert_allclose(harness.estimate(1, e).effort, law.safe_torque(e), rtol=0, atol=1e-12)
    harness.settle()
    harness.spin_until(lambda: any(s.name == "/slave/controller" and "waiting for device ready" in s.message
                                   for d in harness.diag for s in d.status), timeout=15.0)
    # device ready AND a remote packet -> the law
    harness.ready(True)
    e = core_estimate(2)
    d = remote_data(0)
    ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], 3e-3), 3e-3)
    cmd = harness.estimate(2, e)
    np.testing.assert_allclose(cmd.effort, ref, rtol=0, atol=1e-12)
    assert np.max(np.abs(ref - law.safe_torque(e))) > 1e-6
    # the device drops ready (e-stop) -> safe again
    harness.ready(False)
    e = core_estimate(3)
    np.testing.assert_allclose(harness.estimate(3, e).effort, law.safe_torque(e), rtol=0, atol=1e-12)
    assert harness.node.counts["safe_steps"] == 3 and harness.node.counts["engaged_steps"] == 1


def test_ready_but_no_remote_packet_gives_safe_torque_and_says_so(harness):
    law = reference_law("slave")
    harness.ready(True)
    for k in range(3):
        e = core_estimate(k)
        np.testing.assert_allclose(harness.estimate(k, e).effort, law.safe_torque(e), rtol=0, atol=1e-12)
    harness.spin_until(lambda: any(s.name == "/slave/controller" and "waiting for a remote packet" in s.message
                                   for d in harness.diag for s in d.status), timeout=15.0)


def test_bad_packets_are_rejected_counted_and_never_used(harness):
    law = reference_law("slave")
    harness.ready(True)
    good = remote_data(1)
    harness.packet(10, 5_000_000, good)
    bad_nan = dict(good, q=np.array([0.1, math.nan, 0.0]))
    harness.packet(11, 6_000_000, bad_nan, accepted=False)                    # NaN
    harness.packet(12, 7_000_000, dict(good, torque=np.zeros(2)), accepted=False)  # wrong size
    harness.packet(9, 8_000_000, remote_data(2), accepted=False)              # older seq
    harness.packet(10, 8_000_000, remote_data(2), accepted=False)             # duplicate seq
    harness.packet(13, 4_000_000, remote_data(2), accepted=False)             # older send stamp
    harness.packet(14, 5_000_000, remote_data(2), accepted=False)             # same send stamp
    node = harness.node
    rej = node.pkt_gate.rejected
    assert (rej.non_finite, rej.size, node.pkt_seq_rejected, rej.out_of_order) == (1, 1, 2, 2)
    assert node.pkt_gate.accepted == 1
    # the torque still uses the one good packet
    e = core_estimate(20)
    t = 21e-3
    ref = law.torque(e, RemoteSample(good["q"], good["qd"], good["qdd"], good["torque"], t - 5e-3), t)
    np.testing.assert_allclose(harness.estimate(20, e).effort, ref, rtol=0, atol=1e-12)
    harness.spin_until(lambda: any(
        s.name == "/slave/controller" and {kv.key: kv.value for kv in s.values}.get("packets_rejected_seq") == "2"
        for d in harness.diag for s in d.status), timeout=15.0)
    values = {kv.key: kv.value for kv in harness.diag[-1].status[0].values}
    assert values["packets_rejected_non_finite"] == "1" and values["packets_rejected_size"] == "1"
    assert values["packets_accepted"] == "1" and values["engaged"] == "True"


def test_bad_estimate_gives_no_command(harness):
    e = core_estimate(0)
    harness.estimate(0, e)
    before = len(harness.torques)
    msg = EstimateMsg()
    _stamp(msg.header.stamp, 2_000_000)
    msg.position = [0.0, math.nan, 0.0]
    msg.velocity = msg.acceleration = msg.external_torque = [0.0] * 3
    msg.theta = THETA.tolist()
    harness.est_pub.publish(msg)
    harness.spin_until(lambda: harness.node.est_gate.rejected.non_finite == 1)
    harness.settle()
    assert len(harness.torques) == before


def test_max_packet_age_and_parameters():
    h = Harness(max_packet_age_s=0.05)
    try:
        law = reference_law("slave")
        h.ready(True)
        d = remote_data(3)
        h.packet(0, 0, d)
        e = core_estimate(0)
        ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], 1e-3), 1e-3)
        np.testing.assert_allclose(h.estimate(0, e).effort, ref, rtol=0, atol=1e-12)
        e = core_estimate(60)                  # 61 ms after the send stamp > 50 ms: safe output
        np.testing.assert_allclose(h.estimate(60, e).effort, law.safe_torque(e), rtol=0, atol=1e-12)
        assert h.node.counts["stale_steps"] == 1
        client = AsyncParameterClient(h.h, "/slave/controller")
        assert client.wait_for_services(timeout_sec=10.0)
        fut = client.set_parameters([Parameter("max_packet_age_s", value=-1.0)])
        h.spin_until(fut.done)
        assert not fut.result().results[0].successful
        fut = client.set_parameters([Parameter("max_packet_age_s", value=1.0)])
        h.spin_until(fut.done)
        assert fut.result().results[0].successful
        e = core_estimate(61)
        ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], 62e-3), 62e-3)
        np.testing.assert_allclose(h.estimate(61, e).effort, ref, rtol=0, atol=1e-12)
        described = client.describe_parameters(["max_packet_age_s", "scenario"])
        h.spin_until(described.done)
        age, scen = described.result().descriptors
        assert "older than" in age.description and scen.read_only
    finally:
        h.close()
