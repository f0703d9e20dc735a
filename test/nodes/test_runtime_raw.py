"""runtime.SkipCounter.subscribe with a decoder (a raw subscription): the callback gets the decoded
message, a payload the decoder refuses is counted and never reaches it, and the skipped samples
are still counted from the message info, on both executors (the SingleThreadedExecutor's
``callback(msg, info)`` and the EventsExecutor's ``callback((msg, info))``)."""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState

from eaob_teleop.bag.cdr import JointStateView, decode_joint_state
from eaob_teleop.nodes.runtime import SkipCounter, make_executor


@pytest.mark.parametrize("executor", ["single", "events"])
def test_a_raw_subscription_decodes_counts_malformed_and_skips(executor):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("raw_helper", context=ctx)
        ex = make_executor(executor, context=ctx)
        ex.add_node(node)
        got: list = []
        counter = SkipCounter()
        sub = counter.subscribe(node, JointState, "/raw_helper/js", got.append, 1,
                                decode=decode_joint_state)
        assert sub.raw and sub.msg_type is JointState
        pub = node.create_publisher(JointState, "/raw_helper/js", 10)
        t_end = time.monotonic() + 10

        def spin_until(cond):
            while not cond():
                ex.spin_once(timeout_sec=0.02)
                assert time.monotonic() < t_end, "timed out"

        spin_until(lambda: pub.get_subscription_count() > 0)
        msg = JointState()
        msg.header.stamp.sec, msg.header.frame_id = 7, "f"
        msg.name, msg.position = ["a", "b"], [0.5, -1.5]
        pub.publish(msg)
        spin_until(lambda: len(got) == 1)
        m = got[0]
        assert type(m) is JointStateView and m.header.stamp.sec == 7 and m.header.frame_id == "f"
        assert m.name == ["a", "b"] and m.position == (0.5, -1.5) and m.effort == ()
        pub.publish(b"\x00\x00\x00\x00" + b"garbage" * 4)     # big-endian, nonsense
        spin_until(lambda: counter.malformed == 1)
        assert len(got) == 1 and counter.last_malformed.startswith("/raw_helper/js: encapsulation")
        for k in range(5):                                  # a burst into the depth-1 queue
            msg.header.stamp.sec = 10 + k
            pub.publish(msg)
        time.sleep(0.3)
        spin_until(lambda: len(got) == 2)
        ex.spin_once(timeout_sec=0.1)
        assert len(got) == 2 and got[-1].header.stamp.sec == 14
        assert counter.skipped == 4 and counter.malformed == 1
        ex.shutdown()
        node.destroy_node()
    finally:
        ctx.try_shutdown()
