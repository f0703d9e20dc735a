"""The device node: pass-through within limits, clipping, rejection counts, watchdog with damping,
latched e-stop, ready (transient_local), joint_states effort = the torque applied; the hardened
safety layer: stamps checked against the node clock (future / stale), commands beyond the
hardware maximum rejected, run-time limits bounded by the hardware maxima, the slew-limited
hand-back after the device's own safe torque, e-stop zero torque at once and for every encoder
message, use_sim_time locked.

Launch-free: the node and a harness node share a private rclpy Context and one executor; the
harness plays the simulator (hw/encoder, /clock) and the controller (torque_cmd). The node runs
on sim time and the harness sets its clock to each sample's stamp before publishing it, so the
stamp checks see the samples as fresh.
"""

import math
import os

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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
    # hardware maxima (read-only) the settings above must stay within: damping [2, 4] needs a
    # max_damping above the default 0.05; max_torque_limits 2 leaves room to clip (between
    # torque_limits and 2) and to reject (beyond 2)
    "max_damping": [5.0],
    "max_torque_limits": [2.0],
    # a short hand-back ramp, so a slew from 0 to 0.3 N m takes a few samples (the rule is the
    # same for any ramp; the tests compute each slewed value from it)
    "resume_ramp_s": 0.02,
    "use_sim_time": True,
}


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _s(ns):
    """A stamp (ns) in seconds as the node computes it (device.stamp_s)."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return (sec * 1_000_000_000 + nsec) / 1e9


#: the DDS domain of this test process (conftest.py: ROS_DOMAIN_ID if the caller set one, else
#: one of this process's own), so other ROS 2 processes on the host do not cross-talk with these
#: fixed topic names (/clock, /slave/hw/torque, ...)
DOMAIN_ID = int(os.environ["ROS_DOMAIN_ID"])


class Harness(NodeHarness):
    def __init__(self, **overrides):
        params = {**PARAMS, **overrides}
        super().__init__(lambda c: DeviceNode(
            context=c, namespace="/slave",
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]),
            domain_id=DOMAIN_ID, sim_time=True)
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

    def encoder(self, k, position, stamp_ns=None, expect=True):
        """hw/encoder sample k (stamp k ms unless ``stamp_ns``); the node clock is set to the
        stamp first (unless a ``stamp_ns`` is given: then the clock stays)."""
        ns = k * DT_NS if stamp_ns is None else stamp_ns
        if stamp_ns is None:
            self.clock(ns)
        msg = JointState()
        _stamp(msg, ns)
        msg.position = [float(x) for x in position]
        before = len(self.js)
        self.enc_pub.publish(msg)
        if expect:
            self.spin_until(lambda: len(self.js) > before)
            return self.js[-1]
        n = self.node.safety.counts.encoder_rejected
        self.spin_until(lambda: self.node.safety.counts.encoder_rejected > n)
        self.settle()
        assert len(self.js) == before, "a rejected encoder sample reached joint_states"
        return None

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

    def diagnostics(self, at_ns=1_000_000_000):
        """Move the node clock to ``at_ns`` (the 1 Hz diagnostics timer runs on it) and return
        the device's next status."""
        self.diag.clear()
        self.clock(at_ns)
        self.spin_until(lambda: any(s.name == "/slave/device" for d in self.diag for s in d.status),
                        timeout=5.0)
        return next(s for d in self.diag for s in d.status if s.name == "/slave/device")


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _slew(prev, cmd, dt, limits, ramp):
    """The hand-back rule: (output, caught_up) one step from ``prev`` towards ``cmd``."""
    step = np.asarray(limits, dtype=float) * (dt / ramp)
    d = np.asarray(cmd, dtype=float) - np.asarray(prev, dtype=float)
    if np.all(np.abs(d) <= step):
        return np.asarray(cmd, dtype=float), True
    return np.asarray(prev, dtype=float) + np.clip(d, -step, step), False


