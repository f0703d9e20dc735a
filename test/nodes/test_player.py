"""BagPlayer / ``eaob-replay play``: every message republished byte for byte with the bag's timing
and QoS; filters, start offset, remaps, /clock, loops, skipped types, Ctrl-C, the recorder's
sample bag and a third-party (rosbags) MCAP without metadata.yaml.

The player runs in a thread with its own rclpy Context; a listener node in another Context spins
in the test's thread. Timing is taken from the DDS receive stamps (``received_timestamp``), so
it measures when the messages arrived, not when this busy test process got round to them.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from eaob_teleop.bag import BagReader, BagWriter
from eaob_teleop.replay.playback import PlayOptions
from eaob_teleop.nodes.player import message_class, play_bag

ROOT = Path(__file__).resolve().parents[2]
T0 = 1_700_000_000_000_000_000           # bag start, ns (an epoch time, as a live recording)
N_JS, DT_JS = 200, 5_000_000             # JointState at 200 Hz for 1 s
N_STATUS, DT_STATUS = 10, 100_000_000    # String at 10 Hz
N_LOAD = 20                              # best-effort Float64 at 20 Hz
N_CLOCK = 100                            # the recorded /clock (sim time from 0) at 100 Hz
JS_SPAN_S = (N_JS - 1) * DT_JS * 1e-9    # 0.995 s from the first JointState to the last

REL = {"reliability": "reliable", "durability": "volatile", "history": "keep_last",
       "depth": 1000}
LATCHED = {"reliability": "reliable", "durability": "transient_local", "history": "keep_last",
           "depth": 1}
BE = {"reliability": "best_effort", "durability": "volatile", "history": "keep_last",
      "depth": 10}
# keep_all: the DDS reader (a C++ thread, no GIL) keeps and acknowledges every sample however far
# this Python listener falls behind, so a reliable writer's keep_last history never overflows
RELIABLE_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_ALL)
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A 1 s session: JointState 200 Hz, String 10 Hz, a latched String, a best-effort
    Float64, a recorded /clock, a type not installed here and one with another type hash."""
    path = tmp_path_factory.mktemp("player") / "session"
    with BagWriter(path) as w:
        w.add_topic("/desc", "std_msgs/msg/String", LATCHED)
        w.add_topic("/m/js", "sensor_msgs/msg/JointState", REL)
        w.add_topic("/status", "std_msgs/msg/String", REL)
        w.add_topic("/load", "std_msgs/msg/Float64", BE)
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", REL)
        w.add_topic("/fake", "not_installed_msgs/msg/Thing", REL, definition="int32 x\n",
                    type_hash="")
        w.add_topic("/odd", "std_msgs/msg/String", REL, type_hash="RIHS01_" + "0" * 64)
        events = [(T0, "/desc", {"data": "<robot name='phantom'/>"})]
        for k in range(N_JS):
            t = T0 + k * DT_JS
            events.append((t, "/m/js", {
                "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}},
                "name": ["j1", "j3"], "position": [0.001 * k, -0.002 * k],
                "velocity": [float(k), 0.5]}))
            if k % 20 == 0:
                events.append((t, "/status", {"data": f"status {k // 20}"}))
            if k % 10 == 0:
                events.append((t, "/load", {"data": 0.25 * k}))
            if k % 2 == 0:
                events.append((t, "/clock", {"clock": {"sec": 0, "nanosec": k * DT_JS}}))
            if k % 50 == 0:
                events.append((t, "/fake", b"\x00\x01\x00\x00" + k.to_bytes(4, "little")))
                events.append((t, "/odd", {"data": "other definition"}))
        for t, topic, msg in sorted(events, key=lambda e: e[0]):
            w.write(topic, t, msg)
    return path


def _raw(bag_path, topic):
    with BagReader(bag_path) as r:
        return [(m.t_ns, m.data) for m in r.messages(topic)]


