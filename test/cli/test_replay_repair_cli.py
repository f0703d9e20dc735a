"""``eaob-replay repair BAG`` as a user runs it (``python -m eaob_teleop.cli.replay repair ...`` in a
subprocess): a killed recorder's bag is restored (exit 0, the report on stdout), a bag with a
damaged chunk is restored without it (exit 1, one warning line), and everything that is not a
bag gives exit 2 and ONE line on stderr naming the problem, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from eaob_teleop.bag import BagReader, BagWriter
from eaob_teleop.cli import _replay_repair

ROOT = Path(__file__).resolve().parents[2]
JS = "sensor_msgs/msg/JointState"
N = 3000          # messages per bag: 1 kHz for 3 s
CHUNK_NS = 100_000_000


def _bag(path: Path) -> Path:
    """A finished bag: /js with position [k] at k ms, chunks of 100 ms (30 chunks)."""
    with BagWriter(path, chunk_interval_ns=CHUNK_NS) as w:
        w.add_topic("/js", JS)
        for k in range(N):
            w.write("/js", k * 1_000_000, {"position": [float(k)]})
    return path


def _chunks(mcap: Path) -> list:
    with open(mcap, "rb") as f:
        return sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _repair(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    return subprocess.run([sys.executable, "-m", "eaob_teleop.cli.replay", "repair", *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)


def _one_line_error(proc: subprocess.CompletedProcess, *words: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("eaob-replay repair: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _positions(bag: Path) -> list[int]:
    with BagReader(bag) as r:
        assert r.complete
        return [int(m.msg["position"][0]) for m in r.decoded_messages(as_dict=True)]


def test_killed_bag_is_repaired_to_the_last_complete_chunk(tmp_path):
    bag = _bag(tmp_path / "killed")
    mcap = bag / "killed_0.mcap"
    chunks = _chunks(mcap)
    assert len(chunks) == 30
    cut = chunks[17].chunk_start_offset + chunks[17].chunk_length // 2    # inside chunk 18 of 30
    mcap.write_bytes(mcap.read_bytes()[:cut])
    (bag / "metadata.yaml").unlink()
    (bag / "scenario.yaml").write_text("kept: true\n")
    proc = _repair(str(bag))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    out = proc.stdout.splitlines()
    assert out[0] == (f"{mcap}: recovered 1700 messages from 17 complete chunks, discarded "
                      f"{cut - chunks[17].chunk_start_offset} of {cut} bytes")
    assert "  /js: 1700" in out and f"  wrote {bag / 'metadata.yaml'}" in out
    assert _positions(bag) == list(range(1700))                  # a contiguous prefix
    assert (bag / "scenario.yaml").read_text() == "kept: true\n"
    # run again: complete now, nothing changes
    again = _repair(str(bag))
    assert again.returncode == 0 and again.stdout.splitlines()[0] == f"{mcap}: complete, 1700 messages"


def test_damaged_chunk_is_dropped_with_exit_1(tmp_path):
    bag = _bag(tmp_path / "flipped")
    mcap = bag / "flipped_0.mcap"
    c = _chunks(mcap)[10]
    data = bytearray(mcap.read_bytes())
    pos = c.chunk_start_offset + c.chunk_length - 40          # inside chunk 11's compressed records
    data[pos] ^= 0xFF
    data[pos + 1] ^= 0x5A
    mcap.write_bytes(bytes(data))
    proc = _repair(str(bag), "--keep-original")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"eaob-replay repair: {mcap}: 1 damaged chunks dropped (CRC or payload), 2900 messages kept"]
    assert "skipped 1 damaged chunks" in proc.stdout and "  /js: 2900" in proc.stdout
    assert _positions(bag) == list(range(1000)) + list(range(1100, N))   # chunk 11 = 1000..1099
    assert (bag / "flipped_0.mcap.damaged").read_bytes() == bytes(data)


def test_header_only_file_recovers_nothing_with_exit_1(tmp_path):
    bag = _bag(tmp_path / "early")
    mcap = bag / "early_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: _chunks(mcap)[0].chunk_start_offset + 10])
    (bag / "metadata.yaml").unlink()
    proc = _repair(str(bag))
    assert proc.returncode == 1 and "nothing recovered" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    with BagReader(bag) as r:
        assert r.complete and r.message_count == 0


def test_missing_path(tmp_path):
    _one_line_error(_repair(str(tmp_path / "no_such_bag")), "no_such_bag", "does not exist")


def test_empty_file(tmp_path):
    bag = tmp_path / "empty"
    bag.mkdir()
    (bag / "empty_0.mcap").write_bytes(b"")
    _one_line_error(_repair(str(bag)), "empty_0.mcap", "empty file")
    assert (bag / "empty_0.mcap").read_bytes() == b""             # left as found


def test_truncated_inside_the_magic(tmp_path):
    bag = _bag(tmp_path / "stub")
    mcap = bag / "stub_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[:5])
    _one_line_error(_repair(str(mcap)), "stub_0.mcap", "not an MCAP file")


def test_corrupt_magic(tmp_path):
    bag = _bag(tmp_path / "magic")
    mcap = bag / "magic_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[1:4] = b"XYZ"                                            # bytes flipped in the magic
    mcap.write_bytes(bytes(data))
    (bag / "metadata.yaml").unlink()
    _one_line_error(_repair(str(bag)), "magic_0.mcap", "not an MCAP file")
    assert mcap.read_bytes() == bytes(data)


@pytest.mark.parametrize("garbage", [b"{{{ not yaml ::: [\n", b"\xff\xfe\x00\x01binary", b"- 1\n- 2\n"])
def test_garbage_metadata_without_mcap(tmp_path, garbage):
    bag = tmp_path / "garbage"
    bag.mkdir()
    (bag / "metadata.yaml").write_bytes(garbage)
    _one_line_error(_repair(str(bag)), "metadata.yaml")


def test_garbage_metadata_next_to_a_good_mcap_is_rewritten(tmp_path):
    """metadata.yaml is what repair restores: the MCAP is the source of truth (exit 0)."""
    bag = _bag(tmp_path / "meta")
    (bag / "metadata.yaml").write_text("{{{ not yaml ::: [\n")
    proc = _repair(str(bag))
    assert proc.returncode == 0, proc.stderr
    assert f"  wrote {bag / 'metadata.yaml'}" in proc.stdout.splitlines()
    with BagReader(bag) as r:
        assert r.metadata is not None and r.counts == {"/js": N}


def test_read_only_directory_is_one_line(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root ignores directory permissions")
    bag = _bag(tmp_path / "ro")
    mcap = bag / "ro_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: _chunks(mcap)[5].chunk_start_offset + 3])
    os.chmod(bag, 0o555)
    try:
        _one_line_error(_repair(str(bag)), "cannot repair")
    finally:
        os.chmod(bag, 0o755)


def test_exit_code_rules():
    from eaob_teleop.bag import RepairReport

    ok = RepairReport(Path("b"), Path("b/b_0.mcap"), False, 10, {"/js": 10}, 1, 0, 100, 5)
    assert _replay_repair.exit_code(ok) == (0, "")
    bad = RepairReport(Path("b"), Path("b/b_0.mcap"), False, 10, {"/js": 10}, 1, 2, 100, 5)
    assert _replay_repair.exit_code(bad)[0] == 1
    none = RepairReport(Path("b"), Path("b/b_0.mcap"), False, 0, {}, 0, 0, 100, 92)
    assert _replay_repair.exit_code(none) == (1, "b/b_0.mcap: no complete chunk; nothing recovered "
                                                 "(92 of 100 bytes dropped)")
