"""The controller node against the core law on the same estimate and packet; engagement only when
both sides are ready (ramped in when the coupling is far from the safe torque); bad inbound
packets rejected and counted (PacketGate: sizes, bounds, stamps against the node clock, the
session epoch in ``seq``); bad estimates give no command, unhealthy ones the safe torque; the
outbound packet, withheld once the device dropped ready.

Launch-free: the node and a harness node share a private rclpy Context and one executor. The
node runs on sim time (started at 0, so its session epoch is 0 and its seqs are 0, 1, 2, ...);
the harness sets its clock to each estimate's stamp before publishing it. The reference law is
called for every estimate the node answers, in the same order and with the same remote sample
(None while the node's device is not ready), so its engagement state is the node's.
"""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from eaob_teleop.scenario import load_scenario
from eaob_teleop.control import RemoteSample, build_law
from eaob_teleop.estimation.base import Estimate
from eaob_teleop.network import Link
from eaob_teleop.nodes.controller import READY_QOS, ControllerNode
from eaob_teleop.safety import MAX_EPOCH, make_seq
from eaob_teleop_msgs.msg import Estimate as EstimateMsg
from eaob_teleop_msgs.msg import TeleopPacket

from node_harness import NodeHarness

SCENARIO = "phantom_3dof_delayed"
N, M = 3, 10
MS = 1_000_000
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


def _remote(d: dict, age_s: float) -> RemoteSample:
    return RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], age_s)


class Harness(NodeHarness):
    settle_steps = 10

    def __init__(self, role="slave", **overrides):
        self.ns = f"/{role}"
        params = {"role": role, "scenario": SCENARIO, "use_sim_time": True, **overrides}
        super().__init__(lambda c: ControllerNode(
            context=c, namespace=self.ns,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]), sim_time=True)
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

    def estimate_msg(self, k: int, e: Estimate, stamp_ns=None, **replace) -> EstimateMsg:
        msg = EstimateMsg()
        _stamp(msg.header.stamp, (k + 1) * MS if stamp_ns is None else stamp_ns)
        msg.role = self.ns.strip("/")
        msg.position, msg.velocity, msg.acceleration = e.q.tolist(), e.qd.tolist(), e.qdd.tolist()
        msg.external_torque, msg.friction_torque = e.te.tolist(), e.tf.tolist()
        msg.theta, msg.viscous, msg.coulomb = e.theta.tolist(), e.vv.tolist(), e.vc.tolist()
        msg.healthy = True
        for key, v in replace.items():
            setattr(msg, key, v)
        return msg

    def estimate(self, k: int, e: Estimate, packet=True, stamp_ns=None, **replace) -> JointState:
        """Estimate k (stamp (k + 1) ms unless ``stamp_ns``, the node clock set to it first);
        waits for its torque and (``packet``) its outbound packet, or checks that no packet went
        out."""
        ns = (k + 1) * MS if stamp_ns is None else stamp_ns
        self.clock(ns)
        msg = self.estimate_msg(k, e, stamp_ns=ns, **replace)
        before, before_out = len(self.torques), len(self.out)
        self.est_pub.publish(msg)
        if packet:
            self.spin_until(lambda: len(self.torques) > before and len(self.out) > before_out)
        else:
            self.spin_until(lambda: len(self.torques) > before)
            self.settle()
            assert len(self.out) == before_out, "a withheld packet went out"
        return self.torques[-1]

    def rejected_estimate(self, msg: EstimateMsg, kind: str) -> None:
        """Publish ``msg``; it is rejected as ``kind`` (counted) and gives no command."""
        rej = self.node.est_gate.rejected
        before, n = len(self.torques), getattr(rej, kind)
        self.est_pub.publish(msg)
        self.spin_until(lambda: getattr(rej, kind) == n + 1)
        self.settle()
        assert len(self.torques) == before and len(self.out) == before

    def packet(self, seq: int, send_ns: int, data: dict, accepted=True, **replace) -> None:
        msg = TeleopPacket()
        _stamp(msg.header.stamp, send_ns)
        _stamp(msg.send_stamp, send_ns)
        msg.seq = seq
        msg.position, msg.velocity = list(data["q"]), list(data["qd"])
        msg.acceleration, msg.torque = list(data["qdd"]), list(data["torque"])
        for key, v in replace.items():
            setattr(msg, key, v)
        gate = self.node.pkt_gate
        before = gate.accepted, gate.rejected_total
        self.in_pub.publish(msg)
        self.spin_until(lambda: (gate.accepted, gate.rejected_total) != before)
        assert (gate.accepted > before[0]) == accepted

    def diagnostics(self, at_ns=1_000 * MS):
        """Move the node clock to ``at_ns`` (the 1 Hz diagnostics timer runs on it) and return
        the controller's next status."""
        self.diag.clear()
        self.clock(at_ns)
        name = f"{self.ns}/controller"
        self.spin_until(lambda: any(s.name == name for d in self.diag for s in d.status), timeout=5.0)
        return next(s for d in self.diag for s in d.status if s.name == name)


