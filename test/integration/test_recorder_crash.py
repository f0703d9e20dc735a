"""Crash safety of the recorder: a ``recorder`` process (the console script, as run_recorder.sh
starts it) recording a 500 Hz JointState stream is killed with SIGKILL mid-session. Then:

- eaob_teleop's BagReader refuses the bag with BagIncompleteError (no summary), and with
  ``allow_incomplete=True`` serves every message of the complete chunks;
- the ``mcap`` package's stream reader (CRCs validated) reads every complete chunk, up to the
  truncated record at the end;
- ``eaob-replay repair BAG`` (exit 0) restores a valid summary and metadata.yaml;
- the repaired bag holds a contiguous prefix 0 .. K-1 of the published sequence numbers, and what
  is missing at the end is at most one chunk interval's worth (chunk_interval_s x 500 Hz) plus
  what was still in flight to the recorder at the kill.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eaob_teleop.bag import BagIncompleteError, BagReader, load_metadata

rclpy = pytest.importorskip("rclpy")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RECORDER = shutil.which("recorder", path=str(ROOT / ".venv" / "bin"))
RATE_HZ = 500.0
TOTAL = 2000
KILL_AT = 1200                 # messages published when the recorder is killed
CHUNK_S = 0.2
TOPIC = "/crash/js"
IN_FLIGHT = 50                 # messages allowed between the publisher and the recorder's writer

pytestmark = pytest.mark.skipif(RECORDER is None, reason="recorder console script not installed")


def _decode_seq(msg) -> int:
    return int(round(msg["position"][0]))


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    bag_dir = tmp_path_factory.mktemp("crash")
    domain = 180 + os.getpid() % 20
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    log = open(bag_dir / "recorder.log", "w")  # noqa: SIM115
    rec = subprocess.Popen([RECORDER, "--ros-args", "-p", f"bag_dir:={bag_dir}", "-p", "session:=s",
                            "-p", f"topics:=[{TOPIC}]", "-p", f"chunk_interval_s:={CHUNK_S}"],
                           env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("crash_publisher", context=ctx)
    pub = node.create_publisher(JointState, TOPIC,
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    published = 0
    try:
        t_end = time.monotonic() + 60
        while pub.get_subscription_count() < 1:          # the recorder subscribed
            assert rec.poll() is None, (bag_dir / "recorder.log").read_text()
            assert time.monotonic() < t_end, "recorder did not subscribe within 60 s"
            time.sleep(0.05)
        time.sleep(0.5)                                   # matched both ways
        t0 = time.monotonic()
        msg = JointState(name=["j"])
        for k in range(TOTAL):
            while time.monotonic() < t0 + k / RATE_HZ:
                time.sleep(0.0002)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 2_000_000, 1_000_000_000)
            msg.position = [float(k)]
            pub.publish(msg)
            published = k + 1
            if published == KILL_AT:
                os.killpg(rec.pid, signal.SIGKILL)
                rec.wait(timeout=10)
                break
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        log.close()
    assert rec.returncode == -signal.SIGKILL
    bag = bag_dir / "s"
    copy = bag_dir / "as_killed"
    shutil.copytree(bag, copy)
    return {"bag": bag, "copy": copy, "published": published}


def test_reader_says_incomplete_and_serves_the_complete_chunks(killed):
    bag = killed["bag"]
    assert not (bag / "metadata.yaml").exists()          # the recorder never closed the bag
    with pytest.raises(BagIncompleteError, match="summary|incomplete|killed"):
        BagReader(bag)
    with BagReader(bag, allow_incomplete=True) as r:
        assert not r.complete
        seqs = [_decode_seq(m.msg) for m in r.decoded_messages(TOPIC, as_dict=True)]
    assert seqs == list(range(len(seqs))) and len(seqs) > 0
    killed["incomplete_seqs"] = len(seqs)


def test_mcap_package_reads_every_complete_chunk(killed):
    from mcap.exceptions import McapError
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    mcap = next(killed["copy"].glob("*.mcap"))
    chunks, messages, end = 0, 0, ""
    with open(mcap, "rb") as f:
        try:
            for rec in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
                if isinstance(rec, Chunk):
                    chunks += 1
                    messages += sum(isinstance(r, Message) for r in breakup_chunk(rec, validate_crc=True))
        except McapError as exc:                          # the truncated record at the end
            end = type(exc).__name__
    assert end == "EndOfFile"
    # one chunk per CHUNK_S of log time: ~2.4 s of stream, the last chunk still open at the kill
    assert int(2.4 / CHUNK_S) - 3 <= chunks <= int(2.4 / CHUNK_S) + 1
    assert messages == killed["incomplete_seqs"] and messages > 0


def test_repair_restores_a_contiguous_prefix(killed):
    bag = killed["bag"]
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.run([sys.executable, "-m", "eaob_teleop.cli.replay", "repair", str(bag)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "recovered" in proc.stdout and f"wrote {bag / 'metadata.yaml'}" in proc.stdout
    meta = load_metadata(bag)
    with BagReader(bag) as r:
        assert r.complete
        seqs = [_decode_seq(m.msg) for m in r.decoded_messages(TOPIC, as_dict=True)]
        stamps = [m.t_ns for m in r.messages(TOPIC)]
    K = len(seqs)
    assert seqs == list(range(K))                         # a contiguous prefix, nothing reordered
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]} \
        == {TOPIC: K}
    assert stamps == sorted(stamps)
    lost = killed["published"] - K
    bound = int(CHUNK_S * RATE_HZ) + IN_FLIGHT            # one open chunk + in flight
    print(f"published {killed['published']}, kept {K}, lost {lost} (bound {bound})")
    assert killed["published"] == KILL_AT
    assert 0 < lost <= bound, (killed["published"], K)
