"""BagWriter / BagReader: round trip of JointState and Estimate, counts in metadata.yaml,
third-party readers (mcap with CRC validation, rosbags), zstd chunks, schema text with
dependencies, QoS and type hash in the channel metadata, the rosbag2 metadata record."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from bag_data import EST, JS, T0, estimates, joint_states  # noqa: E402

from eaob_teleop.bag import (BagReader, BagWriteError, BagWriter, SchemaError,  # noqa: E402
                             message_definition, stamp, type_hash, write_timeseries_bag)

N_JS, N_EST = 300, 200


@pytest.fixture
def bag(tmp_path):
    js, est = joint_states(N_JS), estimates(N_EST)
    path = tmp_path / "session1"
    with BagWriter(path, chunk_size=4096) as w:
        w.add_topic("/master/joint_states", JS,
                    qos={"depth": 100, "reliability": "best_effort"})
        w.add_topic("/slave/estimate", EST)
        for (tj, mj) in js:
            w.write("/master/joint_states", tj, mj)
        for (te, me) in est:
            w.write("/slave/estimate", te, me)
        counts = w.counts
    return path, js, est, counts


def _close(a, b):
    assert a == pytest.approx(b, rel=0, abs=0)


def test_round_trip_values(bag):
    path, js, est, _ = bag
    with BagReader(path) as r:
        got = list(r.decoded_messages(as_dict=True))
    by = {"/master/joint_states": [], "/slave/estimate": []}
    for m in got:
        by[m.topic].append(m)
    assert len(by["/master/joint_states"]) == N_JS
    assert len(by["/slave/estimate"]) == N_EST
    for (t, msg), d in zip(js, by["/master/joint_states"]):
        assert d.t_ns == t and d.type == JS
        assert d.msg["name"] == msg["name"]
        assert d.msg["position"] == msg["position"]  # float64: bit-exact
        assert d.msg["velocity"] == msg["velocity"]
        assert d.msg["header"]["stamp"] == msg["header"]["stamp"]
        assert d.msg["header"]["frame_id"] == "base"
    for (t, msg), d in zip(est, by["/slave/estimate"]):
        assert d.t_ns == t
        for k in ("estimator", "role", "position", "external_torque", "theta", "nis",
                  "contact", "healthy"):
            assert d.msg[k] == msg[k], k
        assert d.msg["velocity"] == [] and d.msg["friction_torque"] == []  # defaults


def test_log_time_order_and_window(bag):
    path, js, est, _ = bag
    with BagReader(path) as r:
        times = [m.t_ns for m in r.messages()]
        assert times == sorted(times) and len(times) == N_JS + N_EST
        a, b = T0 + 10_000_000, T0 + 20_000_000
        win = list(r.messages(topics="/master/joint_states", start_ns=a, end_ns=b))
        assert [m.t_ns for m in win] == [t for t, _ in js if a <= t < b]  # half-open
        assert len(win) == 10
        raw = next(r.messages(topics=["/slave/estimate"]))
        assert raw.type == EST and raw.data[:2] == b"\x00\x01"  # CDR little-endian


def test_counts_in_metadata_yaml(bag):
    path, _, _, counts = bag
    assert counts == {"/master/joint_states": N_JS, "/slave/estimate": N_EST}
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["session1_0.mcap"]
    per = {t["topic_metadata"]["name"]: t["message_count"]
           for t in info["topics_with_message_count"]}
    assert per == counts
    assert info["message_count"] == N_JS + N_EST
    assert info["files"][0]["message_count"] == N_JS + N_EST
    t_first = T0
    t_last = max(joint_states(N_JS)[-1][0], estimates(N_EST)[-1][0])
    assert info["starting_time"]["nanoseconds_since_epoch"] == t_first
    assert info["duration"]["nanoseconds"] == t_last - t_first
    topic = next(t["topic_metadata"] for t in info["topics_with_message_count"]
                 if t["topic_metadata"]["name"] == "/master/joint_states")
    assert topic["type"] == JS and topic["serialization_format"] == "cdr"
    assert topic["type_description_hash"] == type_hash(JS)
    q = topic["offered_qos_profiles"][0]
    assert (q["history"], q["depth"], q["reliability"], q["durability"]) == (
        "keep_last", 100, "best_effort", "volatile")
    assert q["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    with BagReader(path) as r:
        assert r.counts == counts
        assert r.topics["/master/joint_states"].qos[0]["depth"] == 100


def test_mcap_reader_validates_crcs_and_zstd_chunks(bag):
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    path, _, _, _ = bag
    mcap = path / "session1_0.mcap"
    with open(mcap, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        assert r.get_header().profile == "ros2"
        s = r.get_summary()
        n = sum(1 for _ in r.iter_messages())
    assert n == N_JS + N_EST
    assert s.statistics.message_count == N_JS + N_EST
    assert sorted(s.statistics.channel_message_counts.values()) == [N_EST, N_JS]
    assert len(s.chunk_indexes) > 5  # chunk_size=4096 -> many chunks
    assert {c.compression for c in s.chunk_indexes} == {"zstd"}
    assert all(c.compressed_size < c.uncompressed_size for c in s.chunk_indexes)
    schemas = {sc.name: sc for sc in s.schemas.values()}
    assert {sc.encoding for sc in schemas.values()} == {"ros2msg"}
    chans = {c.topic: c for c in s.channels.values()}
    assert {c.message_encoding for c in chans.values()} == {"cdr"}
    ch = chans["/slave/estimate"]
    assert ch.metadata["topic_type_hash"] == type_hash(EST)
    assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
    # every chunk record in the data section, CRC-checked by the stream reader
    with open(mcap, "rb") as f:
        chunks = [rec for rec in StreamReader(f, emit_chunks=True, validate_crcs=True).records
                  if isinstance(rec, Chunk)]
    assert len(chunks) == len(s.chunk_indexes)
    assert {c.compression for c in chunks} == {"zstd"} and all(c.uncompressed_crc for c in chunks)
    with open(mcap, "rb") as f:  # the data-section CRC is written (non-zero) and checks
        ends = [rec for rec in StreamReader(f, validate_crcs=True).records
                if type(rec).__name__ == "DataEnd"]
    assert len(ends) == 1 and ends[0].data_section_crc != 0
    # the rosbag2 metadata record, as rosbag2_storage_mcap reads it back
    with open(mcap, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    inner = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    assert inner["version"] == 9 and inner["message_count"] == N_JS + N_EST
    assert meta["rosbag2"]["ROS_DISTRO"] == inner["ros_distro"]


def test_rosbags_reads_topics_counts_and_decodes(bag):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    path, js, _, counts = bag
    with Reader(path) as r:
        assert {c.topic: c.msgcount for c in r.connections} == counts
        assert r.message_count == N_JS + N_EST
        assert {c.topic: c.msgtype for c in r.connections}["/master/joint_states"] == JS
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        assert qos["/master/joint_states"][0].depth == 100
    with AnyReader([path]) as ar:
        conns = [c for c in ar.connections if c.topic == "/master/joint_states"]
        got = [ar.deserialize(raw, c.msgtype) for c, _t, raw in ar.messages(connections=conns)]
    assert len(got) == N_JS
    np.testing.assert_array_equal(got[7].position, js[7][1]["position"])
    assert got[7].name == ["j1", "j2", "j3"]
    assert got[7].header.stamp.nanosec == js[7][1]["header"]["stamp"]["nanosec"]


def test_schema_text_has_dependencies():
    text = message_definition(JS)
    sep = "=" * 80
    assert text.startswith(Path(sys.prefix, "share/sensor_msgs/msg/JointState.msg").read_text())
    assert f"\n{sep}\nMSG: std_msgs/Header\n" in text
    assert f"\n{sep}\nMSG: builtin_interfaces/Time\n" in text
    assert "string frame_id" in text and "int32 sec" in text
    est = message_definition(EST)
    assert est.count("MSG: ") == 2 and "float64[] external_torque" in est
    # the hash rosidl installed equals rosbags' independent RIHS01 computation
    from rosbags.typesys import Stores, get_typestore
    assert type_hash(JS) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(JS)
    assert type_hash("sensor_msgs/JointState") == type_hash(JS)


def test_raw_cdr_bytes_pass_through(tmp_path):
    from mcap_ros2._dynamic import serialize_dynamic
    enc = serialize_dynamic(JS, message_definition(JS))[JS]
    raw = enc({"name": ["a"], "position": [1.5]})
    with BagWriter(tmp_path / "raw") as w:
        w.add_topic("/js", JS)
        w.write("/js", 5, raw, publish_time_ns=4, sequence=7)
    with BagReader(tmp_path / "raw") as r:
        (m,) = list(r.messages())
        assert (m.data, m.t_ns, m.publish_ns, m.sequence) == (raw, 5, 4, 7)
        (d,) = list(r.decoded_messages())
        assert d.msg.position == [1.5] and d.msg.name == ["a"]


def test_timeseries_helper_run_mcap(tmp_path):
    js, est = joint_states(50), estimates(40)
    js_np = [(t, dict(m, position=np.asarray(m["position"]))) for t, m in js]  # numpy accepted
    out = write_timeseries_bag(tmp_path / "run" / "run.mcap",
                               {"/slave/estimate": (EST, est[::-1]),  # any order
                                "/master/joint_states": (JS, js_np)})
    assert out == tmp_path / "run" / "run.mcap" and out.is_file()
    info = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["relative_file_paths"] == ["run.mcap"]
    for p in (out, tmp_path / "run"):
        with BagReader(p) as r:
            assert r.counts == {"/slave/estimate": 40, "/master/joint_states": 50}
            d = [m for m in r.decoded_messages("/slave/estimate", as_dict=True)]
            assert [m.t_ns for m in d] == [t for t, _ in est]
            assert d[3].msg["theta"] == est[3][1]["theta"]
    # a re-run into the same directory overwrites
    write_timeseries_bag(out, {"/master/joint_states": (JS, js[:5])})
    with BagReader(out) as r:
        assert r.counts == {"/master/joint_states": 5}
    assert stamp(T0 + 123) == {"sec": T0 // 10**9, "nanosec": 123}


def test_writer_refusals_name_the_bad_value(tmp_path):
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/js", JS)
        with pytest.raises(BagWriteError, match="'/nope' was not added"):
            w.write("/nope", 1, {})
        with pytest.raises(BagWriteError, match="integer nanoseconds.*1.5"):
            w.write("/js", 1.5, {})
        with pytest.raises(BagWriteError, match="no field 'positon'"):
            w.write("/js", 1, {"positon": [1.0]})
        with pytest.raises(BagWriteError, match=r"header.stamp: no field 'secs'"):
            w.write("/js", 1, {"header": {"stamp": {"secs": 1}}})
        with pytest.raises(BagWriteError, match="not CDR"):
            w.write("/js", 1, b"\xff\xff\x00\x00abc")
        with pytest.raises(BagWriteError, match="already added with type"):
            w.add_topic("/js", EST)
        with pytest.raises(BagWriteError, match="absolute"):
            w.add_topic("js", JS)
        with pytest.raises(BagWriteError, match="reliability"):
            w.add_topic("/q", JS, qos={"reliability": "sometimes"})
        with pytest.raises(SchemaError, match="no_such_msgs"):
            w.add_topic("/x", "no_such_msgs/msg/Thing")
        w.write("/js", 1, {"position": [1.0]})
    assert w.counts == {"/js": 1}  # refused writes are not counted
    with pytest.raises(BagWriteError, match="closed"):
        w.write("/js", 2, {})
    with pytest.raises(BagWriteError, match="exists"):
        BagWriter(tmp_path / "b")


# -- write errors: a full disk, a failing disk -------------------------------------------------

import ctypes  # noqa: E402
import errno  # noqa: E402

from eaob_teleop.bag import BagIncompleteError  # noqa: E402
from eaob_teleop.bag.reader import scan_mcap  # noqa: E402
from eaob_teleop.bag.writer import BagIOError  # noqa: E402


class _FailingFile:
    """The sink's file, armed to fail: the next write puts half of its bytes on disk and
    returns (a short write), the one after raises ``err`` (a disk failing mid-chunk)."""

    def __init__(self, f, err=errno.EIO):
        self._f, self.err, self.armed, self.short = f, err, False, False

    def write(self, view):
        if self.short:
            raise OSError(self.err, os.strerror(self.err))
        if self.armed and len(view) > 1:
            self.short = True
            return self._f.write(view[:len(view) // 2])
        return self._f.write(view)

    def __getattr__(self, name):
        return getattr(self._f, name)


def _write_js(w, topic, ks):
    for k in ks:
        w.write(topic, T0 + k * 1_000_000, {"name": [str(k)], "position": [float(k)]})


def _names(r, topic):
    return [int(m.msg.name[0]) for m in r.decoded_messages(topic)]


def _check_mcap(mcap):
    """Third-party view: every record and CRC (chunks, data section) checks."""
    from mcap.stream_reader import StreamReader
    with open(mcap, "rb") as f:
        ends = [rec for rec in StreamReader(f, validate_crcs=True).records
                if type(rec).__name__ == "DataEnd"]
    assert len(ends) == 1


def test_write_error_mid_chunk_keeps_the_complete_chunks_and_finishes(tmp_path):
    path = tmp_path / "b"
    w = BagWriter(path, chunk_size=2000)
    w.add_topic("/a", JS)
    w.add_topic("/b", JS)
    _write_js(w, "/a", range(100))
    _write_js(w, "/b", range(100))
    w.flush()
    on_disk = w.counts
    f = w._sink._file = _FailingFile(w._sink._file)
    f.armed = True
    given = {"/a": 0, "/b": 0}
    with pytest.raises(BagIOError) as ei:
        for k in range(100, 1000):
            for t in ("/a", "/b"):
                given[t] += 1
                _write_js(w, t, [k])
    exc = ei.value
    assert exc.errno == errno.EIO and str(w.mcap_path) in str(exc)
    assert "Input/output error" in str(exc)
    assert w.counts == on_disk                       # the failed chunk is not counted
    assert {t: on_disk[t] + exc.lost.get(t, 0) for t in given} == \
        {t: on_disk[t] + given[t] for t in given}    # everything given: on disk or lost
    assert w.write_error is exc
    with pytest.raises(BagIOError, match="stopped after a write error") as again:
        _write_js(w, "/a", [5000])
    assert again.value.lost == {"/a": 1} and w.counts == on_disk
    with pytest.raises(BagWriteError, match="stopped after a write error|closed"):
        w.add_topic("/c", JS)
    w.flush()                                        # nothing to do any more
    f.armed = f.short = False                        # (the disk is fine again for the finish)
    w.close()                                        # finishes what is on disk, no error
    assert w.finished
    _check_mcap(w.mcap_path)
    with BagReader(path) as r:
        assert r.complete and r.counts == on_disk
        assert _names(r, "/a") == list(range(on_disk["/a"]))
        assert _names(r, "/b") == list(range(on_disk["/b"]))
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == sum(on_disk.values())


def test_failing_finish_leaves_a_clean_prefix_for_repair(tmp_path):
    from eaob_teleop.bag.repair import repair
    path = tmp_path / "b"
    w = BagWriter(path, chunk_size=2000)
    w.add_topic("/a", JS)
    _write_js(w, "/a", range(300))
    w.flush()
    size = w.mcap_path.stat().st_size
    n = w.counts["/a"]
    _write_js(w, "/a", range(300, 310))              # an open chunk: lost at close
    f = w._sink._file = _FailingFile(w._sink._file, errno.ENOSPC)
    f.short = True                                   # every write fails from here
    with pytest.raises(BagIOError, match=r"cannot write .*No space left on device") as ei:
        w.close(custom_data={"why": "test"})
    assert ei.value.lost == {"/a": 10} and w.closed and not w.finished
    assert w.mcap_path.stat().st_size == size        # cut back to the last complete chunk
    assert not (path / "metadata.yaml").exists()
    with pytest.raises(BagIncompleteError):
        BagReader(path)
    with BagReader(path, allow_incomplete=True) as r:
        assert _names(r, "/a") == list(range(n))
    report = repair(path)
    assert report.recovered_messages == n and report.bytes_discarded == 0
    with BagReader(path) as r:
        assert r.complete and r.counts == {"/a": n}


def test_full_disk_fails_before_writing_and_the_reserve_holds_the_finish(tmp_path):
    """ENOSPC from the allocation (the disk is full): nothing of the chunk is written, and the
    finish goes into the space held past the end of the file."""
    w = BagWriter(tmp_path / "b", chunk_size=2000)
    if w._sink._fallocate is None:
        w.close()
        pytest.skip("fallocate not supported here: no space reserve")
    w.add_topic("/a", JS)
    _write_js(w, "/a", range(200))
    w.flush()
    n, size = w.counts["/a"], w.mcap_path.stat().st_size
    calls = []

    def full(fd, mode, offset, length):
        calls.append(length)
        ctypes.set_errno(errno.ENOSPC)
        return -1
    w._sink._fallocate = full
    with pytest.raises(BagIOError, match="No space left on device") as ei:
        _write_js(w, "/a", range(200, 100000))
    assert calls and ei.value.errno == errno.ENOSPC and sum(ei.value.lost.values()) > 0
    n_failed = len(calls)
    # written on while the allocation made before lasted; nothing of the failed chunk
    scan = scan_mcap(w.mcap_path)
    assert scan.good_bytes == w.mcap_path.stat().st_size > size and not scan.problems
    assert len(scan.messages) == w.counts["/a"] > n
    w.close()                                        # within the reserve: no allocation
    assert w.finished and len(calls) == n_failed
    with BagReader(tmp_path / "b") as r:
        assert r.complete and _names(r, "/a") == list(range(w.counts["/a"]))
    _check_mcap(w.mcap_path)


def test_space_reserve_changes_no_byte_and_is_released(tmp_path):
    js, est = joint_states(2000), estimates(1500)
    for reserve in (True, False):
        with BagWriter(tmp_path / str(reserve) / "bag", chunk_interval_ns=20_000_000,
                       space_reserve=reserve) as w:
            w.add_topic("/master/joint_states", JS)
            w.add_topic("/slave/estimate", EST)
            for (tj, mj), (te, me) in zip(js, est):
                w.write("/master/joint_states", tj, mj)
                w.write("/slave/estimate", te, me)
    a, b = tmp_path / "True" / "bag", tmp_path / "False" / "bag"
    for name in ("bag_0.mcap", "metadata.yaml"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    st = (a / "bag_0.mcap").stat()
    assert st.st_blocks * 512 < st.st_size + 16 * 1024   # the reserve went at close


def test_space_reserve_covers_the_finish(tmp_path):
    """What close writes (rosbag2 record, summary, footer, metadata.yaml) fits in the space
    held past the end of the file, for many topics and many chunks."""
    types = [JS, EST, "geometry_msgs/msg/WrenchStamped", "diagnostic_msgs/msg/DiagnosticArray"]
    for n_topics, n_msgs in ((1, 10), (40, 2000), (3, 6000)):
        path = tmp_path / f"b{n_topics}"
        w = BagWriter(path, chunk_interval_ns=1_000_000)
        names = [f"/a/rather/long/topic/name/{i}" for i in range(n_topics)]
        for i, name in enumerate(names):
            w.add_topic(name, types[i % len(types)])
        for k in range(n_msgs):
            w.write(names[k % n_topics], T0 + k * 1_000_000, b"\x00\x01\x00\x00" + bytes(8))
        w.flush()
        st = w.mcap_path.stat()
        held = st.st_blocks * 512 - st.st_size
        if held <= 0:
            w.close()
            pytest.skip("fallocate not supported here: no space reserve")
        w.close()
        finish = w.mcap_path.stat().st_size - st.st_size + (path / "metadata.yaml").stat().st_size
        assert finish <= held, (n_topics, n_msgs, finish, held)
