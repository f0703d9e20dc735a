"""The committed sample bag (bags/sample/, scripts/record_sample.sh), read with third-party readers
only: rosbags (rosbag2 reader, its own CDR deserializer and RIHS01 type hashing) and the ``mcap``
package (CRC validation of every chunk, the data section and the summary). The recorder wrote it;
nothing of eaob_teleop.bag is used to read it here.

What a recorded lockstep session must hold (every figure from the scenario, not from the bag):
N = round(duration_s / dt) + 1 = 3001 messages on /clock and on each side's per-step topics,
stamped t_0 .. t_3000 at dt; the slave's true external torque non-zero over one contact interval
(free motion before and after it), which the slave's observer sees.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml

rosbags = pytest.importorskip("rosbags")
from mcap.opcode import Opcode  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from eaob_teleop.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "sample"
SIDES = ("master", "slave")
PER_STEP = ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "hw/torque", "outbound")

pytestmark = pytest.mark.skipif(not (BAG / "metadata.yaml").is_file(),
                                reason="bags/sample not present (scripts/record_sample.sh)")


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@pytest.fixture(scope="module")
def meta() -> dict:
    return yaml.safe_load((BAG / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(BAG / "scenario.yaml")


@pytest.fixture(scope="module")
def decoded():
    """Every message of the bag through rosbags: {topic: [(log time, message), ...]}, plus the
    connections."""
    out: dict[str, list] = {}
    with AnyReader([BAG], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = {c.topic: c for c in r.connections}
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
        hashes = {c.topic: r.typestore.hash_rihs01(c.msgtype) for c in r.connections}
    return out, conns, hashes


def test_scenario_is_the_sample_session(scenario):
    assert scenario.data == load_scenario("sample_session").data
    assert scenario.duration_s == 3.0 and scenario.dt == 0.001


def test_rosbags_reads_every_topic_with_the_metadata_counts(meta, decoded):
    msgs, conns, _ = decoded
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert len(counts) == 22 and meta["message_count"] == sum(counts.values())
    assert {t: c.msgcount for t, c in conns.items()} == counts          # rosbags' index
    assert {t: len(v) for t, v in msgs.items()} == counts               # what it deserialized
    types = {c.msgtype for c in conns.values()}
    assert {"sensor_msgs/msg/JointState", "eaob_teleop_msgs/msg/Estimate",
            "eaob_teleop_msgs/msg/TeleopPacket", "eaob_teleop_msgs/msg/RelayStats",
            "rosgraph_msgs/msg/Clock", "diagnostic_msgs/msg/DiagnosticArray",
            "std_msgs/msg/Bool"} == types


def test_per_step_topics_hold_every_step_once_at_dt(decoded, scenario):
    msgs, _, _ = decoded
    N = int(round(scenario.duration_s / scenario.dt)) + 1
    assert N == 3001
    want = [k * 1_000_000 for k in range(N)]
    assert [_ns(m.clock) for _, m in msgs["/clock"]] == want
    for s in SIDES:
        for t in PER_STEP:
            topic = f"/{s}/{t}"
            key = (lambda m: _ns(m.send_stamp)) if t == "outbound" else (lambda m: _ns(m.header.stamp))
            assert sorted(key(m) for _, m in msgs[topic]) == want, topic
        # joint_states as recorded: strictly increasing at dt, in log-time order too
        st = np.array([_ns(m.header.stamp) for _, m in msgs[f"/{s}/joint_states"]])
        assert np.all(np.diff(st) == 1_000_000)
        log = np.array([t for t, _ in msgs[f"/{s}/joint_states"]])
        assert np.all(np.diff(log) >= 0) and log[0] == 0 and log[-1] == want[-1]
        assert [m.seq for _, m in msgs[f"/{s}/outbound"]] == list(range(N))
        seqs = [m.seq for _, m in msgs[f"/{s}/inbound"]]
        assert seqs == sorted(set(seqs)) and 0 < len(seqs) < N   # FIFO, delayed: the last never arrive


def test_values_are_sane_free_motion_then_contact(decoded, scenario):
    msgs, _, _ = decoded
    for s in SIDES:
        truth = [m for _, m in msgs[f"/{s}/truth"]]
        est = [m for _, m in msgs[f"/{s}/estimate"]]
        q = np.array([m.position for m in truth])
        q_hat = np.array([m.position for m in est])
        assert q.shape == q_hat.shape == (3001, 2) and np.all(np.isfinite(q_hat))
        assert np.max(np.abs(q)) < 1.0                              # within the joint range
        assert np.max(np.abs(q_hat - q)) < 5e-3                     # the observer tracks (rad)
        assert all(m.role == s and m.estimator == "ieaob1" and m.healthy for m in est)
        assert all(len(m.theta) == 8 and len(m.covariance_diagonal) == 18 for m in est)
        names = {tuple(m.name) for _, m in msgs[f"/{s}/joint_states"]}
        assert names == {("joint1", "joint2")}
        tau = np.array([m.effort for _, m in msgs[f"/{s}/hw/torque"]])
        assert tau.shape == (3001, 2) and np.max(np.abs(tau)) <= 1.0   # device torque limit
    # free motion, then contact: the slave's true T_e is non-zero over one interval, the one
    # config/scenarios/sample_session.yaml documents (offline runner: 2.062-2.801 s)
    te = np.array([m.effort for _, m in msgs["/slave/truth"]])
    t = np.array([_ns(m.header.stamp) for _, m in msgs["/slave/truth"]]) / 1e9
    touching = np.flatnonzero(np.any(te != 0.0, axis=1))
    assert len(touching) == touching[-1] - touching[0] + 1                 # one interval
    assert 2.0 < t[touching[0]] < 2.15 and 2.7 < t[touching[-1]] < 2.9
    assert np.max(np.abs(te)) > 0.05                                  # N m: a real push
    assert np.all(te[: touching[0]] == 0.0) and np.all(te[touching[-1] + 1:] == 0.0)
    # the slave's observer sees it: |T_e_hat| in contact well above its free-motion level
    te_hat = np.array([m.external_torque for _, m in msgs["/slave/estimate"]])
    inside = np.abs(te_hat[touching]).max()
    assert inside > 0.05 and inside > 2 * np.abs(te_hat[500: touching[0] - 50]).max()


def test_qos_and_type_hash_in_channel_metadata(meta, decoded):
    _, conns, hashes = decoded
    by_name = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    with open(BAG / meta["relative_file_paths"][0], "rb") as f:
        channels = make_reader(f).get_summary().channels
    assert len(channels) == 22
    for ch in channels.values():
        assert ch.message_encoding == "cdr"
        qos = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert isinstance(qos, list) and len(qos) == 1
        assert qos[0]["reliability"] in ("reliable", "best_effort") and qos[0]["history"] == "keep_last"
        assert qos == by_name[ch.topic]["offered_qos_profiles"]                 # v9: a list
        h = ch.metadata["topic_type_hash"]
        assert h.startswith("RIHS01_") and len(h) == 7 + 64
        assert h == by_name[ch.topic]["type_description_hash"] == conns[ch.topic].digest
        assert h == hashes[ch.topic], ch.topic                    # rosbags' own RIHS01 of the type
        ext = conns[ch.topic].ext
        assert ext.serialization_format == "cdr" and len(ext.offered_qos_profiles) == 1


def _records(data: bytes, start: int, end: int):
    pos = start
    while pos < end:
        op, length = struct.unpack_from("<BQ", data, pos)
        yield op, pos, data[pos + 9: pos + 9 + length]
        pos += 9 + length


def test_mcap_crcs_all_valid(meta):
    path = BAG / meta["relative_file_paths"][0]
    data = path.read_bytes()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        n = sum(1 for _ in reader.iter_messages())             # every chunk decompressed + CRC-checked
        md = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert n == summary.statistics.message_count == meta["message_count"]
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 1
    # chunk CRCs, independently: each chunk record's uncompressed CRC over its decompressed records
    import zstandard
    for ci in summary.chunk_indexes:
        op, _, body = next(_records(data, ci.chunk_start_offset, ci.chunk_start_offset + 1))
        assert op == Opcode.CHUNK and ci.compression == "zstd"
        _t0, _t1, size, crc = struct.unpack_from("<QQQI", body)
        comp_len = struct.unpack_from("<I", body, 28)[0]
        comp = body[32 + comp_len:]
        comp = comp[8:8 + struct.unpack_from("<Q", comp)[0]]
        records = zstandard.ZstdDecompressor().decompress(comp, max_output_size=size)
        assert len(records) == size and crc != 0 and zlib.crc32(records) == crc
    # footer -> summary CRC; data end -> data section CRC
    summary_start, _offsets, summary_crc = struct.unpack_from("<QQI", data, len(data) - 8 - 20)
    assert summary_crc != 0 and zlib.crc32(data[summary_start: len(data) - 8 - 4]) == summary_crc
    op, length = struct.unpack_from("<BQ", data, summary_start - 13)
    assert op == Opcode.DATA_END and length == 4
    data_crc = struct.unpack_from("<I", data, summary_start - 4)[0]
    assert data_crc != 0 and zlib.crc32(data[: summary_start - 13]) == data_crc
    # the rosbag2 metadata record: what `ros2 bag` reads back
    assert set(md) == {"rosbag2"} and md["rosbag2"]["ROS_DISTRO"] == "jazzy"
    inner = yaml.safe_load(md["rosbag2"]["serialized_metadata"])
    assert inner["message_count"] == meta["message_count"]
    assert ({t["topic_metadata"]["name"]: t["message_count"] for t in inner["topics_with_message_count"]}
            == {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]})


def test_sample_is_small():
    size = sum(p.stat().st_size for p in BAG.iterdir() if p.is_file())
    assert size < 5_000_000
    assert sorted(p.name for p in BAG.iterdir()) == ["README.md", "metadata.yaml", "sample_0.mcap",
                                                     "scenario.yaml"]
