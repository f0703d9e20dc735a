"""The recorder on a full disk, and what it counts.

A 512 KiB tmpfs (mounted by the test, always unmounted) takes the bag while a helper node in the
same context floods two JointState topics (reliable, depth 1000, published in batches the
recorder keeps up with: DDS loses nothing). When the disk is full:

- the recorder stops recording and its node keeps running: its diagnostics timer publishes
  ERROR "recording stopped: ...", another node on the same executor still gets every message;
- it logged the failure once (one line naming the bag file and the errno text);
- every published message is either in the bag or counted as dropped, per topic;
- the bag on the tmpfs is finished (summary, metadata.yaml with the loss counts: BagWriter's
  space reserve makes room for it) and holds exactly the counted messages, the first ones
  published, in order.

Both executors (the EventsExecutor the recorder runs on, the SingleThreadedExecutor), since the
recorder reads each message's info, which the two pass differently. A second test makes DDS drop
messages before the recorder sees them (the subscriber queue overflows while nobody spins) and
checks that they are counted from the publication sequence gaps.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from eaob_teleop.bag import BagIncompleteError, BagReader  # noqa: E402
from eaob_teleop.nodes.runtime import make_executor  # noqa: E402
from eaob_teleop.nodes.recorder import RecorderNode  # noqa: E402

TOPICS = ("/flood/a", "/flood/b")
BATCH = 20            # messages per topic published before waiting for the recorder
AFTER_STOP = 200      # messages per topic published once recording stopped
MAX_PER_TOPIC = 5000  # ~2 MB per topic: far more than the disk holds
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
KEY = "eaob_teleop.recorder."


@pytest.fixture
def small_disk(tmpfs):
    """A 512 KiB tmpfs (test/conftest.py ``tmpfs``: always unmounted and removed)."""
    return tmpfs("512k")


def _spin_until(ex, cond, timeout_s: float = 20.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            return False
        ex.spin_once(timeout_sec=0.01)
    return True


@pytest.mark.parametrize("executor", ["events", "single"])
def test_full_disk_stops_recording_cleanly_and_counts_every_message(small_disk, executor, capfd):
    t_start = time.monotonic()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    rec = pub_node = bystander = ex = None
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            Parameter("bag_dir", value=str(small_disk)), Parameter("session", value="s"),
            Parameter("topics", value=list(TOPICS)), Parameter("chunk_interval_s", value=0.02),
            Parameter("discovery_period_s", value=0.05)])
        pub_node = rclpy.create_node("flood_talker", context=ctx)
        pubs = {t: pub_node.create_publisher(JointState, t, RELIABLE) for t in TOPICS}
        bystander = rclpy.create_node("bystander", context=ctx)
        heard: list[int] = []
        diags: list[DiagnosticStatus] = []
        bystander.create_subscription(JointState, TOPICS[0],
                                      lambda m: heard.append(int(m.name[0])), RELIABLE)

        def on_diag(msg):
            diags.extend(s for s in msg.status if s.name == "/recorder")
        bystander.create_subscription(DiagnosticArray, "/diagnostics", on_diag, RELIABLE)
        ex = make_executor(executor, context=ctx)
        for n in (rec, pub_node, bystander):
            ex.add_node(n)
        assert _spin_until(ex, lambda: set(TOPICS) <= set(rec._subs)
                           and pubs[TOPICS[0]].get_subscription_count() == 2
                           and pubs[TOPICS[1]].get_subscription_count() == 1), (
            "no discovery", set(rec._subs), [p.get_subscription_count() for p in pubs.values()])
        time.sleep(0.3)                                   # matched both ways
        ex.spin_once(timeout_sec=0.01)

        rng = np.random.default_rng(7)
        published = {t: 0 for t in TOPICS}
        msg = JointState()

        def received() -> dict[str, int]:
            counts, dropped = rec.counts, rec.dropped
            return {t: counts.get(t, 0) + dropped.get(t, 0) for t in TOPICS}

        def publish_batch() -> None:
            for _ in range(BATCH):
                for t in TOPICS:
                    k = published[t]
                    msg.name = [str(k)]
                    msg.position = rng.random(48).tolist()   # incompressible: fills the disk
                    pubs[t].publish(msg)
                    published[t] = k + 1
            assert _spin_until(ex, lambda: received() == published
                               and len(heard) == published[TOPICS[0]]), (received(), published)

        while not rec.stopped and published[TOPICS[0]] < MAX_PER_TOPIC:
            publish_batch()
        assert rec.stopped, f"the disk never filled ({published})"
        at_stop = dict(published)
        while published[TOPICS[0]] < at_stop[TOPICS[0]] + AFTER_STOP:
            publish_batch()                                # the graph goes on

        # the recorder's timer still publishes, with the final counts
        final_dropped = rec.dropped_total

        def final_diag() -> bool:
            return any(s.level == DiagnosticStatus.ERROR and {kv.key: kv.value for kv in s.values}
                       .get("dropped_total") == str(final_dropped) for s in diags)
        assert _spin_until(ex, final_diag), [(s.level, s.message) for s in diags[-3:]]
        status = next(s for s in reversed(diags) if s.level == DiagnosticStatus.ERROR)
        values = {kv.key: kv.value for kv in status.values}

        counts, dropped, lost = rec.counts, rec.dropped, rec.lost_before_receive
        mcap = rec.path / "s_0.mcap"
        assert status.message.startswith("recording stopped: ")
        assert str(mcap) in status.message and "No space left on device" in status.message
        assert values["state"] == "stopped" and values["write_failures"] == "1"
        for t in TOPICS:
            assert values[t] == str(counts[t]) and values[f"dropped:{t}"] == str(dropped[t])
        # every published message is in the bag or counted, per topic
        for t in TOPICS:
            assert dropped[t] > 0
            assert counts[t] + dropped[t] + lost.get(t, 0) == published[t], (t, counts, dropped,
                                                                              lost, published)
        assert rec.dropped_total == sum(dropped.values())
        assert len(heard) == published[TOPICS[0]] and heard == list(range(len(heard)))
        assert rec.write_failures == 1 and rec.stopped
        assert str(mcap) in rec.stop_reason and "[Errno 28]" in rec.stop_reason
        path = rec.path
        ex.shutdown()  # (the EventsExecutor holds its entities' handles until then)
        ex = None
        rec.destroy_node()                                 # rewrites metadata.yaml: final counts
        rec = None
    finally:
        if ex is not None:
            ex.shutdown()
        for n in (rec, pub_node, bystander):
            if n is not None:
                n.destroy_node()
        ctx.try_shutdown()

    # logged once, one line, naming the file and the errno text
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "recording stopped:" in ln]
    assert len(lines) == 1, err[-3000:]
    assert str(mcap) in lines[0] and "No space left on device" in lines[0]

    # the bag: finished on the full disk, exactly the counted messages, the first ones, in order
    try:
        reader = BagReader(path)
    except BagIncompleteError:
        pytest.fail(f"the bag was not finished; {lines[0]}")
    with reader as r:
        assert r.complete and r.counts == counts
        for t in TOPICS:
            seq = [int(m.msg.name[0]) for m in r.decoded_messages(t)]
            assert seq == list(range(counts[t]))
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {x["topic_metadata"]["name"]: x["message_count"]
            for x in info["topics_with_message_count"]} == counts
    custom = info["custom_data"]
    assert custom[KEY + "counted_until"] == "shutdown"
    assert json.loads(custom[KEY + "dropped"]) == dropped
    assert custom[KEY + "dropped_total"] == str(sum(dropped.values()))
    assert "No space left on device" in custom[KEY + "stopped"]
    with BagReader(path, allow_incomplete=True) as r:    # the incomplete path reads it as well
        assert r.counts == counts
    print(f"[{executor}] published {published}, written {counts}, dropped {dropped}, "
          f"lost before receive {lost}; {time.monotonic() - t_start:.1f} s\n  {lines[0]}")


@pytest.mark.parametrize("executor", ["events", "single"])
def test_messages_lost_before_the_recorder_are_counted(tmp_path, executor):
    """Nobody spins while 3000 messages are published: the recorder's keep_last 1000 queue
    drops the oldest; the sequence gaps count them. A topic with two publishers is not
    counted (no publisher GID in the message info)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = None
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            Parameter("bag_dir", value=str(tmp_path)), Parameter("session", value="s"),
            Parameter("topics", value=["/burst", "/two"]),
            Parameter("discovery_period_s", value=0.05)])
        node = rclpy.create_node("burster", context=ctx)
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        burst = node.create_publisher(JointState, "/burst", deep)
        two = [node.create_publisher(JointState, "/two", RELIABLE) for _ in range(2)]
        ex = make_executor(executor, context=ctx)
        ex.add_node(rec)
        ex.add_node(node)
        assert _spin_until(ex, lambda: {"/burst", "/two"} <= set(rec._subs)
                           and burst.get_subscription_count() == 1
                           and all(p.get_subscription_count() == 1 for p in two))
        time.sleep(0.3)
        burst.publish(JointState(name=["0"]))              # the first: the sequence's start
        assert _spin_until(ex, lambda: rec.counts.get("/burst") == 1)
        n = 3000
        for k in range(1, n):
            burst.publish(JointState(name=[str(k)]))
        time.sleep(1.0)                                    # all delivered to the full queue
        assert _spin_until(ex, lambda: rec.counts["/burst"] + rec.lost_before_receive.get(
            "/burst", 0) == n), (rec.counts, rec.lost_before_receive)
        got = rec.counts["/burst"]
        assert rec.lost_before_receive["/burst"] == n - got > 0
        assert rec.dropped_total == 0 and not rec.stopped
        for k in range(20):
            two[k % 2].publish(JointState(name=[str(k)]))
        assert _spin_until(ex, lambda: rec.counts.get("/two") == 20)
        assert "/two" not in rec.lost_before_receive and "/two" in rec._several
        print(f"[{executor}] /burst: published {n}, received {got}, "
              f"lost before receive {n - got}")
        ex.shutdown()
        ex = None
        rec.destroy_node()
        node.destroy_node()
    finally:
        if ex is not None:
            ex.shutdown()
        ctx.try_shutdown()
    with BagReader(tmp_path / "s") as r:
        assert r.counts["/burst"] == got
        assert r.metadata.get("custom_data") is None       # no stop: written as before