class Listener:
    """Raw subscriptions in a private Context: per topic ``[(received ns, bytes), ...]``."""

    def __init__(self, specs):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("listener", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.got = {}
        for topic, (cls, qos) in specs.items():
            self.add(topic, cls, qos)

    def add(self, topic, cls, qos, key=None):
        key = key or topic
        self.got[key] = []
        self.node.create_subscription(
            cls, topic, lambda d, info, k=key: self.got[k].append(
                (info["received_timestamp"], bytes(d))), qos, raw=True)

    def counts(self):
        return {k: len(v) for k, v in self.got.items()}

    def close(self):
        self.node.destroy_node()
        self.ctx.try_shutdown()


def play(bag_path, options, specs, *, during=None, stop=None, timeout=20.0):
    """Play in a thread (publishers matched to the listener before the first message), spin the
    listener until the player is done and the last messages are taken; ``(report, got)``."""
    lis = Listener(specs)
    out = {}

    def ready(player):  # every listened topic matched, so nothing is lost to discovery
        out["qos"] = {t: p.qos_profile for t, p in player.publishers.items()}
        pubs = [p for t, p in player.publishers.items() if t in specs]
        deadline = time.monotonic() + 10
        while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)

    def run():
        try:
            out["report"] = play_bag(bag_path, options, on_ready=ready, stop=stop)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            out["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    try:
        th.start()
        deadline = time.monotonic() + timeout
        quiet_since = None
        while time.monotonic() < deadline:
            before = sum(lis.counts().values())
            lis.ex.spin_once(timeout_sec=0.01)
            if during is not None:
                during(lis)
            if th.is_alive():
                continue
            if sum(lis.counts().values()) != before:
                quiet_since = None
            elif quiet_since is None:
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since > 0.3:
                break
        th.join(5)
        if "error" in out:
            raise out["error"]
        assert "report" in out, "player did not finish"
        out["report"].qos = out["qos"]          # the publishers' QoS, for the tests
        return out["report"], lis.got
    finally:
        lis.close()


SPECS = {"/m/js": (JointState, RELIABLE_QOS), "/status": (String, RELIABLE_QOS),
         "/desc": (String, LATCHED_QOS), "/load": (Float64, BE_QOS),
         "/clock": (Clock, RELIABLE_QOS), "/odd": (String, RELIABLE_QOS)}


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_every_message_republished_byte_for_byte_with_the_bag_timing(bag, rate):
    late = {}

    def join_late(lis):  # a late subscriber still gets the latched /desc (transient local)
        if "late_desc" not in lis.got and len(lis.got["/m/js"]) >= N_JS // 2:
            lis.add("/desc", String, LATCHED_QOS, key="late_desc")
            late["joined_at_js"] = len(lis.got["/m/js"])

    rep, got = play(bag, PlayOptions(rate=rate, delay_s=0.0), SPECS, during=join_late)
    t = np.array([r for r, _ in got["/m/js"]], dtype=np.int64) * 1e-9
    expected = JS_SPAN_S / rate
    span = t[-1] - t[0] if len(t) else 0.0
    # arrival minus due time, relative to its median (a late first message shifts nothing)
    offset = t - np.arange(len(t)) * DT_JS * 1e-9 / rate
    offset -= np.median(offset) if len(t) else 0.0
    print(f"rate {rate}: received {dict((k, len(v)) for k, v in got.items())}; arrival span "
          f"{span:.4f} s (bag/rate {expected:.4f}), player wall {rep.wall_s:.4f} s, p90 |offset| "
          f"{np.percentile(np.abs(offset), 90) * 1e3 if len(t) else float('nan'):.2f} ms, "
          f"lateness max {rep.max_late_s * 1e3:.2f} ms mean {rep.mean_late_s * 1e3:.3f} ms")
    for topic in ("/m/js", "/status", "/desc", "/clock"):       # reliable: exact, same bytes
        assert [d for _, d in got[topic]] == [d for _, d in _raw(bag, topic)], topic
    assert len(got["/m/js"]) == N_JS and len(got["/status"]) == N_STATUS
    assert len(got["/clock"]) == N_CLOCK and len(got["/desc"]) == 1
    assert late["joined_at_js"] >= N_JS // 2 and len(got["late_desc"]) == 1
    assert got["late_desc"][0][1] == got["/desc"][0][1]
    assert 0.8 * N_LOAD <= len(got["/load"]) <= N_LOAD            # best effort: at most lost
    assert got["/odd"] == []                                     # other type hash: skipped
    assert rep.published == {"/desc": 1, "/m/js": N_JS, "/status": N_STATUS, "/load": N_LOAD,
                             "/clock": N_CLOCK}
    assert rep.skipped == {"/fake": 4, "/odd": 4}
    assert "cannot be imported" in rep.skipped_reason["/fake"]
    assert "hash" in rep.skipped_reason["/odd"]
    assert rep.passes == 1 and not rep.interrupted
    # each topic published with the QoS recorded in the bag
    assert rep.qos["/m/js"].depth == 1000 and rep.qos["/load"].depth == 10
    assert rep.qos["/load"].reliability == ReliabilityPolicy.BEST_EFFORT
    assert rep.qos["/m/js"].reliability == ReliabilityPolicy.RELIABLE
    assert rep.qos["/desc"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert rep.qos["/status"].durability == DurabilityPolicy.VOLATILE
    # timing: arrival span of the 200 Hz topic within 15 % of the bag's span / rate
    assert abs(span - expected) <= 0.15 * expected
    assert abs(rep.wall_s - expected) <= 0.15 * expected
    # every message near its due time, not only the ends (no drift; bursts only under load)
    assert abs(offset[N_JS // 2]) <= 0.15 * expected
    assert np.percentile(np.abs(offset), 90) <= 0.15 * expected
    assert rep.max_late_s >= 0.0 and rep.mean_late_s <= rep.max_late_s


def test_topics_and_exclude_filter_the_topics(bag):
    specs = {k: SPECS[k] for k in ("/m/js", "/status", "/desc")}
    rep, got = play(bag, PlayOptions(rate=10.0, delay_s=0.0, topics=("/m/js", "/desc")), specs)
    assert {k: len(v) for k, v in got.items()} == {"/m/js": N_JS, "/status": 0, "/desc": 1}
    assert rep.published == {"/desc": 1, "/m/js": N_JS} and rep.skipped == {}
    rep, got = play(bag, PlayOptions(rate=10.0, delay_s=0.0, exclude=("/m/js", "/fake")), specs)
    assert {k: len(v) for k, v in got.items()} == {"/m/js": 0, "/status": N_STATUS, "/desc": 1}
    assert "/m/js" not in rep.published and rep.published["/status"] == N_STATUS
    assert rep.skipped == {"/odd": 4}


def test_start_skips_exactly_the_messages_before_the_offset(bag):
    specs = {k: SPECS[k] for k in ("/m/js", "/status", "/desc")}
    rep, got = play(bag, PlayOptions(rate=5.0, delay_s=0.0, start_s=0.5), specs)
    js = [d for t, d in _raw(bag, "/m/js") if t >= T0 + 500_000_000]
    assert len(js) == 100
    assert [d for _, d in got["/m/js"]] == js                   # k = 100 .. 199, in order
    assert [d for _, d in got["/status"]] == [d for t, d in _raw(bag, "/status")][5:]
    assert got["/desc"] == []                                    # logged at t0, before 0.5 s
    assert rep.published == {"/desc": 0, "/m/js": 100, "/status": 5, "/load": 10,
                             "/clock": 50}
    # the first message after the offset is due at once, the last (0.495 s later) at 0.099 s
    assert rep.wall_s == pytest.approx(0.495 / 5.0, abs=0.05)


def test_remap_publishes_on_the_new_name(bag):
    specs = {"/m/js": SPECS["/m/js"], "/replayed/js": (JointState, RELIABLE_QOS)}
    rep, got = play(bag, PlayOptions(rate=10.0, delay_s=0.0, topics=("/m/js",),
                                     remaps=(("/m/js", "/replayed/js"),)), specs)
    assert len(got["/replayed/js"]) == N_JS and got["/m/js"] == []
    assert [d for _, d in got["/replayed/js"]] == [d for _, d in _raw(bag, "/m/js")]
    assert rep.published == {"/replayed/js": N_JS}


def test_clock_publishes_bag_time_and_not_the_recorded_clock(bag):
    specs = {"/clock": (Clock, RELIABLE_QOS), "/m/js": SPECS["/m/js"]}
    hz = 100.0
    rep, got = play(bag, PlayOptions(rate=1.0, delay_s=0.0, clock_hz=hz), specs)
    stamps = []
    for _, data in got["/clock"]:
        c = deserialize_message(data, Clock).clock
        stamps.append(c.sec * 10**9 + c.nanosec)
    stamps = np.array(stamps, dtype=np.int64)
    print(f"/clock: {len(stamps)} messages, {(stamps[0] - T0) * 1e-9:.4f} .. "
          f"{(stamps[-1] - T0) * 1e-9:.4f} s of bag time; player sent {rep.clock_published}")
    assert len(got["/m/js"]) == N_JS
    assert "/clock" not in rep.published                         # the recorded one: left out
    assert len(stamps) == rep.clock_published
    # ~100 Hz over the 0.995 s pass (each tick due at a fixed period; a late one resyncs)
    assert 0.7 * hz * JS_SPAN_S <= len(stamps) <= hz * JS_SPAN_S + 2
    assert stamps[0] == T0                                       # first tick at the pass start
    assert np.all(stamps >= T0) and np.all(stamps <= T0 + N_JS * DT_JS)   # bag time range
    assert np.all(np.diff(stamps) > 0)                           # monotonic within a pass
    assert stamps[-1] - T0 >= 0.8 * JS_SPAN_S * 1e9              # it kept pace to the end


def test_loop_count_plays_the_bag_twice_and_loop_stops_on_request(bag):
    specs = {"/m/js": SPECS["/m/js"]}
    rep, got = play(bag, PlayOptions(rate=10.0, delay_s=0.0, loops=2, topics=("/m/js",)),
                    specs)
    once = [d for _, d in _raw(bag, "/m/js")]
    assert [d for _, d in got["/m/js"]] == once + once
    assert rep.passes == 2 and rep.published == {"/m/js": 2 * N_JS}
    # --loop (forever): stop once 2.5 passes have arrived
    stop = threading.Event()

    def stopper(lis):
        if len(lis.got["/m/js"]) >= 2.5 * N_JS:
            stop.set()

    rep, got = play(bag, PlayOptions(rate=10.0, delay_s=0.0, loops=0, topics=("/m/js",)),
                    specs, during=stopper, stop=stop)
    assert rep.interrupted and rep.passes >= 3
    assert len(got["/m/js"]) == rep.published["/m/js"] >= 2.5 * N_JS
    assert [d for _, d in got["/m/js"]][2 * N_JS:2 * N_JS + 10] == once[:10]


def test_third_party_rosbag2_mcap_without_metadata(tmp_path):
    """A bag written by rosbags' rosbag2 writer (another implementation), its metadata.yaml
    removed, played from the directory; the QoS of an MCAP without QoS is rclpy's default."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    S = ts.types["std_msgs/msg/String"]
    path = tmp_path / "foreign"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for k in range(30):
            w.write(conn, 5 * 10**9 + k * 10**7,
                    ts.serialize_cdr(S(data=f"hello {k}"), "std_msgs/msg/String"))
    (path / "metadata.yaml").unlink()
    rep, got = play(path, PlayOptions(rate=2.0, delay_s=0.0), {"/chatter": (String,
                                                                            RELIABLE_QOS)})
    assert [deserialize_message(d, String).data for _, d in got["/chatter"]] == [
        f"hello {k}" for k in range(30)]
    assert rep.published == {"/chatter": 30}
    assert rep.wall_s == pytest.approx(0.29 / 2.0, abs=0.05)


def test_sample_bag_from_the_recorder_plays_with_its_counts():
    """bags/sample/ (recorded by scripts/record_sample.sh): two 1 kHz topics and three slow ones
    at rate 10 (faster than this loaded process can publish: the player falls behind and catches
    up), counts as in metadata.yaml, bytes as in the bag, and never faster than the bag / 10."""
    sample = ROOT / "bags" / "sample"
    if not (sample / "metadata.yaml").is_file():
        pytest.skip("bags/sample/ (a recorded session) is not in the repository yet")
    info = yaml.safe_load((sample / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
             for t in info["topics_with_message_count"]}
    wanted = [t for t in ("/master/joint_states", "/slave/estimate", "/relay/stats",
                          "/master/ready", "/diagnostics") if counts.get(t)]
    if "/master/joint_states" not in wanted:
        pytest.skip(f"bags/sample/ has no /master/joint_states (topics: {list(counts)})")
    duration_s = info["duration"]["nanoseconds"] * 1e-9
    rate = 10.0
    specs = {t: (message_class(types[t]), RELIABLE_QOS) for t in wanted}
    rep, got = play(sample, PlayOptions(rate=rate, delay_s=0.0, topics=tuple(wanted)), specs,
                    timeout=60.0)
    print(f"bags/sample: {duration_s:.2f} s at rate {rate:.2f}: {rep.published}, "
          f"wall {rep.wall_s:.2f} s, lateness max {rep.max_late_s * 1e3:.1f} ms")
    assert rep.published == {t: counts[t] for t in wanted}
    assert {t: len(v) for t, v in got.items()} == {t: counts[t] for t in wanted}
    with BagReader(sample) as r:
        assert [d for _, d in got["/master/joint_states"]] == [
            m.data for m in r.messages("/master/joint_states")]
    # the schedule holds it back to the bag's timing / rate at the most (it may be later)
    assert rep.wall_s >= 0.95 * duration_s / rate


def _cli(*args, **kwargs):
    env = dict(os.environ, MPLBACKEND="Agg")
    # SIGINT at its default in the child, as from a terminal, however this test run was started
    return subprocess.Popen([sys.executable, "-m", "eaob_teleop.cli.replay", "play", *args],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            **kwargs)


def _dispatcher_complete():
    import importlib.util
    return all(importlib.util.find_spec(f"eaob_teleop.cli._replay_{n}") is not None
               for n in ("play", "estimate", "repair"))


@pytest.mark.skipif(not _dispatcher_complete(), reason="eaob-replay's dispatcher imports every "
                    "subcommand module; _replay_estimate / _replay_repair are not in yet")
def test_cli_plays_and_ctrl_c_stops_with_exit_130_and_a_report(bag):
    proc = _cli(str(bag), "--loop", "--rate", "5", "--delay", "0")
    listener = Listener({"/m/js": (JointState, RELIABLE_QOS)})
    try:
        deadline = time.monotonic() + 30
        while len(listener.got["/m/js"]) < N_JS and time.monotonic() < deadline \
                and proc.poll() is None:
            listener.ex.spin_once(timeout_sec=0.05)
        assert len(listener.got["/m/js"]) >= N_JS        # a full pass arrived: it is looping
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        listener.close()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert "interrupted:" in out and "/m/js" in out and "NOT published" in out
