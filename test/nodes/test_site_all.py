"""The whole graph composed (`site` with every node kind; run_all.sh --composed all|split,
eaob-bench graph --config all|split): argument handling, and an all-in-one-process realtime run
whose bag holds exactly what every publisher counted, from the first sample on (phantom_sim waits
for the recorder itself: realtime_wait_graph). No timing assertions: the figures depend on the
machine and its load."""

import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from eaob_teleop import bench
from eaob_teleop.launch import graph_processes
from eaob_teleop.bag.reader import BagReader
from eaob_teleop.nodes.runtime import make_executor
from eaob_teleop.nodes.phantom_sim import _LAT_BIN_NS, _LAT_BINS, latency_summary
from eaob_teleop.nodes.site import KINDS, build_site, parse_cpus, parse_site_args

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "thesis_5_4_3"
ALL_NODES = {"/recorder", "/delay_relay", "/phantom_sim",
             *(f"/{s}/{k}" for s in ("master", "slave") for k in ("device", "observer", "controller"))}


def test_kinds_and_cpus_option():
    assert set(KINDS) == {"device", "observer", "controller", "phantom_sim", "delay_relay", "recorder"}
    assert parse_cpus(["--cpus", "0,1", "--ros-args", "--log-level", "warn"]) == (
        ["--ros-args", "--log-level", "warn"], {0, 1})
    assert parse_cpus(["--ros-args"]) == (["--ros-args"], None)
    for bad in (["--cpus"], ["--cpus", "x"], ["--cpus", ","], ["--cpus", "-1"]):
        with pytest.raises(ValueError):
            parse_cpus(bad)
    head, specs = parse_site_args(["--cpus", "1", "--node", "recorder", "-p", "bag_dir:=b",
                                   "--node", "delay_relay", "--ros-args", "-p", "scenario:=x"])
    assert parse_cpus(head) == ([], {1})
    assert specs == [("recorder", ["-p", "bag_dir:=b"]), ("delay_relay", ["-p", "scenario:=x"])]


