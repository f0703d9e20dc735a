"""The recorder: every published message of every topic lands in the bag, counts match,
values decode back; third-party readers open it."""

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from eaob_teleop.bag import BagReader
from eaob_teleop.nodes.recorder import RecorderNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg


def _recorder(ctx, bag_dir, session, **params):
    """A recorder writing ``bag_dir/session``, with ``params`` as further parameters."""
    return RecorderNode(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter("bag_dir", value=str(bag_dir)),
        rclpy.parameter.Parameter("session", value=session),
        *(rclpy.parameter.Parameter(k, value=v) for k, v in params.items())])


def _recorder_and_talker(ctx, bag_dir, session, **params):
    """A recorder writing ``bag_dir/session`` (``params``: further parameters), a publishing
    node, one executor spinning both."""
    rec = _recorder(ctx, bag_dir, session, **params)
    pub_node = rclpy.create_node("talker", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(rec)
    ex.add_node(pub_node)
    return rec, pub_node, ex


def test_recorder_records_every_message(tmp_path):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec, pub_node, ex = _recorder_and_talker(ctx, tmp_path, "s1")
        js = pub_node.create_publisher(JointState, "/master/joint_states", 100)
        est = pub_node.create_publisher(EstimateMsg, "/slave/estimate", 100)
        for _ in range(100):                       # discovery of both topics
            ex.spin_once(timeout_sec=0.02)
            if {"/master/joint_states", "/slave/estimate"} <= set(rec._subs) and \
                    js.get_subscription_count() and est.get_subscription_count():
                break
        n = 200
        for k in range(n):
            m = JointState()
            m.header.stamp.nanosec = k
            m.position = [float(k), 0.5 * k]
            js.publish(m)
            e = EstimateMsg()
            e.external_torque = [0.1 * k]
            e.nis = float(k)
            est.publish(e)
            ex.spin_once(timeout_sec=0.0)
        for _ in range(400):
            counts = rec.counts
            if counts.get("/master/joint_states") == n and counts.get("/slave/estimate") == n:
                break
            ex.spin_once(timeout_sec=0.01)
        assert rec.counts["/master/joint_states"] == n and rec.counts["/slave/estimate"] == n
        path = rec.path
        rec.destroy_node()
        pub_node.destroy_node()
    finally:
        ctx.try_shutdown()
    reader = BagReader(path)
    assert reader.counts["/master/joint_states"] == n
    values = [d.msg for d in reader.decoded_messages(["/master/joint_states"])]
    np.testing.assert_allclose([v.position[1] for v in values], 0.5 * np.arange(n))
    nis = [d.msg.nis for d in reader.decoded_messages(["/slave/estimate"])]
    np.testing.assert_allclose(nis, np.arange(n))
    from rosbags.rosbag2 import Reader
    with Reader(path) as r:
        assert {c.topic: c.msgcount for c in r.connections}["/slave/estimate"] == n


def test_the_bag_records_the_publishers_offered_qos(tmp_path):
    """Each topic's offered QoS in the bag is its publishers', one profile per publisher (the
    recorder recorded its own subscription's keep_last 1000 before): a best-effort volatile
    publisher and a reliable latched one."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from eaob_teleop.bag.metadata import load_metadata

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec, pub_node, ex = _recorder_and_talker(ctx, tmp_path, "q")
        fast = pub_node.create_publisher(JointState, "/fast", QoSProfile(
            depth=3, reliability=ReliabilityPolicy.BEST_EFFORT))
        latched = pub_node.create_publisher(JointState, "/latched", QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        for _ in range(200):
            ex.spin_once(timeout_sec=0.02)
            if fast.get_subscription_count() and latched.get_subscription_count():
                break
        fast.publish(JointState())
        latched.publish(JointState())
        for _ in range(100):
            ex.spin_once(timeout_sec=0.01)
        path = rec.path
        rec.destroy_node()
        pub_node.destroy_node()
    finally:
        ctx.try_shutdown()
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in load_metadata(path)["topics_with_message_count"]}
    (f,) = topics["/fast"]["offered_qos_profiles"]
    (lt,) = topics["/latched"]["offered_qos_profiles"]
    assert (f["reliability"], f["durability"]) == ("best_effort", "volatile")
    assert (lt["reliability"], lt["durability"]) == ("reliable", "transient_local")
    assert f["depth"] != 1000 and lt["depth"] != 1000, (f, lt)
    with BagReader(path) as r:                       # the MCAP channel says the same
        assert r.topics["/fast"].qos[0]["reliability"] == "best_effort"


def _spin_until(ex, cond, timeout_s=10.0):
    import time
    end = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    return cond()


def test_sim_time_stamps_are_the_last_clock_received_and_taken_in_batches(tmp_path):
    """Under use_sim_time each message's log time is the last /clock received before it (the
    drain merges the topics in reception order), the node clock follows the recorded /clock and
    rclpy's own /clock subscription is gone (one delivery fewer per step), and the executor
    ran fewer drains than there were messages; closing takes what is still queued."""
    from rosgraph_msgs.msg import Clock

    from eaob_teleop.bag.cdr import encode_clock

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec, talker, ex = _recorder_and_talker(ctx, tmp_path, "sim", use_sim_time=True)
        clock = talker.create_publisher(Clock, "/clock", 10)
        js = talker.create_publisher(JointState, "/a", 100)
        est = talker.create_publisher(EstimateMsg, "/b", 100)
        assert _spin_until(ex, lambda: {"/clock", "/a", "/b"} <= set(rec._subs)
                           and js.get_subscription_count() == 1 and est.get_subscription_count() == 1)
        # the recorded /clock sets the clock from the first drain after its subscription on
        assert _spin_until(ex, lambda: rec._time_source._clock_sub is None)
        assert clock.get_subscription_count() == 1
        n, expected = 300, []
        for k in range(n):
            if k % 3 == 0:
                clock.publish(encode_clock(1_000_000 * (k + 1)))  # raw, as phantom_sim sends it
            t = 1_000_000 * (k - k % 3 + 1)
            m = JointState()
            m.header.stamp.nanosec = k
            js.publish(m)
            e = EstimateMsg()
            e.nis = float(k)
            est.publish(e)
            expected.append((k, t))
            if k % 50 == 0:
                ex.spin_once(timeout_sec=0.0)
        assert _spin_until(ex, lambda: rec.get_clock().now().nanoseconds == 1_000_000 * (n - 2))
        for _ in range(5):
            js.publish(JointState())                           # queued, never drained by the timer
        drains, path = rec.drains, rec.path
        rec.destroy_node()                                     # closing drains them
        talker.destroy_node()
    finally:
        ctx.try_shutdown()
    assert 0 < drains < 2 * n
    reader = BagReader(path)
    assert reader.counts["/a"] == n + 5 and reader.counts["/b"] == n and reader.counts["/clock"] == n // 3
    a = [(d.msg.header.stamp.nanosec, d.t_ns) for d in reader.decoded_messages(["/a"])]
    b = [(int(d.msg.nis), d.t_ns) for d in reader.decoded_messages(["/b"])]
    assert a[:n] == expected and b == expected
    assert [t for _, t in a[n:]] == [1_000_000 * (n - 2)] * 5


def test_realtime_stamps_are_the_dds_receive_times(tmp_path):
    import time

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec, talker, ex = _recorder_and_talker(ctx, tmp_path, "rt")
        js = talker.create_publisher(JointState, "/a", 100)
        assert _spin_until(ex, lambda: "/a" in rec._subs and js.get_subscription_count() == 1)
        spans = []
        for k in range(50):
            t0 = time.time_ns()
            m = JointState()
            m.header.stamp.nanosec = k
            js.publish(m)
            spans.append((t0, time.time_ns()))
            time.sleep(0.002)
        assert _spin_until(ex, lambda: rec.counts.get("/a") == 50)
        path = rec.path
        rec.destroy_node()
        talker.destroy_node()
    finally:
        ctx.try_shutdown()
    got = [(d.msg.header.stamp.nanosec, d.t_ns) for d in BagReader(path).decoded_messages(["/a"])]
    assert [k for k, _ in got] == list(range(50))
    # received in the publishing call (same process: DDS delivers synchronously), not at the drain
    assert all(lo <= t <= hi for (lo, hi), (_, t) in zip(spans, got)), [
        (t - lo, hi - t) for (lo, hi), (_, t) in zip(spans, got)][:5]


def test_a_composed_recorder_that_drives_the_shared_clock_keeps_its_time_source(tmp_path):
    """In a composed process the recorder may be the node whose TimeSource sets every other
    node's clock (site.share_sim_time picks the first): it then keeps rclpy's own /clock
    subscription, so the others' clocks follow each /clock at once, not at the recorder's drains
    (here /clock is published before the nodes exist, so the recorder subscribes to it at once)."""
    from rosgraph_msgs.msg import Clock

    from eaob_teleop.bag.cdr import encode_clock
    from eaob_teleop.nodes.site import share_sim_time

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        talker = rclpy.create_node("talker", context=ctx)
        clock = talker.create_publisher(Clock, "/clock", 10)
        rec = _recorder(ctx, tmp_path, "c", use_sim_time=True)
        other = rclpy.create_node("other", context=ctx,
                                  parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
        assert share_sim_time([rec, other]) == 1
        ex = SingleThreadedExecutor(context=ctx)
        for n in (rec, other, talker):
            ex.add_node(n)
        assert _spin_until(ex, lambda: "/clock" in rec._subs and clock.get_subscription_count() == 2)
        assert _spin_until(ex, lambda: rec.drains > 0 or not rec._feed_pending)
        for k in range(1, 20):
            clock.publish(encode_clock(k * 1_000_000))
            assert _spin_until(ex, lambda: other.get_clock().now().nanoseconds == k * 1_000_000, 2.0)
        assert rec._time_source._clock_sub is not None and rec._time_source_fed is None
        rec.destroy_node()
        other.destroy_node()
        talker.destroy_node()
    finally:
        ctx.try_shutdown()