def _values(status):
    return {kv.key: kv.value for kv in status.values}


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
        # estimate k at k ms from sim time 0 (as in lockstep): the session epoch is 0, so the
        # outbound seqs are the offline runner's plain counters 0, 1, 2, ...
        for k in range(30):
            h.clock(k * MS)
            if k % 3 == 0:                     # a packet every third step, sent 40 steps earlier
                j = k + 100
                packets = {"seq": j, "send_ns": k * 1_000_000 - 40_000_000, "data": remote_data(j)}
                h.packet(packets["seq"], packets["send_ns"], packets["data"])
            e = core_estimate(k)
            cmd = h.estimate(k, e, stamp_ns=k * MS)
            t = k * 1e-3
            d = packets["data"]
            remote = RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], t - packets["send_ns"] / 1e9)
            ref = law.torque(e, remote, t)
            np.testing.assert_allclose(cmd.effort, ref, rtol=0, atol=1e-12)
            assert (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == divmod(k * 1_000_000, 10**9)
            # the outbound packet: seq counter (session epoch 0), send stamp = estimate stamp,
            # est q/qd/qdd/te
            out = h.out[-1]
            assert out.seq == k == make_seq(0, k)
            assert (out.send_stamp.sec, out.send_stamp.nanosec) == divmod(k * 1_000_000, 10**9)
            np.testing.assert_array_equal(out.position, e.q)
            np.testing.assert_array_equal(out.velocity, e.qd)
            np.testing.assert_array_equal(out.acceleration, e.qdd)
            np.testing.assert_array_equal(out.torque, e.te)
        assert h.node.engaged and h.node.counts["engaged_steps"] == 30
        # engaged on the law's very first call: coupled at once, no ramp
        assert h.node.law.blend == 1.0 and h.node.law.ramped_engagements == 0
        # sanity: the remote data matter (the safe output differs)
        assert np.max(np.abs(np.asarray(cmd.effort) - law.safe_torque(e))) > 1e-6
    finally:
        h.close()


def test_output_torque_limit_saturates_the_law_and_counts():
    """output_torque_limit: the law's torque (above 1 N m on this estimate and packet) reaches
    the device saturated per joint, counted; the law's own value is unchanged below the limit."""
    h = Harness(role="slave", output_torque_limit=0.5)
    try:
        law = reference_law("slave")
        h.ready(True)
        saturated = 0
        for k in range(20):
            h.clock(k * MS)
            if k == 0:
                h.packet(100, -40_000_000, remote_data(100))
            e = core_estimate(k)
            cmd = h.estimate(k, e, stamp_ns=k * MS)
            d = remote_data(100)
            ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"],
                                             k * 1e-3 + 0.04), k * 1e-3)
            np.testing.assert_allclose(cmd.effort, np.clip(ref, -0.5, 0.5), rtol=0, atol=1e-12)
            saturated += bool(np.any(np.abs(ref) > 0.5))
        assert saturated > 0 and h.node.counts["torques_saturated"] == saturated
    finally:
        h.close()


