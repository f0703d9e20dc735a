"""With a session key (auth_key_file) a stranger on the ROS domain cannot operate a side's safety
interfaces: a device's e-stop release, an observer's reset, the device's readiness its controller
acts on. Each is refused and counted; the operator with the key file releases the e-stop with
``python -m eaob_teleop.nodes.auth_call`` (a separate process, as a user runs it). Stopping
(``~/estop``) stays open to anyone: it is the safe direction."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.parameter import Parameter
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from eaob_teleop.network.auth import ready_mac, request_mac
from eaob_teleop.nodes.controller import READY_QOS, ControllerNode
from eaob_teleop.nodes.device import DeviceNode
from eaob_teleop.nodes.observer import ObserverNode
from eaob_teleop.nodes.runtime import auth_refusal_values, make_executor
from eaob_teleop_msgs.msg import Ready
from eaob_teleop_msgs.srv import AuthTrigger

WRONG = b"w" * 32


@pytest.fixture
def side(tmp_path):
    key_file = tmp_path / "session.key"
    key = os.urandom(32).hex().encode()
    key_file.write_bytes(key)
    key_file.chmod(0o600)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    auth = Parameter("auth_key_file", value=str(key_file))
    P = lambda **kw: [Parameter(k, value=v) for k, v in kw.items()]  # noqa: E731
    dev = DeviceNode(context=ctx, namespace="/slave", parameter_overrides=[
        *P(role="slave", joint_names=["joint1", "joint3"], torque_limits=[1.0, 1.0], damping=[0.005, 0.005]), auth])
    obs = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=[
        *P(role="slave", scenario="thesis_5_4_3"), auth])
    ctl = ControllerNode(context=ctx, namespace="/slave", parameter_overrides=[
        *P(role="slave", scenario="thesis_5_4_3"), auth])
    stranger = rclpy.create_node("stranger", context=ctx)
    ex = make_executor("events", context=ctx)
    for n in (dev, obs, ctl, stranger):
        ex.add_node(n)

    def spin(cond=lambda: False, timeout=5.0):
        t_end = time.monotonic() + timeout
        while not cond() and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
        return cond()

    def call(srv_type, name, request):
        client = stranger.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=5.0), name
        fut = client.call_async(request)
        assert spin(fut.done), name
        return fut.result()

    try:
        yield dict(key=key, key_file=key_file, dev=dev, obs=obs, ctl=ctl, stranger=stranger, spin=spin, call=call)
    finally:
        ex.shutdown()
        for n in (stranger, ctl, obs, dev):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _signed(key, service, ns):
    req = AuthTrigger.Request()
    req.stamp.sec, req.stamp.nanosec = divmod(ns, 1_000_000_000)
    req.mac = request_mac(key, service, ns)
    return req


def test_a_stranger_cannot_release_the_estop(side):
    dev, call = side["dev"], side["call"]
    assert call(Trigger, "/slave/device/estop", Trigger.Request()).success      # anyone may stop
    assert dev.safety.estopped
    r = call(Trigger, "/slave/device/clear_estop", Trigger.Request())
    assert not r.success and "clear_estop_auth" in r.message and dev.safety.estopped
    now = time.time_ns()
    r = call(AuthTrigger, "/slave/device/clear_estop_auth", _signed(WRONG, "/slave/device/clear_estop_auth", now))
    assert not r.success and "wrong authentication code" in r.message and dev.safety.estopped
    # signed for another service: refused too (the code covers the service name)
    r = call(AuthTrigger, "/slave/device/clear_estop_auth", _signed(side["key"], "/master/device/clear_estop_auth", now))
    assert not r.success and dev.safety.estopped
    r = call(AuthTrigger, "/slave/device/clear_estop_auth", _signed(side["key"], "/slave/device/clear_estop_auth", now - 60 * 10**9))
    assert not r.success and "wall clock" in r.message and dev.safety.estopped            # too old
    good = _signed(side["key"], "/slave/device/clear_estop_auth", now)
    r = call(AuthTrigger, "/slave/device/clear_estop_auth", good)
    assert r.success and not dev.safety.estopped
    call(Trigger, "/slave/device/estop", Trigger.Request())
    r = call(AuthTrigger, "/slave/device/clear_estop_auth", good)                       # a replay
    assert not r.success and "not newer" in r.message and dev.safety.estopped
    assert dev.auth_refused["clear_estop"] == 5


def test_the_operator_releases_it_with_the_key_file(side):
    dev, spin = side["dev"], side["spin"]
    side["call"](Trigger, "/slave/device/estop", Trigger.Request())
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.Popen([sys.executable, "-m", "eaob_teleop.nodes.auth_call", "/slave/device/clear_estop_auth",
                             "--key-file", str(side["key_file"])], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    spin(lambda: proc.poll() is not None, timeout=60.0)
    out = proc.communicate(timeout=10)[0]
    assert proc.returncode == 0 and "ok: e-stop cleared" in out, out
    assert not dev.safety.estopped


def test_a_stranger_cannot_reset_the_observer(side):
    obs, call = side["obs"], side["call"]
    r = call(Trigger, "/slave/observer/reset", Trigger.Request())
    assert not r.success and "reset_auth" in r.message
    r = call(AuthTrigger, "/slave/observer/reset_auth", _signed(WRONG, "/slave/observer/reset_auth", time.time_ns()))
    assert not r.success and obs.auth_refused["reset"] == 2
    assert auth_refusal_values(obs)["auth_refused_reset"] == 2           # what /diagnostics carries
    r = call(AuthTrigger, "/slave/observer/reset_auth",
             _signed(side["key"], "/slave/observer/reset_auth", time.time_ns()))
    assert r.success and r.message == "observer reset to x0, P0"


def test_the_controller_takes_readiness_only_from_its_devices_signed_word(side):
    ctl, dev, stranger, spin = side["ctl"], side["dev"], side["stranger"], side["spin"]
    from sensor_msgs.msg import JointState

    enc = stranger.create_publisher(JointState, "/slave/hw/encoder", 10)   # the device's first sample
    assert spin(lambda: enc.get_subscription_count() > 0)
    m = JointState(position=[0.0, 0.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
    enc.publish(m)
    assert spin(lambda: ctl._ready is True), "the device's signed ready never arrived"
    old = []
    stranger.create_subscription(Ready, "/slave/ready_signed", old.append, READY_QOS)
    assert spin(lambda: bool(old) and old[-1].ready)
    bools = stranger.create_publisher(Bool, "/slave/ready", READY_QOS)
    signed = stranger.create_publisher(Ready, "/slave/ready_signed", READY_QOS)
    bools.publish(Bool(data=False))                         # the unsigned topic: not listened to
    now = time.time_ns()
    forged = Ready(ready=False, mac=ready_mac(WRONG, "slave", now, False))
    forged.stamp.sec, forged.stamp.nanosec = divmod(now, 1_000_000_000)
    assert spin(lambda: signed.get_subscription_count() > 0)
    signed.publish(forged)                                  # a wrong code (depth 1: one at a time)
    spin(lambda: ctl.counts["ready_rejected"] >= 1, timeout=5.0)
    unsigned = Ready(ready=False)
    unsigned.stamp = forged.stamp
    signed.publish(unsigned)                                # no code
    spin(lambda: ctl.counts["ready_rejected"] >= 2, timeout=5.0)
    assert ctl._ready is True and ctl.counts["ready_rejected"] == 2
    # the device's own word still goes through: an e-stop makes it not ready
    side["call"](Trigger, "/slave/device/estop", Trigger.Request())
    assert spin(lambda: ctl._ready is False)
    # a replay of the device's earlier "ready" (genuine code, older stamp) is refused
    signed.publish(old[-1])
    spin(lambda: ctl.counts["ready_rejected"] >= 3, timeout=5.0)
    assert ctl._ready is False and ctl.counts["ready_rejected"] == 3
    assert "not newer" in ctl.last_ready_rejection
