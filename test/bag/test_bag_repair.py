"""Crash safety: a writer killed mid-session (os._exit in a subprocess), a truncated file and
corrupt bytes give clear errors; repair recovers every message of every complete chunk (counts
asserted), and the repaired bag passes CRC-validating reads (mcap) and opens with rosbags."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from bag_data import EST, JS, estimates, joint_states  # noqa: E402

from eaob_teleop.bag import (BagCorruptError, BagError, BagIncompleteError,  # noqa: E402
                             BagMetadataError, BagNotFoundError, BagReader, BagWriter, repair,
                             write_timeseries_bag)

ROOT = Path(__file__).resolve().parents[2]


def _validate_with_mcap(mcap_path):
    """Full CRC validation: chunk CRCs (seeking reader) and the data-section CRC (stream)."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    with open(mcap_path, "rb") as f:
        n = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
    with open(mcap_path, "rb") as f:
        for _ in StreamReader(f, validate_crcs=True).records:
            pass
    return n


def _chunks(mcap_path):
    """[(start, end, messages in chunk)] of the chunk records of a file."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    with open(mcap_path, "rb") as f:
        counts = [sum(isinstance(x, Message) for x in breakup_chunk(rec))
                  for rec in StreamReader(f, emit_chunks=True).records
                  if isinstance(rec, Chunk)]
    with open(mcap_path, "rb") as f:
        idx = make_reader(f).get_summary().chunk_indexes
    assert len(idx) == len(counts)
    return [(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length, n)
            for c, n in zip(idx, counts)]


KILLED_WRITER = textwrap.dedent("""
    import os, sys
    sys.path.insert(0, {root!r}); sys.path.insert(0, {here!r})
    from bag_data import joint_states, estimates, JS, EST
    from eaob_teleop.bag import BagWriter
    w = BagWriter({path!r}, chunk_size=1 << 20)
    w.add_topic("/master/joint_states", JS)
    w.add_topic("/slave/estimate", EST)
    js, est = joint_states(400), estimates(400)
    for batch in range(3):                      # three complete chunks: 3 x (100 + 50)
        for k in range(100):
            w.write("/master/joint_states", *js[batch * 100 + k])
        for k in range(50):
            w.write("/slave/estimate", *est[batch * 50 + k])
        w.flush()
    for k in range(37):                         # in the open chunk: lost with the process
        w.write("/master/joint_states", *js[300 + k])
    print(w.counts, flush=True)
    os._exit(0)                                 # no close(): no summary, no metadata.yaml