def test_safe_torque_until_both_sides_are_ready(harness):
    law = reference_law("slave")
    K0 = 997                                   # stamps 998 ms, 999 ms: the diagnostics at 1 s
    # no ready, no packet -> safe output
    e = core_estimate(0)
    ref = law.torque(e, None, (K0 + 1) * 1e-3)
    np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
    np.testing.assert_allclose(harness.estimate(K0, e).effort, ref, rtol=0, atol=1e-12)
    # a remote packet but the device not ready -> still safe
    harness.packet(0, (K0 + 1) * MS, remote_data(0))
    e = core_estimate(1)
    ref = law.torque(e, None, (K0 + 2) * 1e-3)
    np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
    np.testing.assert_allclose(harness.estimate(K0 + 1, e).effort, ref, rtol=0, atol=1e-12)
    status = harness.diagnostics(1_000 * MS)
    assert "waiting for device ready" in status.message
    # device ready AND a remote packet -> the law; the coupling is far from the safe torque
    # (> engage_max_step), so it ramps in over engage_ramp_s from the safe torque
    harness.ready(True)
    d = remote_data(0)
    for i, k in enumerate((K0 + 2, K0 + 3)):
        t = (k + 1) * 1e-3
        e = core_estimate(2 + i)
        ref = law.torque(e, _remote(d, t - (K0 + 1) * 1e-3), t)
        cmd = harness.estimate(k, e)
        np.testing.assert_allclose(cmd.effort, ref, rtol=0, atol=1e-12)
        assert harness.node.engaged and harness.node.law.blend == pytest.approx(law.blend, abs=1e-12)
    assert law.ramped_engagements == harness.node.law.ramped_engagements == 1
    assert harness.node.law.blend == pytest.approx(1e-3 / harness.node.law.engage_ramp_s, abs=1e-12)
    assert np.max(np.abs(ref - law.safe_torque(e))) > 1e-6          # the remote data matter
    # the device drops ready (e-stop) -> safe again, and this side's packets are withheld
    harness.ready(False)
    e = core_estimate(4)
    ref = law.torque(e, None, (K0 + 5) * 1e-3)
    np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
    np.testing.assert_allclose(harness.estimate(K0 + 4, e, packet=False).effort, ref, rtol=0, atol=1e-12)
    c = harness.node.counts
    assert c["safe_steps"] == 3 and c["engaged_steps"] == 2
    assert c["packets_withheld"] == 1 and c["packets_sent"] == 4 and not harness.node.engaged


def test_ready_but_no_remote_packet_gives_safe_torque_and_says_so(harness):
    law = reference_law("slave")
    harness.ready(True)
    for k in range(3):
        e = core_estimate(k)
        ref = law.torque(e, None, (k + 1) * 1e-3)
        np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
        np.testing.assert_allclose(harness.estimate(k, e).effort, ref, rtol=0, atol=1e-12)
    status = harness.diagnostics()
    assert "waiting for a remote packet" in status.message


def test_no_packet_for_the_link_timeout_is_a_lost_link(harness):
    """Without a max_age_s in the scenario the law's default link timeout (twice the upper delay
    bound, at least 0.25 s) applies: an older packet counts as none (safe torque, link lost)."""
    law = reference_law("slave")
    assert harness.node.law.max_age_s is None
    assert harness.node.law.link_timeout_s == law.link_timeout_s == pytest.approx(0.4)
    harness.ready(True)
    d = remote_data(5)
    harness.clock(1 * MS)
    harness.packet(0, 1 * MS, d)
    e = core_estimate(0)
    ref = law.torque(e, _remote(d, 1e-3), 2e-3)
    np.testing.assert_allclose(harness.estimate(1, e).effort, ref, rtol=0, atol=1e-12)
    assert harness.node.engaged
    e = core_estimate(1)                       # 0.5 s after the send stamp > 0.4 s: link lost
    ref = law.torque(e, _remote(d, 0.5), 0.501)
    np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
    np.testing.assert_allclose(harness.estimate(500, e).effort, ref, rtol=0, atol=1e-12)
    c = harness.node.counts
    assert c["stale_steps"] == 1 and c["link_lost_steps"] == 1 and not harness.node.engaged
    status = harness.diagnostics()
    assert "link lost" in status.message


