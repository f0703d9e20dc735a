"""The composed site (`site`, eaob_teleop.nodes.site): one process, one EventsExecutor, the site's
nodes each with the parameters its separate process gets.

In-process: the nodes are built by the entry point's own builder (parse_site_args + build_site) in
a private Context, from the argument lists the launcher gives the separate processes
(eaob_teleop.launch.site_processes); names, namespaces, parameters (params files + scoped -p), and one encoder sample
through device -> observer -> controller -> device. Subprocess: run_all.sh --composed as users
start it, stopped cleanly at the end of --duration with no process left behind.
"""

import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from sensor_msgs.msg import JointState

from eaob_teleop.nodes.runtime import make_executor
from eaob_teleop.nodes.site import build_site, parse_site_args
from eaob_teleop_msgs.msg import Estimate as EstimateMsg

from node_harness import domain_processes

from eaob_teleop.launch import site_processes

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "thesis_5_4_3"          # 2 joints: the device params file (3 joints) is fitted by -p


def script_args(side: str, scenario: str = SCENARIO) -> dict[str, list[str]]:
    """The ROS arguments the launcher (run_SIDE.sh --sim) passes each node of a site."""
    procs = site_processes(side, scenario, sim=True)
    return {p.argv[0].replace("phantom_sim", "sim"): list(p.argv[2:]) for p in procs}


def test_parse_site_args():
    head, specs = parse_site_args(["--ros-args", "--log-level", "warn", "--node", "device", "--ros-args",
                                   "-p", "a:=1", "--node", "observer", "-r", "__ns:=/x"])
    assert head == ["--ros-args", "--log-level", "warn"]
    assert specs == [("device", ["-p", "a:=1"]), ("observer", ["-r", "__ns:=/x"])]
    for bad in ([], ["--node"], ["--node", "bogus"]):
        with pytest.raises(ValueError):
            parse_site_args(bad)


@pytest.fixture
def site():
    a = script_args("master")
    argv = ["--node", "device", "--ros-args", *a["device"], "--node", "observer", "--ros-args", *a["observer"],
            "--node", "controller", "--ros-args", *a["controller"]]
    _, specs = parse_site_args(argv)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    try:
        build_site(specs, nodes, context=ctx)
        yield ctx, {n.get_name(): n for n in nodes}
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_composed_nodes_have_the_separate_process_names_and_parameters(site):
    _, nodes = site
    assert {n.get_fully_qualified_name() for n in nodes.values()} == {
        "/master/device", "/master/observer", "/master/controller"}
    dev, obs, ctl = nodes["device"], nodes["observer"], nodes["controller"]
    val = lambda node, name: node.get_parameter(name).value
    # device: config/nodes/device_master.yaml (keyed /master/device) + the scenario's joint fit (-p)
    assert val(dev, "role") == "master"
    # the 2-DOF Phantom's physical joints 1 and 3 (joint 2 locked), as the model names them
    assert list(val(dev, "joint_names")) == ["joint1", "joint3"]
    assert list(val(dev, "torque_limits")) == [1.0, 1.0]
    assert list(val(dev, "damping")) == [0.005, 0.005]
    assert val(dev, "watchdog_timeout_s") == 0.05
    # observer: -p role / scenario only
    assert val(obs, "role") == "master" and val(obs, "scenario") == SCENARIO
    # controller: config/nodes/controller_master.yaml, its scenario overridden by -p
    assert val(ctl, "role") == "master" and val(ctl, "scenario") == SCENARIO
    assert val(ctl, "max_packet_age_s") == 0.0
    # each node's -p stays its own: nothing leaked to the other nodes of the process
    assert not dev.has_parameter("scenario")
    assert not obs.has_parameter("joint_names") and not ctl.has_parameter("joint_names")
    # the observer's state names follow the joints too (q1, q3; Te1, Te3)
    x0 = obs.describe_parameter("x0").description
    assert "q1, q3, qd1, qd3" in x0 and "Te1, Te3" in x0, x0


def test_composed_site_exchange(site):
    ctx, nodes = site
    h = rclpy.create_node("harness", context=ctx)
    got = {"joint_states": [], "estimate": [], "torque_cmd": [], "hw/torque": []}
    for topic, typ in (("joint_states", JointState), ("estimate", EstimateMsg), ("torque_cmd", JointState),
                       ("hw/torque", JointState)):
        h.create_subscription(typ, f"/master/{topic}", got[topic].append, 10)
    enc = h.create_publisher(JointState, "/master/hw/encoder", 10)
    ex = make_executor("events", context=ctx)
    for n in [*nodes.values(), h]:
        ex.add_node(n)

    def spin_until(cond, timeout=10.0):
        t_end = time.monotonic() + timeout
        while not cond() and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
        return cond()

    try:
        assert spin_until(lambda: enc.get_subscription_count() > 0
                          and all(h.count_publishers(f"/master/{t}") > 0 for t in got))
        # stamps from the system clock, the realtime nodes' own clock: the gates reject stamps
        # off their clock (a fixed 1 s stamp would be stale)
        sent = []
        for k in range(5):
            msg = JointState()
            sent.append(max(time.time_ns(), sent[-1] + 1_000_000 if sent else 0))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(sent[-1], 1_000_000_000)
            msg.name = ["joint1", "joint3"]
            msg.position = [0.1, -0.2]
            enc.publish(msg)
            assert spin_until(lambda: len(got["hw/torque"]) > k), {t: len(v) for t, v in got.items()}
        assert all(len(v) == 5 for v in got.values()), {t: len(v) for t, v in got.items()}
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in got["hw/torque"]]
        assert stamps == sent
        assert all(len(m.effort) == 2 and all(math.isfinite(x) for x in m.effort) for m in got["hw/torque"])
        assert list(got["joint_states"][0].position) == [0.1, -0.2]
        # every JointState of the chain names the physical joints, the command to the device too
        for topic in ("joint_states", "torque_cmd", "hw/torque"):
            assert {tuple(m.name) for m in got[topic]} == {("joint1", "joint3")}, topic
    finally:
        ex.shutdown()
        h.destroy_node()


