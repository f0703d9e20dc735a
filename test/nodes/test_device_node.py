"""The device node: pass-through within limits, clipping, rejection counts, watchdog with damping,
latched e-stop, ready (transient_local), joint_states effort = the torque applied.

Launch-free: the node and a harness node share a private rclpy Context and one executor; the
harness plays the simulator (hw/encoder) and the controller (torque_cmd).
"""

import math
import os

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from eaob_teleop.nodes.device import READY_QOS, DeviceNode

from node_harness import NodeHarness

DT_NS = 1_000_000
PARAMS = {
    "role": "slave",
    "joint_names": ["j1", "j2"],
    "torque_limits": [1.0, 0.5],
    "damping": [2.0, 4.0],
    "watchdog_timeout_s": 0.005,
}


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


#: a DDS domain of this test process's own: other test processes on the host (default domain) do
#: not cross-talk with these fixed topic names (/clock, /slave/hw/torque, ...)
DOMAIN_ID = 1 + os.getpid() % 100


class Harness(NodeHarness):
    def __init__(self, **overrides):
        params = {**PARAMS, **overrides}
        super().__init__(lambda c: DeviceNode(
            context=c, namespace="/slave",
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]),
            domain_id=DOMAIN_ID)
        self.enc_pub = self.h.create_publisher(JointState, "/slave/hw/encoder", 10)
        self.cmd_pub = self.h.create_publisher(JointState, "/slave/torque_cmd", 10)
        self.torque: list[JointState] = []
        self.js: list[JointState] = []
        self.diag: list[DiagnosticArray] = []
        self.h.create_subscription(JointState, "/slave/hw/torque", self.torque.append, 10)
        self.h.create_subscription(JointState, "/slave/joint_states", self.js.append, 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.spin_until(lambda: self.enc_pub.get_subscription_count() > 0
                        and self.cmd_pub.get_subscription_count() > 0
                        and self.node.torque_pub.get_subscription_count() > 0
                        and self.node.js_pub.get_subscription_count() > 0)

    def encoder(self, k, position):
        msg = JointState()
        _stamp(msg, k * DT_NS)
        msg.position = [float(x) for x in position]
        before = len(self.js)
        self.enc_pub.publish(msg)
        self.spin_until(lambda: len(self.js) > before)
        return self.js[-1]

    def command(self, k, effort, expect=True, stamp_ns=None):
        msg = JointState()
        _stamp(msg, k * DT_NS if stamp_ns is None else stamp_ns)
        msg.effort = [float(x) for x in effort]
        before = len(self.torque)
        self.cmd_pub.publish(msg)
        if expect:
            self.spin_until(lambda: len(self.torque) > before)
            return self.torque[-1]
        self.settle()
        assert len(self.torque) == before, "a rejected / blocked command reached hw/torque"
        return None

    def call(self, name):
        cli = self.h.create_client(Trigger, f"/slave/device/{name}")
        assert cli.wait_for_service(timeout_sec=5.0)
        fut = cli.call_async(Trigger.Request())
        self.spin_until(fut.done)
        return fut.result()


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def test_command_within_limits_passes_above_is_clipped_and_effort_is_the_applied_torque(harness):
    js = harness.encoder(0, [0.1, 0.2])
    assert list(js.position) == [0.1, 0.2] and list(js.effort) == [0.0, 0.0] and _ns(js) == 0
    out = harness.command(0, [0.3, -0.2])
    assert list(out.effort) == [0.3, -0.2] and _ns(out) == 0 and list(out.name) == ["j1", "j2"]
    js = harness.encoder(1, [0.1, 0.2])
    assert list(js.effort) == [0.3, -0.2]                      # the torque held over [0, 1]
    out = harness.command(1, [5.0, -0.7])
    assert list(out.effort) == [1.0, -0.5] and _ns(out) == DT_NS
    assert list(harness.encoder(2, [0.1, 0.2]).effort) == [1.0, -0.5]
    assert harness.node.safety.counts.clipped == 1


def test_nan_and_wrong_size_commands_are_rejected_counted_and_reported(harness):
    harness.encoder(0, [0.0, 0.0])
    harness.command(0, [math.nan, 0.0], expect=False)
    harness.command(0, [0.0, math.inf], expect=False)
    harness.command(0, [0.1], expect=False)
    harness.command(0, [0.1, 0.1, 0.1], expect=False)
    assert list(harness.command(0, [0.1, 0.1]).effort) == [0.1, 0.1]
    harness.command(0, [0.2, 0.2], expect=False)                # same stamp again: out of order
    c = harness.node.safety.counts
    assert (c.commands_rejected_non_finite, c.commands_rejected_size, c.commands_rejected_out_of_order) == (2, 2, 1)
    # bad encoder samples are not passed on either
    before = len(harness.js)
    for pos in ([math.nan, 0.0], [0.0]):
        msg = JointState()
        _stamp(msg, 5 * DT_NS)
        msg.position = pos
        harness.enc_pub.publish(msg)
    harness.settle(10)
    assert len(harness.js) == before and c.encoder_rejected == 2
    harness.spin_until(lambda: any(s.name == "/slave/device" for d in harness.diag for s in d.status), timeout=5.0)
    values = {kv.key: kv.value for kv in harness.diag[-1].status[0].values}
    assert values["commands_rejected_non_finite"] == "2" and values["commands_rejected_size"] == "2"
    assert values["encoder_rejected"] == "2" and values["ready"] == "True"


def test_watchdog_trips_within_timeout_plus_one_period_with_damping(harness):
    v = np.array([0.2, -0.1])                                   # rad/s, constant
    for k in range(5):
        harness.encoder(k, v * k * 1e-3)
        harness.command(k, [0.1, 0.1])
    last_cmd_k = 4
    tripped_at = None
    for k in range(5, 20):
        n_before = len(harness.torque)
        harness.encoder(k, v * k * 1e-3)
        harness.settle(2)
        if len(harness.torque) > n_before:
            tripped_at = k
            break
    assert tripped_at is not None
    elapsed = (tripped_at - last_cmd_k) * 1e-3
    assert PARAMS["watchdog_timeout_s"] < elapsed <= PARAMS["watchdog_timeout_s"] + 1e-3 + 1e-12
    out = harness.torque[-1]
    assert _ns(out) == tripped_at * DT_NS
    np.testing.assert_allclose(out.effort, -np.array(PARAMS["damping"]) * v, rtol=1e-9)   # -B qd
    assert harness.node.safety.counts.watchdog_trips == 1
    # stays in damping, one output per sample; the next sample's joint_states reports it
    js = harness.encoder(tripped_at + 1, v * (tripped_at + 1) * 1e-3)
    np.testing.assert_allclose(js.effort, out.effort, rtol=0, atol=0)
    harness.settle(3)
    assert _ns(harness.torque[-1]) == (tripped_at + 1) * DT_NS


def test_estop_latches_zero_until_cleared(harness):
    harness.encoder(0, [0.0, 0.0])
    harness.command(0, [0.3, 0.3])
    harness.encoder(1, [0.0, 0.0])
    n_before = len(harness.torque)
    assert harness.call("estop").success
    harness.spin_until(lambda: len(harness.torque) > n_before)  # zero at once for sample 1
    assert list(harness.torque[-1].effort) == [0.0, 0.0] and _ns(harness.torque[-1]) == DT_NS
    for k in range(2, 12):                                      # commands keep coming: blocked
        harness.encoder(k, [0.001 * k, 0.0])
        harness.settle(2)
        assert list(harness.torque[-1].effort) == [0.0, 0.0] and _ns(harness.torque[-1]) == k * DT_NS
        harness.command(k, [0.3, 0.3], expect=False)
    assert harness.node.safety.estopped and harness.node.safety.counts.commands_blocked_estop == 10
    assert harness.call("clear_estop").success
    harness.encoder(12, [0.012, 0.0])
    assert list(harness.command(12, [0.3, 0.3]).effort) == [0.3, 0.3]
    assert harness.node.safety.counts.estops == 1


def test_ready_is_latched_for_late_subscribers_and_drops_on_estop(harness):
    harness.encoder(0, [0.0, 0.0])
    got: list[bool] = []
    harness.h.create_subscription(Bool, "/slave/ready", lambda m: got.append(m.data), READY_QOS)
    harness.spin_until(lambda: got)                             # joined late, still gets it
    assert got == [True]
    harness.call("estop")
    harness.spin_until(lambda: len(got) > 1)
    assert got == [True, False]
    harness.call("clear_estop")
    harness.spin_until(lambda: len(got) > 2)
    assert got == [True, False, True]


def test_parameters_live_set_is_validated(harness):
    client = AsyncParameterClient(harness.h, "/slave/device")
    assert client.wait_for_services(timeout_sec=5.0)

    def set_(name, value):
        fut = client.set_parameters([Parameter(name, value=value)])
        harness.spin_until(fut.done)
        return fut.result().results[0]

    for name, bad in (("torque_limits", [1.0]), ("torque_limits", [1.0, -1.0]), ("damping", [math.nan, 0.0]),
                      ("watchdog_timeout_s", 0.0)):
        assert not set_(name, bad).successful
    assert set_("torque_limits", [2.0, 2.0]).successful
    harness.encoder(0, [0.0, 0.0])
    assert list(harness.command(0, [1.5, -1.5]).effort) == [1.5, -1.5]
    assert not set_("role", "master").successful                # read-only
    described = client.describe_parameters(["torque_limits", "watchdog_timeout_s"])
    harness.spin_until(described.done)
    lim, wd = described.result().descriptors
    assert "saturation" in lim.description and wd.floating_point_range[0].from_value == pytest.approx(1e-4)


def test_params_files_load():
    from pathlib import Path

    for side in ("master", "slave"):
        path = Path(__file__).resolve().parents[2] / "config" / "nodes" / f"device_{side}.yaml"
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=DOMAIN_ID, args=["--ros-args", "--params-file", str(path)])
        try:
            node = DeviceNode(context=ctx, namespace=f"/{side}")
            assert node.get_parameter("role").value == side
            assert node.safety.n == len(node.joint_names) == len(node.safety.limiter.limits)
            node.destroy_node()
        finally:
            ctx.try_shutdown()