def test_bad_packets_are_rejected_counted_and_never_used(harness):
    law = reference_law("slave")
    harness.ready(True)
    good = remote_data(1)
    harness.clock(5 * MS)
    harness.packet(10, 5_000_000, good)
    harness.clock(8 * MS)
    bad_nan = dict(good, q=np.array([0.1, math.nan, 0.0]))
    harness.packet(11, 6_000_000, bad_nan, accepted=False)                    # NaN
    harness.packet(12, 7_000_000, dict(good, torque=np.zeros(2)), accepted=False)  # wrong size
    harness.packet(13, 7_000_000, dict(good, qd=np.array([0.0, 100.0, 0.0])), accepted=False)  # |qd| > 50
    # acceptance is by send stamp: a replayed or duplicated packet (older / same stamp) is
    # rejected whatever its seq counter says
    harness.packet(9, 4_000_000, remote_data(2), accepted=False)              # replay: older seq and stamp
    harness.packet(10, 5_000_000, remote_data(2), accepted=False)             # duplicate seq and stamp
    harness.packet(13, 4_000_000, remote_data(2), accepted=False)             # older send stamp
    harness.packet(14, 5_000_000, remote_data(2), accepted=False)             # same send stamp
    harness.packet(100, 8_000_000, remote_data(2), accepted=False)            # counter jump 90 in 3 ms
    harness.packet(2**64 - 1, 8_000_000, remote_data(2), accepted=False)      # no valid epoch
    harness.packet(make_seq(MAX_EPOCH + 1, 0), 8_000_000, remote_data(2), accepted=False)
    harness.packet(15, 8 * MS + 5 * MS + 1, remote_data(2), accepted=False)   # beyond the 5-period tolerance
    harness.packet(15, 8 * MS + 10**6 * 10**9, remote_data(2), accepted=False)   # +1e6 s
    node = harness.node
    rej = node.pkt_gate.rejected
    assert (rej.non_finite, rej.size, rej.bound, node.pkt_gate.rejected_seq, rej.out_of_order,
            rej.future) == (1, 1, 1, 3, 4, 2)
    assert node.pkt_gate.accepted == 1
    # the torque still uses the one good packet
    e = core_estimate(20)
    t = 21e-3
    ref = law.torque(e, RemoteSample(good["q"], good["qd"], good["qdd"], good["torque"], t - 5e-3), t)
    np.testing.assert_allclose(harness.estimate(20, e).effort, ref, rtol=0, atol=1e-12)
    # no rejected packet locked the gate: the next genuine packet of the sender is accepted
    d2 = remote_data(3)
    harness.packet(11, 21 * MS, d2)
    e = core_estimate(21)
    t = 22e-3
    ref = law.torque(e, _remote(d2, t - 21e-3), t)
    np.testing.assert_allclose(harness.estimate(21, e).effort, ref, rtol=0, atol=1e-12)
    # a restarted sender (a new session epoch, its counter from 0) is accepted at once
    d3 = remote_data(4)
    harness.packet(make_seq(12345, 0), 22 * MS, d3)
    assert node.pkt_gate.sessions == 1
    harness.packet(make_seq(12345, 1), 22 * MS + 500_000, remote_data(6))
    harness.packet(make_seq(12345, 1), 22 * MS + 500_000, remote_data(6), accepted=False)  # duplicate
    e = core_estimate(22)
    t = 23e-3
    d4 = remote_data(6)
    ref = law.torque(e, _remote(d4, t - 22.5e-3), t)
    np.testing.assert_allclose(harness.estimate(22, e).effort, ref, rtol=0, atol=1e-12)
    status = harness.diagnostics()
    values = _values(status)
    assert values["packets_rejected_seq"] == "3"
    assert values["packets_rejected_non_finite"] == "1" and values["packets_rejected_size"] == "1"
    assert values["packets_rejected_out_of_order"] == "5" and values["packets_rejected_future"] == "2"
    assert values["packets_rejected_bound"] == "1"
    assert values["packets_accepted"] == "4" and values["packet_sessions"] == "1"
    assert values["last_remote_seq"] == str(make_seq(12345, 1)) and values["engaged"] == "True"
    assert values["callback_errors"] == "0"