def _hand_back(harness, k0, position_of, cmd, prev):
    """Encoder + command per sample from k0 on, until the slew has caught up: every output is the
    rule's slewed value, and the full command once caught up. Returns (k after the last, slewed)."""
    limits, ramp = PARAMS["torque_limits"], PARAMS["resume_ramp_s"]
    k, slewed, last_t = k0, 0, _s((k0 - 1) * DT_NS)
    while True:
        assert k < k0 + 1000, "the hand-back never caught up"
        harness.encoder(k, position_of(k))
        out = harness.command(k, cmd)
        t = _s(k * DT_NS)
        expected, done = _slew(prev, cmd, t - last_t, limits, ramp)
        np.testing.assert_allclose(out.effort, expected, rtol=0, atol=1e-12)
        assert _ns(out) == k * DT_NS
        prev, last_t = np.asarray(out.effort), t
        k += 1
        if done:
            assert list(out.effort) == [float(x) for x in cmd]         # the full command
            return k, slewed
        slewed += 1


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
    # between torque_limits and the hardware maximum (2 N m): clipped
    out = harness.command(1, [1.5, -0.7])
    assert list(out.effort) == [1.0, -0.5] and _ns(out) == DT_NS
    assert list(harness.encoder(2, [0.1, 0.2]).effort) == [1.0, -0.5]
    assert harness.node.safety.counts.clipped == 1
    # beyond the hardware maximum: rejected (counted), not clipped; the held torque stays (anyone
    # can send it, so it is ignored, not absent)
    harness.command(2, [5.0, -0.7], expect=False)
    harness.command(2, [1e300, 0.0], expect=False)
    c = harness.node.safety.counts
    assert c.commands_rejected_bound == 2 and c.clipped == 1 and c.commands_absent == 0
    assert "beyond the hardware maximum" in harness.node.safety.last_reason
    assert list(harness.command(2, [0.1, 0.1]).effort) == [0.1, 0.1]   # the next genuine one
    assert list(harness.encoder(3, [0.1, 0.2]).effort) == [0.1, 0.1]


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
    harness.clock(5 * DT_NS)
    before = len(harness.js)
    for pos in ([math.nan, 0.0], [0.0]):
        msg = JointState()
        _stamp(msg, 5 * DT_NS)
        msg.position = pos
        harness.enc_pub.publish(msg)
    harness.spin_until(lambda: c.encoder_rejected == 2)
    harness.settle(10)
    assert len(harness.js) == before and c.encoder_rejected == 2
    status = harness.diagnostics()
    values = _values(status)
    assert values["commands_rejected_non_finite"] == "2" and values["commands_rejected_size"] == "2"
    assert values["encoder_rejected"] == "2" and values["ready"] == "True"
    # the new keys: outputs sent (one, none of them the device's safe torque), the last
    # rejection's reason, the graph and the callbacks
    assert values["outputs"] == "1" and values["safe_outputs"] == "0"
    assert values["outputs_last_period"] == "1" and values["encoder_messages_last_period"] == "3"
    assert "position" in values["last_rejection"]
    assert values["callback_errors"] == "0" and "instances" in values
    assert status.level == DiagnosticStatus.OK


def test_no_torque_for_the_encoder_messages_of_a_period_is_an_error(harness):
    for k in range(3):                                          # no controller: no command
        harness.encoder(k, [0.0, 0.0])                          # (the watchdog has not tripped)
    assert harness.torque == []
    status = harness.diagnostics()
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == "no torque sent for the last 3 encoder messages"
    assert _values(status)["outputs_last_period"] == "0"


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
    damping_out = np.asarray(harness.torque[-1].effort)
    assert harness.node.safety.counts.safe_outputs == 2
    # the controller comes back: its command for the already-served stamp emits nothing, the
    # following ones are handed back slew-limited from the damping torque, then passed whole
    harness.command(tripped_at + 1, [0.1, 0.1], expect=False)
    k, slewed = _hand_back(harness, tripped_at + 2, lambda k: v * k * 1e-3, [0.1, 0.1], damping_out)
    assert slewed > 0 and harness.node.safety.counts.slewed == slewed
    assert not harness.node.safety.resuming and harness.node.safety.counts.watchdog_trips == 1
    harness.encoder(k, v * k * 1e-3)
    assert list(harness.command(k, [0.2, -0.3]).effort) == [0.2, -0.3]   # caught up: no slew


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
    # handed back from the zero torque, slew-limited, then the full command
    k, slewed = _hand_back(harness, 12, lambda k: [0.001 * k, 0.0], [0.3, 0.3], np.zeros(2))
    assert slewed > 0 and harness.node.safety.counts.slewed == slewed
    assert harness.node.safety.counts.estops == 1


