"""The generated eaob_teleop_msgs types travel over DDS (rmw_fastrtps_cpp) field for field.

One process, a private rclpy Context, a publisher and a subscription per type on unique topic
names; every field is set to a distinctive value and compared after the round trip.
"""
import math
import os
import time
import uuid

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # no discovery traffic off-host

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from eaob_teleop_msgs.msg import Estimate, RelayStats, TeleopPacket  # noqa: E402

TIMEOUT_S = 10.0
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


@pytest.fixture
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def node(ctx):
    n = rclpy.create_node("test_msgs_dds_" + uuid.uuid4().hex[:8], context=ctx)
    try:
        yield n
    finally:
        n.destroy_node()


def round_trip(node, ctx, msg_type, msg):
    """Publish `msg` (again every 50 ms until discovery has matched) and return the first message
    received on the same topic, or fail after TIMEOUT_S."""
    topic = "/test_msgs_dds/%s_%s" % (msg_type.__name__.lower(), uuid.uuid4().hex[:8])
    received = []
    sub = node.create_subscription(msg_type, topic, received.append, QOS)
    pub = node.create_publisher(msg_type, topic, QOS)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        next_pub = 0.0
        while not received and time.monotonic() < deadline:
            if time.monotonic() >= next_pub:
                pub.publish(msg)
                next_pub = time.monotonic() + 0.05
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_publisher(pub)
        node.destroy_subscription(sub)
    assert received, "no %s received on %s within %.0f s" % (msg_type.__name__, topic, TIMEOUT_S)
    return received[0]


def stamp(sec, nanosec):
    return Time(sec=sec, nanosec=nanosec)


def test_estimate_round_trip(node, ctx):
    n = 3
    sent = Estimate()
    sent.header.stamp = stamp(12, 345_678_901)
    sent.header.frame_id = "slave/base"
    sent.estimator = "ud_ieaob2"
    sent.role = "slave"
    sent.position = [0.1, -0.2, 0.3]
    sent.velocity = [1.5, -2.5, 3.5]
    sent.acceleration = [-10.0, 20.0, 1e-9]
    sent.external_torque = [0.25, -0.125, 0.0625]
    sent.external_torque_derivatives = [float(i) + 0.5 for i in range(1 * n)]  # N = 2: 1 x n
    sent.friction_torque = [0.01, 0.02, -0.03]
    sent.theta = [0.0123, 0.0456, 0.0789, 1.5e-3, 2.5e-4]
    sent.viscous = [0.001, 0.002, 0.003]
    sent.coulomb = [0.1, 0.2, 0.3]
    sent.covariance_diagonal = [1e-6 * (i + 1) for i in range(25)]
    sent.innovation = [1e-4, -2e-4, 3e-4]
    sent.nis = 7.8125
    sent.contact = True
    sent.healthy = True

    got = round_trip(node, ctx, Estimate, sent)

    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (12, 345_678_901)
    assert got.header.frame_id == "slave/base"
    assert got.estimator == "ud_ieaob2"
    assert got.role == "slave"
    for field in ("position", "velocity", "acceleration", "external_torque",
                  "external_torque_derivatives", "friction_torque", "theta", "viscous",
                  "coulomb", "covariance_diagonal", "innovation"):
        assert list(getattr(got, field)) == list(getattr(sent, field)), field  # float64: exact
    assert len(got.covariance_diagonal) == 25
    assert got.nis == 7.8125
    assert got.contact is True
    assert got.healthy is True


def test_estimate_empty_arrays_and_special_values(node, ctx):
    sent = Estimate(estimator="ieaob1", role="arm", position=[math.inf, -math.inf, 0.0],
                    nis=float("nan"), contact=False, healthy=False)
    got = round_trip(node, ctx, Estimate, sent)
    assert list(got.position) == [math.inf, -math.inf, 0.0]
    assert len(got.external_torque_derivatives) == 0  # N = 1: empty
    assert len(got.theta) == 0
    assert math.isnan(got.nis)
    assert got.contact is False and got.healthy is False
    assert (got.estimator, got.role) == ("ieaob1", "arm")


def test_teleop_packet_round_trip(node, ctx):
    sent = TeleopPacket()
    sent.header.stamp = stamp(100, 1)
    sent.header.frame_id = "master"
    sent.seq = 2**63 + 12345  # uint64 beyond int64
    sent.send_stamp = stamp(99, 999_999_999)
    sent.position = [0.5, -0.5, 0.25]
    sent.velocity = [0.0, 1.0, -1.0]
    sent.acceleration = [3.0, -3.0, 0.125]
    sent.torque = [0.75, -0.0625, 1.0]

    got = round_trip(node, ctx, TeleopPacket, sent)

    assert got.seq == 2**63 + 12345
    assert (got.send_stamp.sec, got.send_stamp.nanosec) == (99, 999_999_999)
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (100, 1)
    assert got.header.frame_id == "master"
    assert list(got.position) == [0.5, -0.5, 0.25]
    assert list(got.velocity) == [0.0, 1.0, -1.0]
    assert list(got.acceleration) == [3.0, -3.0, 0.125]
    assert list(got.torque) == [0.75, -0.0625, 1.0]


def test_relay_stats_round_trip(node, ctx):
    sent = RelayStats(direction="master_to_slave", sent=1000, delivered=990, dropped=10,
                      delay_min=0.05, delay_mean=0.1, delay_max=0.2, delay_last=0.125)
    got = round_trip(node, ctx, RelayStats, sent)
    assert got.direction == "master_to_slave"
    assert (got.sent, got.delivered, got.dropped) == (1000, 990, 10)
    assert (got.delay_min, got.delay_mean, got.delay_max, got.delay_last) == (0.05, 0.1, 0.2, 0.125)