def test_bad_estimate_gives_no_command(harness):
    e = core_estimate(0)
    harness.estimate(0, e)
    harness.clock(2 * MS)
    msg = harness.estimate_msg(1, e, position=[0.0, math.nan, 0.0])
    harness.rejected_estimate(msg, "non_finite")
    # every field is size-checked: a wrong-length friction_torque (or viscous, coulomb) too
    for field in ("friction_torque", "viscous", "coulomb"):
        harness.rejected_estimate(harness.estimate_msg(1, e, **{field: [0.0] * 2}), "size")
    # physical bounds: joint range + 1 rad, |qd| <= 50, |qdd| <= 1e5, torques <= 20 N m
    for field, value in (("position", [0.0, 1.6, 0.0]), ("velocity", [0.0, 0.0, -51.0]),
                         ("acceleration", [2e5, 0.0, 0.0]), ("external_torque", [0.0, 21.0, 0.0]),
                         ("friction_torque", [0.0, 0.0, 1e300])):
        harness.rejected_estimate(harness.estimate_msg(1, e, **{field: value}), "bound")
    # stamps against the node clock: far ahead, just beyond 5 periods ahead, older than 50 ms
    harness.rejected_estimate(harness.estimate_msg(1, e, stamp_ns=10**6 * 10**9), "future")
    harness.rejected_estimate(harness.estimate_msg(1, e, stamp_ns=7 * MS + 1), "future")
    harness.clock(60 * MS)
    harness.rejected_estimate(harness.estimate_msg(1, e, stamp_ns=10 * MS - 1), "stale")
    rej = harness.node.est_gate.rejected
    assert (rej.non_finite, rej.size, rej.bound, rej.future, rej.stale) == (1, 3, 5, 2, 1)
    # the node is alive: the next genuine estimate is answered
    law = reference_law("slave")
    law.torque(e, None, 1e-3)
    e = core_estimate(59)
    np.testing.assert_allclose(harness.estimate(59, e).effort, law.torque(e, None, 60e-3),
                               rtol=0, atol=1e-12)
    assert harness.node.counts["estimates"] == 2 and harness.node.__dict__.get("callback_errors", {}) == {}


def test_unhealthy_estimate_gives_the_safe_torque(harness):
    law = reference_law("slave")
    harness.ready(True)
    d = remote_data(7)
    harness.clock(1 * MS)
    harness.packet(0, 1 * MS, d)
    e = core_estimate(0)
    ref = law.torque(e, _remote(d, 0.0), 1e-3)
    np.testing.assert_allclose(harness.estimate(0, e).effort, ref, rtol=0, atol=1e-12)
    assert harness.node.engaged
    e = core_estimate(1)
    e.healthy = False
    ref = law.torque(e, _remote(d, 1e-3), 2e-3)
    np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
    np.testing.assert_allclose(harness.estimate(1, e, healthy=False).effort, ref, rtol=0, atol=1e-12)
    assert harness.node.counts["unhealthy_estimates"] == 1 and not harness.node.engaged
    e = core_estimate(2)                       # healthy again: re-engaged (ramped in)
    ref = law.torque(e, _remote(d, 2e-3), 3e-3)
    np.testing.assert_allclose(harness.estimate(2, e).effort, ref, rtol=0, atol=1e-12)
    assert harness.node.engaged and harness.node.law.engagements == law.engagements == 2
    status = harness.diagnostics()
    assert _values(status)["unhealthy_estimates"] == "1"


def test_a_failing_callback_is_counted_and_the_node_keeps_running(harness):
    law = reference_law("slave")
    real = harness.node.law.torque

    def boom(*a, **kw):
        raise RuntimeError("injected")

    harness.node.law.torque = boom
    harness.clock(1 * MS)
    before = len(harness.torques)
    harness.est_pub.publish(harness.estimate_msg(0, core_estimate(0)))
    harness.spin_until(lambda: harness.node.__dict__.get("callback_errors"))
    harness.settle()
    assert len(harness.torques) == before                        # no command for that estimate
    assert harness.node.callback_errors == {"_on_estimate": 1}
    assert "RuntimeError: injected" in harness.node.last_callback_error
    harness.node.law.torque = real
    e = core_estimate(1)
    np.testing.assert_allclose(harness.estimate(1, e).effort, law.torque(e, None, 2e-3),
                               rtol=0, atol=1e-12)
    values = _values(harness.diagnostics())
    assert values["callback_errors"] == "1" and "injected" in values["last_callback_error"]


