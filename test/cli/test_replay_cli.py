"""``eaob-replay play``: option mapping, the report, --ros-args, and clean errors (exit 2, one
line on stderr, no traceback) for missing / corrupt / truncated bags and bad options."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from eaob_teleop.bag import BagWriter

ROOT = Path(__file__).resolve().parents[2]
T0 = 2_000_000_000


def _dispatcher_complete() -> bool:
    return all(importlib.util.find_spec(f"eaob_teleop.cli._replay_{n}") is not None
               for n in ("play", "estimate", "repair"))


pytestmark = pytest.mark.skipif(
    not _dispatcher_complete(), reason="eaob-replay's dispatcher imports every subcommand "
    "module, and _replay_estimate / _replay_repair are not all there yet")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """0.5 s: /a String at 20 Hz (10 messages), /b Float64 at 10 Hz (5), /fake not installed."""
    path = tmp_path_factory.mktemp("cli") / "b"
    with BagWriter(path) as w:
        w.add_topic("/a", "std_msgs/msg/String")
        w.add_topic("/b", "std_msgs/msg/Float64")
        w.add_topic("/fake", "not_installed_msgs/msg/Thing", definition="int32 x\n",
                    type_hash="")
        for k in range(10):
            t = T0 + k * 50_000_000
            w.write("/a", t, {"data": f"a{k}"})
            if k % 2 == 0:
                w.write("/b", t, {"data": float(k)})
        w.write("/fake", T0 + 450_000_000, b"\x00\x01\x00\x00\x07\x00\x00\x00")
    return path


def _main(*args):
    from eaob_teleop.cli.replay import main
    return main(["play", *map(str, args)])


def _subprocess(*args):
    return subprocess.run([sys.executable, "-m", "eaob_teleop.cli.replay", "play",
                           *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)


def test_play_two_passes_prints_the_report(bag, capfd):
    assert _main(bag, "--rate", "20", "--delay", "0", "--loop-count", "2") == 0
    out, err = capfd.readouterr()
    lines = {ln.split()[0]: ln.split()[1:] for ln in out.splitlines() if ln.startswith("  /")}
    assert lines["/a"] == ["20"] and lines["/b"] == ["10"]
    assert lines["/fake"][:3] == ["2", "NOT", "published:"]
    assert "done: 30 messages on 2 topics in" in out and "(2 passes)" in out
    assert "/fake: type not_installed_msgs/msg/Thing cannot be imported" in err   # ROS warning


def test_options_reach_the_player_topics_start_remap_and_ros_args(bag, capfd):
    assert _main(bag, "--rate", "50", "--delay", "0", "--start", "0.2", "--exclude", "/fake",
                 "--remap", "/a:=/renamed", "--ros-args", "--log-level", "error") == 0
    out, err = capfd.readouterr()
    # --start 0.2: /a k = 4..9 (6), /b k = 4, 6, 8 (3); /fake excluded; /a published as /renamed
    assert "  /renamed" in out and "  /a " not in out and "/fake" not in out
    assert "done: 9 messages on 2 topics" in out
    assert "WARN" not in err                          # --log-level error reached rclpy
    assert _main(bag, "--rate", "50", "--delay", "0", "--topics", "/b") == 0
    assert "done: 5 messages on 1 topics" in capfd.readouterr().out


def test_nothing_publishable_exits_1(bag, capfd):
    assert _main(bag, "--delay", "0", "--topics", "/fake") == 1
    out, err = capfd.readouterr()
    assert "done: 0 messages on 0 topics" in out and "  /fake" in out and "NOT published" in out
    assert err.strip().splitlines()[-1] == ("eaob-replay play: nothing was published "
                                            "(see the report)")


def test_missing_bag_exit_2_one_line_no_traceback(tmp_path):
    r = _subprocess(tmp_path / "nope", "--rate", "2")
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"eaob-replay play: bag {tmp_path / 'nope'} does not exist"]
    assert r.stdout == ""


def test_corrupt_bag_exit_2_one_line_no_traceback(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"certainly not an MCAP file " * 20)
    r = _subprocess(junk)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(f"eaob-replay play: {junk} is not an MCAP file (bad magic")


def test_truncated_bag_says_repair(bag, tmp_path, capsys):
    cut = tmp_path / "cut"
    cut.mkdir()
    data = next(bag.glob("*.mcap")).read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[:len(data) // 2])   # writer killed: no summary
    assert _main(cut) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no summary" in err[0] and "repair" in err[0]


@pytest.mark.parametrize("args, text", [
    (["--topics", "/nope"], "configuration error: --topics: no topic /nope in the bag "
                            "(its topics: /a, /b, /fake)"),
    (["--exclude", "/a", "/c"], "configuration error: --exclude: no topic /c"),
    (["--remap", "/a=/x"], "configuration error: --remap: expected FROM:=TO"),
    (["--remap", "/zz:=/x"], "configuration error: --remap: no topic /zz"),
    (["--start", "5"], "configuration error: --start: is beyond the end of the bag "
                       "(0.450 s long) (got 5.0)"),
    (["--topics", "/fake", "--exclude", "/fake"], "configuration error: --topics: nothing "
                                                  "left to play"),
])
def test_bad_options_for_the_bag_exit_2_one_line(bag, capsys, args, text):
    assert _main(bag, "--delay", "0", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("eaob-replay play: " + text), err


@pytest.mark.parametrize("args, text", [
    (["--rate", "0"], "must be a finite number > 0"), (["--rate", "x"], "expected a number"),
    (["--loop-count", "0"], "must be >= 1"), (["--start", "-1"], "must be a finite number >= 0"),
    (["--clock-hz", "inf"], "must be a finite number > 0"),
])
def test_bad_values_are_usage_errors(bag, capsys, args, text):
    with pytest.raises(SystemExit) as info:
        _main(bag, *args)
    assert info.value.code == 2 and text in capsys.readouterr().err


def test_help_lists_every_option_and_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as info:
        _main("--help")
    out = capsys.readouterr().out
    assert info.value.code == 0
    for opt in ("--rate", "--loop", "--loop-count", "--clock", "--clock-hz", "--topics",
                "--exclude", "--start", "--remap", "--delay", "--ros-args",
                "exit codes: 0 done, 1 nothing published, 2 bag or option error",
                "130 interrupted"):
        assert opt in out, opt