def test_estop_sends_zero_at_once_and_for_every_encoder_message(harness):
    harness.encoder(0, [0.0, 0.0])
    harness.command(0, [0.3, 0.3])                               # sample 0's torque is sent
    harness.clock(DT_NS // 2)
    n_before = len(harness.torque)
    assert harness.call("estop").success
    harness.spin_until(lambda: len(harness.torque) > n_before)  # still a zero at once: node clock
    assert list(harness.torque[-1].effort) == [0.0, 0.0] and _ns(harness.torque[-1]) == DT_NS // 2
    # rejected encoder messages (NaN, wrong size, far ahead of the clock) get a zero torque too
    harness.clock(DT_NS // 2 + 100_000)
    for pos, stamp in (([math.nan, 0.0], DT_NS), ([0.0], DT_NS), ([0.0, 0.0], 10**6 * 10**9)):
        n_before = len(harness.torque)
        harness.encoder(None, pos, stamp_ns=stamp, expect=False)
        harness.spin_until(lambda: len(harness.torque) > n_before)
        out = harness.torque[-1]
        assert list(out.effort) == [0.0, 0.0] and _ns(out) == DT_NS // 2 + 100_000
    c = harness.node.safety.counts
    assert c.encoder_rejected == 3 and c.encoder_rejected_future == 1
    # and the accepted ones, stamped as the sample
    harness.encoder(1, [0.0, 0.0])
    harness.settle(2)
    assert list(harness.torque[-1].effort) == [0.0, 0.0] and _ns(harness.torque[-1]) == DT_NS
    assert c.safe_outputs == 5 and c.estops == 1


def test_estop_zero_torque_also_for_a_sample_stamped_before_the_estop(harness):
    harness.encoder(0, [0.0, 0.0])
    harness.command(0, [0.3, 0.3])
    harness.clock(DT_NS // 2)
    assert harness.call("estop").success                       # zero at once, stamped 0.5 ms
    harness.spin_until(lambda: harness.torque and _ns(harness.torque[-1]) == DT_NS // 2)
    # a sample stamped 0.3 ms (newer than sample 0, not stale) arriving at 0.6 ms: accepted
    harness.clock(DT_NS // 2 + 100_000)
    n_before = len(harness.torque)
    js = harness.encoder(None, [0.0, 0.0], stamp_ns=300_000)
    assert _ns(js) == 300_000
    harness.settle(10)
    assert len(harness.torque) == n_before + 1                 # every encoder message: a zero
    assert list(harness.torque[-1].effort) == [0.0, 0.0]


def test_a_failing_callback_is_counted_and_the_node_keeps_running(harness):
    harness.encoder(0, [0.0, 0.0])
    real = harness.node.safety.command

    def boom(*a, **kw):
        raise RuntimeError("injected")

    harness.node.safety.command = boom
    harness.command(0, [0.1, 0.1], expect=False)
    harness.spin_until(lambda: harness.node.__dict__.get("callback_errors"))
    assert harness.node.callback_errors == {"_on_torque_cmd": 1}
    assert "RuntimeError: injected" in harness.node.last_callback_error
    harness.node.safety.command = real
    assert list(harness.command(0, [0.1, 0.1]).effort) == [0.1, 0.1]
    assert _values(harness.diagnostics())["callback_errors"] == "1"


#: payloads on the device's raw inputs that are no JointState: empty, truncated, big-endian,
#: XCDR2, a count running past the end, random bytes
def _garbage() -> list[bytes]:
    from rclpy.serialization import serialize_message

    msg = JointState()
    _stamp(msg, 0)
    msg.position, msg.effort = [0.1, 0.2], [0.1, 0.2]
    good = serialize_message(msg)
    return [b"", b"\x00\x01\x00\x00", good[:20], good[:-20], b"\x00\x00" + good[2:],
            b"\x00\x07" + good[2:], good[:16] + b"\xff\xff\xff\x7f" + good[20:],
            bytes(range(256)), b"\x00\x01\x00\x00" + b"\xff" * 64]


def test_malformed_payloads_are_counted_rejections_never_a_torque(harness):
    """Bytes from a stranger on hw/encoder / torque_cmd that are no JointState: counted
    (rejected_malformed, the reason in last_malformed), no torque, no joint_states, no callback
    error; the genuine messages after them are served as before."""
    harness.encoder(0, [0.1, 0.2])
    stranger = rclpy.create_node("stranger", context=harness.ctx)
    try:
        enc = stranger.create_publisher(JointState, "/slave/hw/encoder", 10)
        cmd = stranger.create_publisher(JointState, "/slave/torque_cmd", 10)
        harness.spin_until(lambda: enc.get_subscription_count() > 0 and cmd.get_subscription_count() > 0)
        garbage = _garbage()
        n_torque, n_js = len(harness.torque), len(harness.js)
        for data in garbage:
            enc.publish(data)
            cmd.publish(data)
        harness.spin_until(lambda: harness.node.rejected_malformed == 2 * len(garbage))
        harness.settle(10)
        assert len(harness.torque) == n_torque and len(harness.js) == n_js
        assert harness.node.__dict__.get("callback_errors", {}) == {}
        skips = harness.node.skips
        assert skips["hw/encoder"].malformed == skips["torque_cmd"].malformed == len(garbage)
        assert "encapsulation" in skips["torque_cmd"].last_malformed or \
            "truncated" in skips["torque_cmd"].last_malformed
        assert list(harness.command(0, [0.3, -0.2]).effort) == [0.3, -0.2]
        assert list(harness.encoder(1, [0.1, 0.2]).effort) == [0.3, -0.2]
        values = _values(harness.diagnostics())
        assert values["rejected_malformed"] == str(2 * len(garbage))
        assert values["last_malformed"].startswith("hw/encoder: ")
        assert "torque_cmd: " in values["last_malformed"] and values["callback_errors"] == "0"
        c = harness.node.safety.counts
        assert c.encoder_rejected == 0 and c.commands_rejected_size == 0
    finally:
        stranger.destroy_node()


def test_the_outputs_are_the_joint_states_rclpy_would_write(harness):
    """joint_states and hw/torque go out as bytes: a raw subscriber gets what the JointState
    the node used to fill serializes to (rclpy's bytes but the alignment padding, which rclpy
    does not write: test/bag/test_cdr_hot_path.py), the typed one that message."""
    from rclpy.serialization import deserialize_message

    from eaob_teleop.bag import cdr

    raw: list[bytes] = []
    harness.h.create_subscription(JointState, "/slave/joint_states", raw.append, 10, raw=True)
    harness.h.create_subscription(JointState, "/slave/hw/torque", raw.append, 10, raw=True)
    harness.spin_until(lambda: harness.node.js_pub.get_subscription_count() > 1
                       and harness.node.torque_pub.get_subscription_count() > 1)
    js = harness.encoder(0, [0.1, -0.25])
    out = harness.command(0, [0.3, -0.2])
    harness.spin_until(lambda: len(raw) == 2)
    want = [{"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "name": ["j1", "j2"],
             "position": [0.1, -0.25], "velocity": [], "effort": [0.0, 0.0]},
            {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "name": ["j1", "j2"],
             "position": [], "velocity": [], "effort": [0.3, -0.2]}]
    assert raw == [cdr.encode("sensor_msgs/msg/JointState", w) for w in want]
    for data, typed in zip(raw, (js, out)):
        m = deserialize_message(data, JointState)
        assert (list(m.name), list(m.position), list(m.velocity), list(m.effort)) == \
            (list(typed.name), list(typed.position), list(typed.velocity), list(typed.effort))


def test_future_and_stale_stamps_are_rejected_counted_and_the_next_genuine_ones_applied(harness):
    far = 10**6 * 10**9                                          # +1e6 s
    harness.encoder(0, [0.0, 0.0])
    harness.command(0, [0.1, 0.1], stamp_ns=far, expect=False)  # a command from the future
    harness.command(0, [0.1, 0.1], stamp_ns=5 * DT_NS + 1, expect=False)   # clock 0 + 5 ms + 1 ns
    c = harness.node.safety.counts
    assert c.commands_rejected_future == 2 and c.commands_accepted == 0
    assert list(harness.command(0, [0.2, 0.2]).effort) == [0.2, 0.2]   # never remembered
    harness.encoder(1, [0.0, 0.0], stamp_ns=far, expect=False)   # a sample from the future
    assert c.encoder_rejected_future == 1 and c.encoder_rejected == 1
    js = harness.encoder(1, [0.01, 0.0])                         # the next genuine one
    assert _ns(js) == DT_NS and list(js.effort) == [0.2, 0.2]
    assert list(harness.command(1, [0.3, 0.3]).effort) == [0.3, 0.3]
    # stale: a command older than max_command_age_s (0.003 s), a sample older than
    # max_sample_age_s (0.1 s), on the node clock (genuine samples and commands keep the
    # watchdog fed meanwhile)
    for k in range(2, 112):
        harness.encoder(k, [0.0, 0.0])
        harness.command(k, [0.3, 0.3])
    harness.command(111, [0.4, 0.4], stamp_ns=111 * DT_NS - 3 * DT_NS - 1, expect=False)
    assert c.commands_rejected_stale == 1
    assert "old (max age 0.003 s)" in harness.node.safety.last_reason
    harness.clock(112 * DT_NS)
    harness.encoder(None, [0.0, 0.0], stamp_ns=112 * DT_NS - 100 * DT_NS - 1, expect=False)
    assert c.encoder_rejected_stale == 1 and c.encoder_rejected == 2
    harness.encoder(112, [0.0, 0.0])                             # the next genuine ones
    assert list(harness.command(112, [0.4, 0.4]).effort) == [0.4, 0.4]
    # an old stamp while the controller keeps up (older than its last command) is ignored
    assert c.watchdog_trips == 0 and c.commands_absent == 0 and c.commands_rejected_future == 2


def test_a_late_answer_gets_the_safe_torque_at_once_and_fresh_ones_are_handed_back(harness):
    """The controller fell behind: its command for sample 10 arrives 4 periods later (older than
    max_command_age_s, 3 ms). It is absent: the next samples get the safe torque -B qd (not the
    held command, not only after the watchdog's 5 ms), then fresh commands are slewed back in."""
    for k in range(10):
        harness.encoder(k, [0.0, 0.0])
        harness.command(k, [0.3, 0.3])
    harness.encoder(10, [0.0, 0.0])
    harness.clock(14 * DT_NS)
    harness.command(10, [0.3, 0.3], expect=False)
    c = harness.node.safety.counts
    assert c.commands_rejected_stale == 1 and c.commands_absent == 1 and c.watchdog_trips == 1
    before = len(harness.torque)
    harness.encoder(14, [0.004, 0.0])                            # qd = [1, 0] rad/s over [10, 14]
    harness.spin_until(lambda: len(harness.torque) > before)
    safe = harness.torque[-1]
    assert _ns(safe) == 14 * DT_NS and list(safe.effort) == [-1.0, 0.0]   # -B qd = -2, limited
    harness.command(14, [0.3, 0.3], expect=False)     # in time again: clears the trip (14 served)
    _hand_back(harness, 15, lambda k: [0.004, 0.0], [0.3, 0.3], [-1.0, 0.0])
    assert c.watchdog_trips == 1 and c.safe_outputs == 1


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
    # beyond the hardware maxima (max_torque_limits 2, max_damping 5, max_watchdog_timeout_s
    # 0.1): refused with the reason, nothing changes
    for name, bad in (("torque_limits", [1e9, 1e9]), ("torque_limits", [math.inf, math.inf]),
                      ("torque_limits", [2.5, 1.0]), ("damping", [1e9, 1e9]),
                      ("watchdog_timeout_s", 60.0), ("watchdog_timeout_s", 0.2)):
        result = set_(name, bad)
        assert not result.successful and "hardware maximum" in result.reason, (name, bad)
    s = harness.node.safety
    np.testing.assert_array_equal(s.limiter.limits, PARAMS["torque_limits"])
    np.testing.assert_array_equal(s.B, PARAMS["damping"])
    assert s.watchdog.timeout_s == PARAMS["watchdog_timeout_s"]
    assert list(harness.node.get_parameter("torque_limits").value) == PARAMS["torque_limits"]
    assert set_("torque_limits", [2.0, 2.0]).successful
    harness.encoder(0, [0.0, 0.0])
    assert list(harness.command(0, [1.5, -1.5]).effort) == [1.5, -1.5]
    assert not set_("role", "master").successful                # read-only
    for name, value in (("max_torque_limits", [1e9]), ("max_damping", [1e9]),
                        ("max_watchdog_timeout_s", 60.0)):
        assert not set_(name, value).successful                 # hardware maxima: read-only
    assert not set_("use_sim_time", False).successful           # the clock source is fixed
    assert harness.node.get_parameter("use_sim_time").value is True
    described = client.describe_parameters(["torque_limits", "watchdog_timeout_s", "max_torque_limits"])
    harness.spin_until(described.done)
    lim, wd, hw = described.result().descriptors
    assert "saturation" in lim.description and wd.floating_point_range[0].from_value == pytest.approx(1e-4)
    assert hw.read_only


def test_limits_beyond_the_hardware_maxima_are_refused_at_start():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    try:
        for name, value in (("torque_limits", [3.0, 1.0]), ("damping", [2.0, 4.0]),
                            ("watchdog_timeout_s", 0.5)):
            params = {**PARAMS, "max_damping": [0.05], name: value}
            if name != "damping":
                params["damping"] = [0.0, 0.0]
            with pytest.raises(ValueError, match="hardware maximum"):
                DeviceNode(context=ctx, namespace="/slave",
                           parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    finally:
        ctx.try_shutdown()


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