def test_max_packet_age_and_parameters():
    h = Harness(max_packet_age_s=0.05)
    try:
        law = reference_law("slave")
        law.max_age_s = 0.05                   # what the node's parameter sets on its law
        h.ready(True)
        d = remote_data(3)
        h.packet(0, 0, d)
        e = core_estimate(0)
        ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], 1e-3), 1e-3)
        np.testing.assert_allclose(h.estimate(0, e).effort, ref, rtol=0, atol=1e-12)
        e = core_estimate(60)                  # 61 ms after the send stamp > 50 ms: safe output
        ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], 61e-3), 61e-3)
        np.testing.assert_allclose(ref, law.safe_torque(e), rtol=0, atol=0)
        np.testing.assert_allclose(h.estimate(60, e).effort, ref, rtol=0, atol=1e-12)
        assert h.node.counts["stale_steps"] == 1 and h.node.counts["link_lost_steps"] == 0
        client = AsyncParameterClient(h.h, "/slave/controller")
        assert client.wait_for_services(timeout_sec=10.0)

        def set_(name, value):
            fut = client.set_parameters([Parameter(name, value=value)])
            h.spin_until(fut.done)
            return fut.result().results[0]

        # bounded to [0, 5] s
        for name, bad in (("max_packet_age_s", -1.0), ("max_packet_age_s", 5.01),
                          ("max_packet_age_s", 1e9), ("link_timeout_s", -1.0), ("link_timeout_s", 6.0)):
            assert not set_(name, bad).successful, (name, bad)
        assert h.node.law.max_age_s == 0.05
        assert set_("link_timeout_s", 5.0).successful and h.node.law.link_timeout_s == 5.0
        assert not set_("use_sim_time", False).successful             # the clock source is fixed
        assert set_("max_packet_age_s", 1.0).successful
        law.max_age_s = 1.0
        # the packet is usable again: re-engaged, ramped in from the safe torque
        for k in (61, 62):
            e = core_estimate(k)
            t = (k + 1) * 1e-3
            ref = law.torque(e, RemoteSample(d["q"], d["qd"], d["qdd"], d["torque"], t), t)
            np.testing.assert_allclose(h.estimate(k, e).effort, ref, rtol=0, atol=1e-12)
        assert h.node.engaged and h.node.law.ramped_engagements == law.ramped_engagements == 1
        assert np.max(np.abs(ref - law.safe_torque(e))) > 1e-6
        described = client.describe_parameters(["max_packet_age_s", "scenario", "link_timeout_s"])
        h.spin_until(described.done)
        age, scen, link = described.result().descriptors
        assert "older than" in age.description and scen.read_only
        assert age.floating_point_range[0].to_value == link.floating_point_range[0].to_value == 5.0
    finally:
        h.close()


def test_lockstep_wait_relay_answers_an_estimate_only_on_its_relay_tick():
    """``lockstep_wait_relay``: estimate k gets no torque (and sends no packet) until the relay's
    /relay/tick k; a packet the relay delivered before that tick is the one the law uses; a
    tick far ahead of the clock is refused; without any tick the estimate is answered after
    relay_tick_timeout_s of wall time, counted."""
    from rosgraph_msgs.msg import Clock

    h = Harness(lockstep_wait_relay=True, relay_tick_timeout_s=0.5)
    try:
        tick_pub = h.h.create_publisher(Clock, "/relay/tick", 10)
        h.spin_until(lambda: tick_pub.get_subscription_count() > 0)

        def tick(ns):
            m = Clock()
            _stamp(m.clock, ns)
            tick_pub.publish(m)

        law = reference_law("slave")
        h.ready(True)
        c = h.node.counts
        e0 = core_estimate(0)
        h.clock(1 * MS)
        h.est_pub.publish(h.estimate_msg(0, e0, stamp_ns=1 * MS))
        h.spin_until(lambda: c["relay_tick_waits"] == 1)
        h.settle()
        assert h.torques == [] and h.out == []               # held for the relay's tick
        d = remote_data(3)                                    # delivered at t_1, before its tick
        h.packet(0, 1 * MS, d)
        tick(1 * MS)
        h.spin_until(lambda: len(h.torques) == 1 and len(h.out) == 1)
        ref = law.torque(e0, _remote(d, 0.0), 1e-3)
        np.testing.assert_allclose(h.torques[0].effort, ref, rtol=0, atol=1e-12)
        assert h.node.engaged
        # the step's tick in first (the usual order in one process): answered at once
        tick(2 * MS)
        h.clock(2 * MS)
        e1 = core_estimate(1)
        h.spin_until(lambda: h.node._tick_ns == 2 * MS)
        waits = c["relay_tick_waits"]
        h.est_pub.publish(h.estimate_msg(1, e1, stamp_ns=2 * MS))
        h.spin_until(lambda: len(h.torques) == 2)
        assert c["relay_tick_waits"] == waits                  # answered at once
        # a stranger's tick far ahead: refused, the gate stays shut for the next step
        tick(10_000 * MS)
        h.spin_until(lambda: c["relay_ticks_rejected"] == 1)
        assert h.node._tick_ns == 2 * MS
        # no tick at all: answered after the timeout, counted
        h.clock(3 * MS)
        h.est_pub.publish(h.estimate_msg(2, core_estimate(2), stamp_ns=3 * MS))
        h.spin_until(lambda: c["relay_tick_waits"] == waits + 1)
        assert len(h.torques) == 2
        h.spin_until(lambda: len(h.torques) == 3, timeout=5.0)
        assert c["relay_tick_timeouts"] == 1
        assert c["torques"] == c["estimates"] == 3
    finally:
        h.close()