def _domain_processes(domain: str) -> list[int]:
    return domain_processes(domain)


@pytest.mark.skipif(not shutil.which("site", path=str(ROOT / ".venv" / "bin")),
                    reason="site console script not installed (bash scripts/setup.sh)")
def test_run_all_composed_realtime_stops_cleanly(tmp_path):
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = domain = str(200 + os.getpid() % 30)      # a graph of its own (not run_all's 100-199)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), SCENARIO, "--realtime", "--composed",
                           "--duration", "3", "--bag-dir", str(tmp_path), "--session", "s"],
                          env=env, capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    started = dict(re.findall(r"\[run_all\] started (\S+) \(pid (\d+)\)", out))
    assert sorted(started) == sorted(["recorder", "delay_relay", "master/site", "slave/site", "phantom_sim"]), out[-2000:]
    assert "all 9 nodes up; running 3 s" in out
    assert "all processes stopped cleanly" in out
    for bad in ("Traceback", "FATAL", "context is invalid"):
        assert bad not in out, out[-4000:]
    t_end = time.monotonic() + 2.0
    while _domain_processes(domain) and time.monotonic() < t_end:
        time.sleep(0.1)
    assert _domain_processes(domain) == [], "orphan processes"
    meta = (tmp_path / "s" / "metadata.yaml").read_text()
    for topic in ("/master/estimate", "/master/torque_cmd", "/slave/hw/torque", "/slave/inbound", "/master/inbound"):
        assert f"name: {topic}\n" in meta, topic                # the composed sites ran end to end


def test_run_nodes_events_stops_on_sigint_and_destroys_every_node():
    """The composed entry point's stop: SIGINT only ends the spin_once loop (no callback on a dead
    context), then every node is destroyed and the context shut down; the handler is restored."""
    import signal

    from rclpy.node import Node

    from eaob_teleop.nodes.runtime import run_nodes

    made, destroyed, ticks = [], [], []
    before = signal.getsignal(signal.SIGINT)

    class _N(Node):
        def __init__(self, name):
            super().__init__(name)
            self.pub = self.create_publisher(JointState, "x", 10)
            self.create_timer(0.001, self._tick)
            made.append(self)

        def _tick(self):
            ticks.append(1)
            self.pub.publish(JointState())       # would fail on a shut-down context
            if len(ticks) == 20:
                os.kill(os.getpid(), signal.SIGINT)

        def destroy_node(self):
            destroyed.append(self.get_name())
            super().destroy_node()

    run_nodes(lambda nodes: nodes.extend([_N("a"), _N("b")]), args=[], executor="events")
    assert len(made) == 2 and sorted(destroyed) == ["a", "b"]
    assert not rclpy.ok()
    assert signal.getsignal(signal.SIGINT) is before


def test_a_lockstep_site_shares_one_clock_subscription():
    """In lockstep (use_sim_time) the site's three nodes take /clock through one subscription,
    and every one of their clocks follows each /clock published."""
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    a = {k: [*v, "-p", "use_sim_time:=true"] for k, v in script_args("master").items()}
    _, specs = parse_site_args(["--node", "device", *a["device"], "--node", "observer", *a["observer"],
                                "--node", "controller", *a["controller"]])
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    try:
        build_site(specs, nodes, context=ctx)
        probe = rclpy.create_node("clock_probe", context=ctx)
        nodes.append(probe)
        ex = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        site_nodes = nodes[:3]
        subs = [n for n in site_nodes if n._time_source._clock_sub is not None]
        assert len(subs) == 1, "one /clock subscription for the site"
        assert sum(1 for i in probe.get_subscriptions_info_by_topic("/clock")
                   if i.node_name in ("device", "observer", "controller")) <= 1
        pub = probe.create_publisher(Clock, "/clock", 10)
        for t_ns in (5_000_000, 7_000_000):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
            t_end = time.monotonic() + 10.0
            while any(n.get_clock().now().nanoseconds != t_ns for n in site_nodes):
                pub.publish(msg)
                ex.spin_once(timeout_sec=0.05)
                assert time.monotonic() < t_end, [n.get_clock().now().nanoseconds for n in site_nodes]
        ex.shutdown()
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
