"""The recorder: every published message of every topic lands in the bag, counts match,
values decode back; third-party readers open it."""

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from eaob_teleop.bag import BagReader
from eaob_teleop.nodes.recorder import RecorderNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg


def _recorder_and_talker(ctx, bag_dir, session):
    """A recorder writing ``bag_dir/session``, a publishing node, one executor spinning both."""
    rec = RecorderNode(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter("bag_dir", value=str(bag_dir)),
        rclpy.parameter.Parameter("session", value=session)])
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
