"""A node started twice, and a second publisher on a node's input, are reported by every instance
on /diagnostics (ERROR), with the count (nodes/runtime.graph_health)."""

from __future__ import annotations

import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from eaob_teleop.nodes.runtime import duplicate_nodes
from eaob_teleop.nodes.device import DeviceNode
from eaob_teleop.nodes.observer import ObserverNode


def _status(ex, h, diag, node) -> DiagnosticStatus:
    diag.clear()
    node._publish_diagnostics()
    name = node.get_fully_qualified_name()
    t_end = time.monotonic() + 10
    while True:
        for arr in diag:
            for st in arr.status:
                if st.name == name:
                    return st
        ex.spin_once(timeout_sec=0.02)
        assert time.monotonic() < t_end, "no diagnostics"


def test_two_instances_of_one_observer_both_say_so():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    params = [Parameter("role", value="slave"), Parameter("scenario", value="thesis_5_4_3")]
    a = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=params)
    b = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=params)
    h = rclpy.create_node("watcher", context=ctx)
    diag: list[DiagnosticArray] = []
    h.create_subscription(DiagnosticArray, "/diagnostics", diag.append, 50)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (a, b, h):
        ex.add_node(n)
    try:
        t_end = time.monotonic() + 10
        while not (duplicate_nodes(a) == 2 and duplicate_nodes(b) == 2):
            ex.spin_once(timeout_sec=0.02)
            assert time.monotonic() < t_end, "discovery"
        for node in (a, b):
            st = _status(ex, h, diag, node)
            values = {v.key: v.value for v in st.values}
            assert st.level == DiagnosticStatus.ERROR
            assert "duplicate node: 2 instances of /slave/observer" in st.message
            assert values["instances"] == "2"
    finally:
        ex.shutdown()
        for n in (a, b, h):
            n.destroy_node()
        ctx.try_shutdown()


def test_a_second_publisher_on_torque_cmd_is_reported_by_the_device():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    dev = DeviceNode(context=ctx, namespace="/slave", parameter_overrides=[
        Parameter("role", value="slave"), Parameter("joint_names", value=["joint1", "joint3"]),
        Parameter("torque_limits", value=[1.0, 1.0])])
    h = rclpy.create_node("watcher", context=ctx)
    diag: list[DiagnosticArray] = []
    h.create_subscription(DiagnosticArray, "/diagnostics", diag.append, 50)
    pubs = [rclpy.create_node(f"talker{i}", context=ctx) for i in range(2)]
    cmd = [p.create_publisher(JointState, "/slave/torque_cmd", 10) for p in pubs]
    ex = SingleThreadedExecutor(context=ctx)
    for n in (dev, h, *pubs):
        ex.add_node(n)
    try:
        t_end = time.monotonic() + 10
        while dev.count_publishers("torque_cmd") < 2:
            ex.spin_once(timeout_sec=0.02)
            assert time.monotonic() < t_end, "discovery"
        st = _status(ex, h, diag, dev)
        values = {v.key: v.value for v in st.values}
        assert st.level == DiagnosticStatus.ERROR and "2 publishers on torque_cmd (expected 1)" in st.message
        assert values["publishers_torque_cmd"] == "2" and values["instances"] == "1"
        assert cmd                                       # (the publishers stay alive to here)
    finally:
        ex.shutdown()
        for n in (dev, h, *pubs):
            n.destroy_node()
        ctx.try_shutdown()