def test_site_rejects_a_bad_cpus_list():
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    site = shutil.which("site", path=str(ROOT / ".venv" / "bin"))
    if site is None:
        pytest.skip("site console script not installed (bash scripts/setup.sh)")
    proc = subprocess.run([site, "--cpus", "x", "--node", "recorder"], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "--cpus x" in proc.stderr and "usage:" in proc.stderr


def test_graph_configs():
    assert bench.graph_configs("both") == ("separate", "composed")
    assert bench.graph_configs("every") == ("separate", "composed", "all", "split")
    assert bench.graph_configs("all,split,all") == ("all", "split")
    with pytest.raises(ValueError):
        bench.graph_configs("bogus")


def test_graph_commands_all_and_split(tmp_path):
    cfg = ROOT / "config" / "nodes"
    (name, fqs, argv), = graph_processes("all", SCENARIO, bag_dir=str(tmp_path), session="s", max_steps=100,
                                         config_dir=cfg)
    assert name == "all" and argv[0] == "site" and set(fqs) == ALL_NODES
    head, specs = parse_site_args(argv[1:])
    assert head == [] and [k for k, _ in specs] == [
        "recorder", "delay_relay", "device", "observer", "controller", "device", "observer", "controller",
        "phantom_sim"]
    sim_args = specs[-1][1]
    for p in ("realtime_wait_graph:=true", "lockstep_wait_recorder:=true", "max_steps:=100"):
        assert p in sim_args
    split = graph_processes("split", SCENARIO, bag_dir=str(tmp_path), session="s", max_steps=100, config_dir=cfg)
    assert [n for n, _, _ in split] == ["recorder+relay", "sim+sites"]
    assert set(split[0][1]) == {"/recorder", "/delay_relay"} and set(split[1][1]) == ALL_NODES - set(split[0][1])
    pins = [parse_cpus(parse_site_args(a[1:])[0])[1] for _, _, a in split]
    assert pins == ([{1}, {0}] if len(os.sched_getaffinity(0)) >= 2 else [None, None])
    # every node gets the very arguments of its separate process (bench "separate" = run_all.sh)
    sep = {fq: list(argv) for _, (fq,), argv in graph_processes("separate", SCENARIO, bag_dir=str(tmp_path),
                                                                 session="s", max_steps=100, config_dir=cfg)}
    for kind, args in specs[1:-1]:
        ns = next(a.split(":=")[1] for a in args if a.startswith("__ns:=")) if kind != "delay_relay" else ""
        assert sep[f"{ns}/{kind}"] == [kind, "--ros-args", *args]


def test_latency_summary():
    h = np.zeros(_LAT_BINS, dtype=np.int64)
    assert latency_summary(h)["n"] == 0 and math.isnan(latency_summary(h)["p99_us"])
    h[10] = 98                               # 50-55 us
    h[40] = 1                                # 200-205 us
    h[_LAT_BINS - 1] = 1                     # everything beyond the last edge
    s = latency_summary(h)
    edge = lambda i: (i + 1) * _LAT_BIN_NS / 1e3  # noqa: E731
    assert s == {"n": 100, "p50_us": edge(10), "p99_us": edge(40), "max_us": edge(_LAT_BINS - 1)}


def test_all_nodes_in_one_process_record_every_message(tmp_path):
    """Every node on one EventsExecutor, realtime: the recorder's per-topic counts equal the
    publishers' own counters, the encoder stream is complete from sample 0, and the simulator
    measured a latency for every torque it received."""
    steps = 400
    cfg = ROOT / "config" / "nodes"
    (_, _, argv), = graph_processes("all", SCENARIO, bag_dir=str(tmp_path), session="s", max_steps=steps,
                                    config_dir=cfg)
    _, specs = parse_site_args(argv[1:])
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    try:
        build_site(specs, nodes, context=ctx)
        by = {n.get_fully_qualified_name(): n for n in nodes}
        assert set(by) == ALL_NODES
        rec, relay, sim = by["/recorder"], by["/delay_relay"], by["/phantom_sim"]
        ex = make_executor("events", context=ctx)
        for n in nodes:
            ex.add_node(n)
        t_end = time.monotonic() + 120
        while not sim.finished and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        assert sim.finished and sim.counts["steps"] == steps
        t_end = time.monotonic() + 2.0          # drain what is still queued
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        counts = rec.counts
        ctl = {s: by[f"/{s}/controller"] for s in ("master", "slave")}
        for s in ("master", "slave"):
            assert counts[f"/{s}/hw/encoder"] == counts[f"/{s}/truth"] == steps
            assert counts[f"/{s}/torque_cmd"] == ctl[s].counts["torques"] > 0
            assert counts[f"/{s}/outbound"] == ctl[s].counts["packets_sent"] > 0
            assert counts[f"/{s}/hw/torque"] == int(sim._lat_hist[s].sum()) > 0
            assert counts[f"/{s}/estimate"] == by[f"/{s}/observer"].gate.accepted
        for direction, dst in (("master_to_slave", "slave"), ("slave_to_master", "master")):
            assert counts[f"/{dst}/inbound"] == relay.channels[direction].stats.delivered > 0
    finally:
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    bag = BagReader(tmp_path / "s")
    stamps = [m.msg.header.stamp for m in bag.decoded_messages("/master/hw/encoder")]
    ns = [st.sec * 1_000_000_000 + st.nanosec for st in stamps]
    assert len(ns) == steps and ns == sorted(ns)      # from the first sample, in order


def test_every_node_names_its_diagnostics_by_its_full_name(tmp_path):
    """Each node's /diagnostics status is named by its fully qualified name, the one
    `ros2 node list` shows, also under a remapped node name (the recorder was "recorder")."""
    from diagnostic_msgs.msg import DiagnosticArray

    cfg = ROOT / "config" / "nodes"
    (_, _, argv), = graph_processes("all", SCENARIO, bag_dir=str(tmp_path), session="s", max_steps=100,
                                    config_dir=cfg)
    _, specs = parse_site_args(argv[1:])
    renamed = {"recorder": "rec_b", "observer": "observer_b"}      # the first of each kind
    done: set = set()
    out = []
    for kind, args in specs:
        if kind in renamed and kind not in done:
            args = [*args, "-r", f"__node:={renamed[kind]}"]
            done.add(kind)
        out.append((kind, args))
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    nodes: list = []
    try:
        build_site(out, nodes, context=ctx)
        names = {n.get_fully_qualified_name() for n in nodes}
        assert "/rec_b" in names and "/master/observer_b" in names and len(names) == len(nodes)
        listener = rclpy.create_node("_diag_listener", context=ctx)
        seen: set = set()
        listener.create_subscription(DiagnosticArray, "/diagnostics",
                                     lambda m: seen.update(st.name for st in m.status), 100)
        ex = make_executor("events", context=ctx)
        for n in [*nodes, listener]:
            ex.add_node(n)
        t_end = time.monotonic() + 15.0
        while not names <= seen and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        assert names <= seen, sorted(names - seen)
        assert seen <= names, sorted(seen - names)
        listener.destroy_node()
    finally:
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.skipif(not shutil.which("site", path=str(ROOT / ".venv" / "bin")),
                    reason="site console script not installed (bash scripts/setup.sh)")
@pytest.mark.parametrize("how,processes", [("all", ["all"]), ("split", ["recorder+relay", "sim+sites"])])
def test_run_all_composed_graph_stops_cleanly(tmp_path, how, processes):
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)     # a graph of its own (as test_site_composed)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), SCENARIO, "--realtime", "--composed", how,
                           "--duration", "3", "--bag-dir", str(tmp_path), "--session", "s"],
                          env=env, capture_output=True, text=True, timeout=180)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert f"composed {how}" in out
    started = dict(re.findall(r"\[run_all\] started (\S+) \(pid (\d+)\)", out))
    assert sorted(started) == sorted(processes), out[-2000:]
    if how == "split" and (os.cpu_count() or 1) >= 2:
        assert "site --cpus 1 --node recorder" in out and "site --cpus 0 --node device" in out
    assert "all 9 nodes up; running 3 s" in out
    assert "all processes stopped cleanly" in out
    for bad in ("Traceback", "FATAL", "context is invalid"):
        assert bad not in out, out[-4000:]
    counts = BagReader(tmp_path / "s").counts
    for topic in ("/master/hw/encoder", "/slave/truth", "/master/torque_cmd", "/slave/hw/torque",
                  "/slave/inbound", "/master/inbound", "/relay/stats"):
        assert counts.get(topic, 0) > 0, topic                # the graph ran end to end
    assert (tmp_path / "s" / "scenario.yaml").is_file()
