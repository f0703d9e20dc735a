"""The delay relay against the core channel model: constant delays on a manual /clock (a packet
sent at t arrives at the first delivery time >= t + d), FIFO order, the scenario channel with
loss delivering exactly what a core Link with the same seed delivers, stats that add up, and
zero-delay forwarding in realtime; packets whose send stamp is off the node clock (ahead by more
than future_tolerance_s, older than max_send_age_s) dropped and counted, use_sim_time locked.

Launch-free: the node and a harness node share a private rclpy Context and one executor.
"""

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock as ClockMsg

from eaob_teleop.scenario import load_scenario
from eaob_teleop.network import Link, Packet
from eaob_teleop.nodes.delay_relay import DelayRelayNode
from eaob_teleop_msgs.msg import RelayStats, TeleopPacket

from node_harness import NodeHarness


def _set(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Harness(NodeHarness):
    spin_period = 0.01
    settle_period = 0.005

    def __init__(self, **params):
        super().__init__(lambda c: DelayRelayNode(
            context=c, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
        self.out = {"master_to_slave": self.h.create_publisher(TeleopPacket, "/master/outbound", 100),
                    "slave_to_master": self.h.create_publisher(TeleopPacket, "/slave/outbound", 100)}
        self.clock = self.h.create_publisher(ClockMsg, "/clock", 10)
        self.got = {"master_to_slave": [], "slave_to_master": []}
        self.h.create_subscription(TeleopPacket, "/slave/inbound", self.got["master_to_slave"].append, 100)
        self.h.create_subscription(TeleopPacket, "/master/inbound", self.got["slave_to_master"].append, 100)
        self.stats: list[RelayStats] = []
        self.h.create_subscription(RelayStats, "/relay/stats", self.stats.append, 100)
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in self.out.values())
                        and (not self.node.lockstep or self.clock.get_subscription_count() > 0)
                        and self.h.count_publishers("/slave/inbound") > 0)

    def send(self, direction: str, seq: int, send_ns: int) -> None:
        msg = TeleopPacket()
        msg.seq = seq
        _set(msg.send_stamp, send_ns)
        _set(msg.header.stamp, send_ns)
        msg.position = [_tag(seq), 0.5, -0.5]          # within the model's bounds (the relay
        msg.velocity = msg.acceleration = msg.torque = [_tag(seq)] * 3   # drops what is not)
        ch = self.node.channels[direction]
        before = ch.stats.sent
        self.out[direction].publish(msg)
        self.spin_until(lambda: ch.stats.sent > before)

    def send_dropped(self, direction: str, seq: int, send_ns: int, kind: str) -> None:
        """Publish a packet the relay drops at its input as ``kind`` (counted, never sent on)."""
        msg = TeleopPacket()
        msg.seq = seq
        _set(msg.send_stamp, send_ns)
        _set(msg.header.stamp, send_ns)
        msg.position = [_tag(seq), 0.5, -0.5]
        msg.velocity = msg.acceleration = msg.torque = [0.1] * 3
        rejected = self.node.rejected[direction]
        n, sent = rejected[kind], self.node.channels[direction].stats.sent
        self.out[direction].publish(msg)
        self.spin_until(lambda: rejected[kind] > n)
        assert rejected[kind] == n + 1 and self.node.channels[direction].stats.sent == sent

    def tick(self, t_ns: int) -> None:
        msg = ClockMsg()
        _set(msg.clock, t_ns)
        before = self.node.ticks
        self.clock.publish(msg)
        self.spin_until(lambda: self.node.ticks > before)
        self.settle()


MS = 1_000_000


def _tag(seq: int) -> float:
    """A packet's seq as a position value inside every model's joint range."""
    return 1e-3 * seq


def test_constant_delay_on_a_manual_clock_and_fifo():
    h = Harness(use_sim_time=True, delay_forward_s=0.005, delay_backward_s=0.003)
    try:
        ticks = [0, 2, 4, 6, 7, 9, 10, 12, 15, 20]          # ms, irregular delivery times
        sends = {"master_to_slave": [(0, 0), (1, 1), (2, 3), (3, 4), (4, 9)],     # (seq, ms)
                 "slave_to_master": [(0, 0), (1, 2), (2, 5), (3, 11)]}
        delay = {"master_to_slave": 5, "slave_to_master": 3}
        pending = {d: list(s) for d, s in sends.items()}
        for tk in ticks:
            for d in pending:                                 # every packet sent before tick tk
                while pending[d] and pending[d][0][1] < tk:
                    seq, ms = pending[d].pop(0)
                    h.send(d, seq, ms * MS)
            h.tick(tk * MS)
            for d, s in pending.items():                      # and those sent at tk, after it
                while s and s[0][1] == tk:
                    seq, ms = s.pop(0)
                    h.send(d, seq, ms * MS)
        for d, sent in sends.items():
            got = h.got[d]
            assert [m.seq for m in got] == [seq for seq, _ in sent]           # FIFO, all delivered
            for m, (seq, ms) in zip(got, sent):
                expected = min(t for t in ticks if t >= ms + delay[d] and t > ms)   # first tick >= t + d
                assert _ns(m.header.stamp) == expected * MS, (d, seq)
                assert _ns(m.send_stamp) == ms * MS and m.position[0] == _tag(seq)
        # nothing is delivered between ticks (lockstep): a packet due now waits for the next tick
        h.send("master_to_slave", 5, 20 * MS - 5 * MS)
        h.settle(20)
        assert len(h.got["master_to_slave"]) == 5
        h.tick(21 * MS)
        assert [m.seq for m in h.got["master_to_slave"]][-1] == 5
        stats = h.node.channels["master_to_slave"].stats
        assert (stats.sent, stats.delivered, stats.dropped, stats.in_flight) == (6, 6, 0, 0)
        assert stats.delay_min == pytest.approx(0.005, abs=1e-9)
        # one /clock subscription sets the node clock and delivers (no second one of rclpy's
        # TimeSource): the clock reads the last tick, set before that tick's deliveries
        subs = [i for i in h.node.get_subscriptions_info_by_topic("/clock") if i.node_name == "delay_relay"]
        assert len(subs) == 1, subs
        assert h.node.get_clock().now().nanoseconds == 21 * MS
    finally:
        h.close()


def test_scenario_channel_with_loss_equals_the_core_link_and_stats_add_up():
    overrides = ["channel.forward.loss={type: bernoulli, p: 0.3}",
                 "channel.forward.delay={type: uniform, min: 0.002, max: 0.006}",
                 "channel.backward.delay={type: constant, value: 0.004}"]
    h = Harness(use_sim_time=True, scenario="phantom_3dof_delayed", scenario_overrides=overrides,
                seed=5, stats_rate_hz=1000.0)
    try:
        cfg = load_scenario("phantom_3dof_delayed", overrides=overrides)
        ref = Link.from_spec(cfg.data["channel"], 5, key="channel", base_dir=cfg.path.parent)
        expected = {"master_to_slave": [], "slave_to_master": []}
        K = 60
        for k in range(K):
            t_ns = k * MS
            h.tick(t_ns)                                           # deliveries of step k
            for d, ch in (("master_to_slave", ref.forward), ("slave_to_master", ref.backward)):
                expected[d] += [(p.seq, t_ns) for p in ch.receive(t_ns / 1e9)]
            for d, ch in (("master_to_slave", ref.forward), ("slave_to_master", ref.backward)):
                h.send(d, k, t_ns)                                 # the controllers' packets k
                ch.send(Packet(k, t_ns / 1e9, {}), t_ns / 1e9)
        for d in expected:
            got = [(m.seq, _ns(m.header.stamp)) for m in h.got[d]]
            assert got == expected[d]
        fwd = h.node.channels["master_to_slave"].stats
        assert fwd.dropped > 5 and fwd.dropped == ref.forward.stats.dropped
        assert fwd.sent == K == fwd.delivered_unique + fwd.dropped + fwd.in_flight
        assert fwd.in_flight > 0
        # /relay/stats: per direction, counts as the channel's, delays from the model
        h.stats.clear()
        h.tick(K * MS)                                             # sim time moves: stats timer fires
        h.spin_until(lambda: {s.direction for s in h.stats} == {"master_to_slave", "slave_to_master"})
        last = {s.direction: s for s in h.stats}
        for d, ch in (("master_to_slave", ref.forward), ("slave_to_master", ref.backward)):
            ch.receive(K * MS / 1e9)
            rs, cs = last[d], ch.stats
            assert (rs.sent, rs.delivered, rs.dropped) == (cs.sent, cs.delivered, cs.dropped)
            assert rs.delivered == len(h.got[d])
            assert rs.delay_mean == pytest.approx(cs.delay_mean, abs=1e-9)
        assert last["slave_to_master"].delay_max == pytest.approx(0.004, abs=1e-9)
        assert 0.002 - 1e-9 <= last["master_to_slave"].delay_min <= last["master_to_slave"].delay_max <= 0.006 + 1e-9
    finally:
        h.close()


def test_realtime_zero_delay_forwards_at_once_and_a_delay_waits():
    h = Harness(delay_forward_s=0.0, delay_backward_s=0.05)
    try:
        assert not h.node.lockstep
        now = h.node.get_clock().now().nanoseconds
        h.send("master_to_slave", 0, now)
        h.spin_until(lambda: len(h.got["master_to_slave"]) == 1, timeout=2.0)
        m = h.got["master_to_slave"][0]
        assert 0 <= _ns(m.header.stamp) - now < 20 * MS
        now = h.node.get_clock().now().nanoseconds
        h.send("slave_to_master", 0, now)
        h.settle(3)
        assert h.got["slave_to_master"] == []                      # 50 ms not yet over
        h.spin_until(lambda: len(h.got["slave_to_master"]) == 1, timeout=2.0)
        m = h.got["slave_to_master"][0]
        late = _ns(m.header.stamp) - now
        assert 50 * MS <= late < 50 * MS + 30 * MS                  # first 1 kHz tick after t + d
        assert math.isclose(h.node.channels["slave_to_master"].stats.delay_last, 0.05, abs_tol=1e-9)  # the model's
    finally:
        h.close()


def test_packets_stamped_off_the_clock_are_dropped_and_counted():
    h = Harness(use_sim_time=True, delay_forward_s=0.002, delay_backward_s=0.002)
    diag: list[DiagnosticArray] = []
    h.h.create_subscription(DiagnosticArray, "/diagnostics", diag.append, 10)
    try:
        h.tick(10 * MS)
        h.spin_until(lambda: h.node.get_clock().now().nanoseconds == 10 * MS)
        h.send_dropped("master_to_slave", 0, 10 * MS + 10**6 * 10**9, "future")   # +1e6 s
        h.send_dropped("master_to_slave", 0, 10 * MS + 5 * MS + 1, "future")      # beyond 5 ms
        h.send_dropped("master_to_slave", 2**64 - 1, 10 * MS, "seq")              # no valid epoch
        h.send("master_to_slave", 0, 10 * MS + 5 * MS)              # at the tolerance: taken
        h.send("slave_to_master", 0, 10 * MS)
        h.tick(6_000 * MS)                                          # both due: delivered
        h.spin_until(lambda: h.node.get_clock().now().nanoseconds == 6_000 * MS)
        assert [m.seq for m in h.got["master_to_slave"]] == [0] and len(h.got["slave_to_master"]) == 1
        h.send_dropped("slave_to_master", 1, 1_000 * MS - 1, "stale")             # > 5 s old
        h.send("slave_to_master", 2, 6_000 * MS)                    # the next genuine one
        h.tick(6_002 * MS)
        assert [m.seq for m in h.got["slave_to_master"]] == [0, 2]
        assert h.node.rejected == {
            "master_to_slave": {"malformed": 0, "future": 2, "stale": 0, "seq": 1, "fields": 0},
            "slave_to_master": {"malformed": 0, "future": 0, "stale": 1, "seq": 0, "fields": 0}}
        assert "stale" in h.node.last_rejection
        # use_sim_time cannot change on the running relay
        client = AsyncParameterClient(h.h, "/delay_relay")
        assert client.wait_for_services(timeout_sec=10.0)
        fut = client.set_parameters([Parameter("use_sim_time", value=False)])
        h.spin_until(fut.done)
        assert not fut.result().results[0].successful and h.node.lockstep
        # /diagnostics (1 Hz of the node clock) says how many were dropped
        diag.clear()
        h.tick(7_002 * MS)
        h.spin_until(lambda: any(s.name == "/delay_relay" for d in diag for s in d.status), timeout=5.0)
        status = next(s for d in diag for s in d.status if s.name == "/delay_relay")
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.WARN and "4 packets dropped" in status.message
        assert values["master_to_slave_rejected_future"] == "2"
        assert values["slave_to_master_rejected_stale"] == "1"
        assert values["master_to_slave_rejected_seq"] == "1"
    finally:
        h.close()


def test_payloads_that_are_no_packet_are_counted_and_packets_go_on_byte_for_byte():
    """Bytes on an outbound topic that are no TeleopPacket (the subscription is raw): counted as
    ``malformed`` per direction, never in a channel, no callback error. A genuine packet goes on
    with its serialized bytes unchanged but the header stamp (the delivery time)."""
    from rclpy.serialization import serialize_message

    h = Harness(use_sim_time=True, delay_forward_s=0.002, delay_backward_s=0.002)
    raw: list = []
    h.h.create_subscription(TeleopPacket, "/slave/inbound", raw.append, 100, raw=True)
    try:
        h.tick(10 * MS)
        h.spin_until(lambda: h.node.get_clock().now().nanoseconds == 10 * MS)
        msg = TeleopPacket()
        msg.seq = 3
        _set(msg.send_stamp, 10 * MS)
        _set(msg.header.stamp, 10 * MS)
        msg.position = [0.1, 0.5, -0.5]
        msg.velocity = msg.acceleration = msg.torque = [0.25] * 3
        msg.header.frame_id = "master"
        msg.mac = "ab" * 32
        good = serialize_message(msg)
        garbage = [b"", b"\x00\x01\x00\x00", good[:40], good[:-70], b"\x00\x00" + good[2:],
                   b"\x00\x07" + good[2:], bytes(range(256))]
        for data in garbage:
            h.out["master_to_slave"].publish(data)
        h.spin_until(lambda: h.node.rejected["master_to_slave"]["malformed"] == len(garbage))
        assert h.node.channels["master_to_slave"].stats.sent == 0
        assert "not a TeleopPacket" in h.node.last_rejection
        h.out["master_to_slave"].publish(good)
        h.spin_until(lambda: h.node.channels["master_to_slave"].stats.sent == 1)
        h.tick(12 * MS)
        h.spin_until(lambda: len(raw) == 1 and len(h.got["master_to_slave"]) == 1)
        out = raw[0]
        assert out[:4] == good[:4] and out[12:len(good)] == good[12:]
        got = h.got["master_to_slave"][0]
        assert _ns(got.header.stamp) == 12 * MS and got.seq == 3 and got.mac == "ab" * 32
        assert list(got.torque) == [0.25] * 3
        assert not getattr(h.node, "callback_errors", {})
    finally:
        h.close()


def test_rejects_a_scenario_without_a_channel():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(Exception):
            DelayRelayNode(context=ctx, parameter_overrides=[Parameter("scenario", value="no_such_scenario")])
    finally:
        ctx.try_shutdown()
