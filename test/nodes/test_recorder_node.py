"""The recorder: every published message of every topic lands in the bag, counts match,
values decode back; third-party readers open it."""

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from eaob_teleop.bag import BagReader
from eaob_teleop.nodes.recorder import RecorderNode
from eaob_teleop_msgs.msg import Estimate as EstimateMsg


def test_recorder_records_every_message(tmp_path):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            rclpy.parameter.Parameter("bag_dir", value=str(tmp_path)),
            rclpy.parameter.Parameter("session", value="s1")])
        pub_node = rclpy.create_node("talker", context=ctx)
        js = pub_node.create_publisher(JointState, "/master/joint_states", 100)
        est = pub_node.create_publisher(EstimateMsg, "/slave/estimate", 100)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(rec)
        ex.add_node(pub_node)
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