""")


@pytest.fixture
def killed_bag(tmp_path):
    path = tmp_path / "killed"
    code = KILLED_WRITER.format(root=str(ROOT), here=str(Path(__file__).parent), path=str(path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "'/master/joint_states': 337" in out.stdout  # the writer had counted the lost ones
    return path


def test_killed_writer_clear_error_then_repair(killed_bag):
    path = killed_bag
    assert not (path / "metadata.yaml").exists()
    with pytest.raises(BagIncompleteError, match="no summary.*repair") as exc:
        BagReader(path)
    assert isinstance(exc.value, ValueError)
    with BagReader(path, allow_incomplete=True) as r:  # readable up to the last complete chunk
        assert not r.complete
        assert r.counts == {"/master/joint_states": 300, "/slave/estimate": 150}
        assert len(list(r.decoded_messages())) == 450

    report = repair(path)
    assert not report.was_complete
    assert report.recovered_messages == 450
    assert report.topics == {"/master/joint_states": 300, "/slave/estimate": 150}
    assert report.chunks_recovered == 3 and report.chunks_skipped == 0
    assert report.metadata_written and "recovered 450 messages" in str(report)
    assert not list(path.glob("*.damaged"))

    mcap = path / "killed_0.mcap"
    assert _validate_with_mcap(mcap) == 450
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == report.topics
    assert info["message_count"] == 450
    js, est = joint_states(400), estimates(400)
    with BagReader(path) as r:
        assert r.complete and r.counts == report.topics
        got = [m.msg for m in r.decoded_messages("/slave/estimate", as_dict=True)]
        assert [g["theta"] for g in got] == [m["theta"] for _, m in est[:150]]
        assert r.topics["/master/joint_states"].type_hash.startswith("RIHS01_")
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as ar:
        assert {c.topic: c.msgcount for c in ar.connections} == report.topics
        c, t, raw = next(iter(ar.messages()))
        assert ar.deserialize(raw, c.msgtype).header.stamp.sec == js[0][0] // 10**9
    # repairing again is a no-op
    again = repair(path)
    assert again.was_complete and again.recovered_messages == 450


@pytest.fixture
def full_bag(tmp_path):
    path = tmp_path / "full"
    write_timeseries_bag(path, {"/master/joint_states": (JS, joint_states(400)),
                                "/slave/estimate": (EST, estimates(300))}, chunk_size=4096)
    return path, path / "full_0.mcap"


def test_truncated_file_recovers_complete_chunks(full_bag):
    path, mcap = full_bag
    chunks = _chunks(mcap)
    assert len(chunks) >= 8 and sum(n for *_, n in chunks) == 700
    k = len(chunks) // 2
    start, end, _ = chunks[k]
    cut = (start + end) // 2
    with open(mcap, "r+b") as f:
        f.truncate(cut)
    with pytest.raises(BagIncompleteError):
        BagReader(path)
    expected = sum(n for s, e, n in chunks if e <= cut)
    report = repair(path)
    assert report.recovered_messages == expected == sum(n for *_, n in chunks[:k])
    assert report.chunks_recovered == k
    assert report.bytes_total == cut and report.bytes_discarded == cut - start
    assert any("truncated" in p for p in report.problems)
    assert _validate_with_mcap(mcap) == expected
    with BagReader(path) as r:
        assert r.message_count == expected


def test_corrupt_chunk_clear_error_and_repair_skips_it(full_bag):
    path, mcap = full_bag
    chunks = _chunks(mcap)
    start, end, n_bad = chunks[2]
    data = bytearray(mcap.read_bytes())
    for i in range(end - 40, end - 20):  # inside the compressed payload
        data[i] ^= 0x5A
    mcap.write_bytes(bytes(data))
    with BagReader(path) as r:  # the summary is intact: opening works, reading hits it
        assert r.message_count == 700
        with pytest.raises(BagCorruptError, match="damaged chunk"):
            list(r.messages())
    report = repair(path, keep_original=True)
    assert report.chunks_skipped == 1
    assert report.recovered_messages == 700 - n_bad
    assert report.original_kept is not None and report.original_kept.is_file()
    assert _validate_with_mcap(mcap) == 700 - n_bad


def test_clear_errors_for_missing_empty_garbage_and_bad_metadata(tmp_path, full_bag):
    with pytest.raises(BagNotFoundError, match="does not exist"):
        BagReader(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagNotFoundError, match="neither metadata.yaml nor"):
        BagReader(tmp_path / "empty")
    (tmp_path / "empty" / "x.mcap").write_bytes(b"")
    with pytest.raises(BagIncompleteError, match="empty"):
        BagReader(tmp_path / "empty")
    (tmp_path / "empty" / "x.mcap").write_bytes(b"this is not an mcap file at all")
    with pytest.raises(BagCorruptError, match="not an MCAP file"):
        BagReader(tmp_path / "empty")
    with pytest.raises(BagCorruptError, match="not an MCAP file"):
        repair(tmp_path / "empty")
    path, mcap = full_bag
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    with pytest.raises(BagMetadataError, match="not valid YAML"):
        BagReader(path)
    report = repair(path)  # metadata.yaml unreadable, MCAP fine: metadata regenerated
    assert report.was_complete and report.metadata_written
    with BagReader(path) as r:
        assert r.metadata["message_count"] == 700
    # summary damaged (footer intact): a clear error naming repair
    data = bytearray(mcap.read_bytes())
    for i in range(len(data) - 200, len(data) - 60):
        data[i] = 0xFF
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError):
        with BagReader(path) as r:
            list(r.messages())
    for err in (BagNotFoundError, BagIncompleteError, BagCorruptError, BagMetadataError):
        assert issubclass(err, ValueError)


def test_writer_flushes_on_time_interval(tmp_path):
    js = joint_states(100, dt_ns=1_000_000)
    with BagWriter(tmp_path / "t", chunk_interval_ns=10_000_000) as w:
        w.add_topic("/js", JS)
        for t, m in js:
            w.write("/js", t, m)
    n = _chunks(tmp_path / "t" / "t_0.mcap")
    assert len(n) == 10 and all(c == 10 for *_, c in n)  # one chunk per 10 ms of log time


def test_open_writer_survives_exception_in_with(tmp_path):
    with pytest.raises(RuntimeError):
        with BagWriter(tmp_path / "e") as w:
            w.add_topic("/js", JS)
            for t, m in joint_states(5):
                w.write("/js", t, m)
            raise RuntimeError("boom")
    with BagReader(tmp_path / "e") as r:
        assert r.counts == {"/js": 5}
    assert os.path.exists(tmp_path / "e" / "metadata.yaml")


def test_interrupted_repair_is_resumed(killed_bag):
    mcap = killed_bag / "killed_0.mcap"
    os.replace(mcap, mcap.with_name(mcap.name + ".damaged"))  # as if repair died mid-way
    report = repair(killed_bag)
    assert report.recovered_messages == 450 and mcap.is_file()
    assert _validate_with_mcap(mcap) == 450