def test_malformed_estimate_payloads_are_counted_and_never_answered(harness):
    """Bytes on ``estimate`` that are no Estimate (the subscription is raw): counted
    (estimates_malformed, the reason in last_malformed_estimate), no torque, no packet, no
    callback error; a genuine estimate after them is answered."""
    from rclpy.serialization import serialize_message

    good = serialize_message(harness.estimate_msg(0, core_estimate(0)))
    garbage = [b"", b"\x00\x01\x00\x00", good[:30], good[:-40], b"\x00\x00" + good[2:],
               b"\x00\x07" + good[2:], bytes(range(256)), b"\x00\x01\x00\x00" + b"\xff" * 80]
    harness.ready(True)
    harness.clock(1 * MS)
    for data in garbage:
        harness.est_pub.publish(data)
    harness.spin_until(lambda: harness.node.skips.malformed == len(garbage))
    harness.settle()
    assert harness.torques == [] and harness.out == []
    assert not getattr(harness.node, "callback_errors", {})
    harness.estimate(0, core_estimate(0))                    # the chain still answers
    values = _values(harness.diagnostics())
    assert values["estimates_malformed"] == str(len(garbage))
    assert values["last_malformed_estimate"].startswith("estimate: ")


def test_inbound_payloads_that_are_no_packet_are_counted_and_never_used(harness):
    """Bytes on ``inbound`` that are no TeleopPacket (the subscription is raw): counted
    (packets_malformed, the reason in last_malformed_packet), never reach the packet gate, no
    callback error; a genuine packet after them is accepted."""
    from rclpy.serialization import serialize_message

    harness.clock(1 * MS)
    msg = TeleopPacket()
    _stamp(msg.header.stamp, 1 * MS)
    _stamp(msg.send_stamp, 1 * MS)
    d = remote_data(0)
    msg.position, msg.velocity = list(d["q"]), list(d["qd"])
    msg.acceleration, msg.torque = list(d["qdd"]), list(d["torque"])
    good = serialize_message(msg)
    garbage = [b"", b"\x00\x01\x00\x00", good[:30], good[:-40], b"\x00\x00" + good[2:],
               b"\x00\x07" + good[2:], bytes(range(256))]
    for data in garbage:
        harness.in_pub.publish(data)
    c = harness.node.counts
    harness.spin_until(lambda: c["packets_malformed"] == len(garbage))
    gate = harness.node.pkt_gate
    assert gate.accepted == 0 and gate.rejected_total == 0 and harness.node._remote is None
    assert not getattr(harness.node, "callback_errors", {})
    harness.packet(0, 1 * MS, d)                               # a genuine one: accepted
    values = _values(harness.diagnostics())
    assert values["packets_malformed"] == str(len(garbage))
    assert values["last_malformed_packet"].startswith("inbound: ")