def test_a_bag_that_cannot_be_created_leaves_the_node_running(tmp_path):
    """The OS refuses the bag at start (here: bag_dir is a file): the node runs, says so on
    /diagnostics and counts every message as dropped."""
    (tmp_path / "afile").write_text("")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = None
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            Parameter("bag_dir", value=str(tmp_path / "afile")), Parameter("session", value="s"),
            Parameter("topics", value=["/x"]), Parameter("discovery_period_s", value=0.05)])
        assert rec.stopped and rec.write_failures == 1 and "cannot create bag" in rec.stop_reason
        node = rclpy.create_node("x_talker", context=ctx)
        pub = node.create_publisher(JointState, "/x", RELIABLE)
        diags: list[DiagnosticStatus] = []
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(
            s for s in m.status if s.name == "/recorder"), RELIABLE)
        ex = make_executor("events", context=ctx)
        ex.add_node(rec)
        ex.add_node(node)
        assert _spin_until(ex, lambda: "/x" in rec._subs and pub.get_subscription_count() == 1)
        time.sleep(0.3)
        for k in range(50):
            pub.publish(JointState(name=[str(k)]))
        assert _spin_until(ex, lambda: rec.dropped == {"/x": 50} and any(
            {kv.key: kv.value for kv in s.values}.get("dropped_total") == "50" for s in diags))
        assert diags[-1].level == DiagnosticStatus.ERROR
        assert diags[-1].message.startswith("recording stopped: cannot create bag")
        assert rec.counts == {}
        ex.shutdown()
        ex = None
        rec.destroy_node()
        node.destroy_node()
    finally:
        if ex is not None:
            ex.shutdown()
        ctx.try_shutdown()
