"""The ROS-free playback plan: option checks, topic selection / remaps, QoS adaptation, schedule."""

import pytest

from eaob_teleop.replay.playback import (UNKNOWN_DEPTH, PlayOptions, PlayReport, Schedule,
                                      parse_remap, plan_playback, replay_qos, topic_list)
from eaob_teleop.bag.writer import TopicInfo
from eaob_teleop.errors import ConfigError

REL = {"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 1000}
LATCHED = {"reliability": "reliable", "durability": "transient_local", "history": "keep_last",
           "depth": 1}
BE = {"reliability": "best_effort", "durability": "volatile", "history": "keep_last", "depth": 5}


def _topics():
    return {
        "/clock": TopicInfo("/clock", "rosgraph_msgs/msg/Clock", [REL], "", 10),
        "/m/js": TopicInfo("/m/js", "sensor_msgs/msg/JointState", [REL], "", 200),
        "/desc": TopicInfo("/desc", "std_msgs/msg/String", [LATCHED], "", 1),
        "/load": TopicInfo("/load", "std_msgs/msg/Float64", [BE], "", 20),
    }


def test_replay_qos_adapts_recorded_profiles():
    assert replay_qos([REL]) == {"reliability": "reliable", "durability": "volatile",
                                 "history": "keep_last", "depth": 1000}
    assert replay_qos([LATCHED])["durability"] == "transient_local"
    # one best-effort / volatile publisher among several: the weaker policy wins
    mixed = replay_qos([LATCHED, BE])
    assert mixed == {"reliability": "best_effort", "durability": "volatile",
                     "history": "keep_last", "depth": 5}
    # rosbag2 records history unknown, depth 0 for discovered publishers
    unknown = replay_qos([{"reliability": "reliable", "durability": "volatile",
                           "history": "unknown", "depth": 0}])
    assert unknown["history"] == "keep_last" and unknown["depth"] == UNKNOWN_DEPTH == 10
    assert replay_qos([dict(REL, history="keep_all")])["history"] == "keep_all"
    assert replay_qos([]) == {"reliability": "reliable", "durability": "volatile",
                              "history": "keep_last", "depth": 10}


def test_plan_selects_excludes_remaps_and_drops_recorded_clock_with_clock():
    plan = plan_playback(_topics(), PlayOptions())
    assert plan.names == ["/clock", "/m/js", "/desc", "/load"] and plan.left_out == {}
    plan = plan_playback(_topics(), PlayOptions(topics=("/m/js", "/desc"), exclude=("/desc",)))
    assert plan.names == ["/m/js"]
    assert plan.left_out == {"/clock": "not in --topics", "/desc": "--exclude",
                             "/load": "not in --topics"}
    plan = plan_playback(_topics(), PlayOptions(clock_hz=100.0, remaps=(("/m/js", "/js"),)))
    assert plan.names == ["/m/js", "/desc", "/load"]
    assert plan.left_out == {"/clock": "--clock publishes /clock itself"}
    assert plan.topics[0].out_name == "/js" and plan.topics[0].qos["depth"] == 1000
    # the recorded /clock remapped elsewhere may play beside the player's clock
    plan = plan_playback(_topics(), PlayOptions(clock_hz=50.0,
                                                remaps=(("/clock", "/recorded_clock"),)))
    assert "/clock" in plan.names and plan.topics[0].out_name == "/recorded_clock"


@pytest.mark.parametrize("options, key, text", [
    (PlayOptions(topics=("/nope",)), "--topics", "no topic /nope in the bag"),
    (PlayOptions(exclude=("/m/jss",)), "--exclude", "no topic /m/jss"),
    (PlayOptions(remaps=(("/x", "/y"),)), "--remap", "no topic /x"),
    (PlayOptions(remaps=(("/desc", "/m/js"),)), "--remap", "would both be published on /m/js"),
    (PlayOptions(clock_hz=10.0, remaps=(("/m/js", "/clock"),)), "--clock",
     "/m/js would be published on /clock next to the player's own clock"),
])
def test_plan_errors_name_the_topic_and_list_the_bag(options, key, text):
    with pytest.raises(ConfigError, match=text) as info:
        plan_playback(_topics(), options)
    assert info.value.key == key
    if "no topic" in text:
        assert "/m/js, /desc, /load" in str(info.value)


@pytest.mark.parametrize("kwargs, key", [
    ({"rate": 0.0}, "--rate"), ({"rate": -1.0}, "--rate"), ({"rate": float("nan")}, "--rate"),
    ({"loops": -1}, "--loop-count"), ({"clock_hz": 0.0}, "--clock-hz"),
    ({"start_s": -0.1}, "--start"), ({"delay_s": float("inf")}, "--delay"),
    ({"remaps": (("/a", "/b"), ("/a", "/c"))}, "--remap"),
])
def test_options_reject_bad_values(kwargs, key):
    with pytest.raises(ConfigError) as info:
        PlayOptions(**kwargs)
    assert info.value.key == key


def test_parse_remap():
    assert parse_remap("/master/joint_states:=/js") == ("/master/joint_states", "/js")
    for bad in ("/a=/b", "/a:=", ":=/b", "a:=/b", "/a:=/b c", "/a:=/b:=/c"):
        with pytest.raises(ConfigError, match="--remap"):
            parse_remap(bad)


def test_schedule_scales_bag_time_by_rate():
    s = Schedule(start_ns=1_000_000_000, rate=2.0)
    assert s.due_s(1_000_000_000) == 0.0
    assert s.due_s(2_000_000_000) == pytest.approx(0.5)
    assert s.bag_time_ns(0.5) == 2_000_000_000
    assert s.bag_time_ns(-1.0) == 1_000_000_000
    assert Schedule(0, 0.5).due_s(1_000_000_000) == pytest.approx(2.0)


def test_report_format_and_topic_list():
    rep = PlayReport(published={"/m/js": 200, "/desc": 1}, skipped={"/fake": 3},
                     skipped_reason={"/fake": "type fake/msg/X cannot be imported"},
                     passes=2, wall_s=1.25, max_late_s=0.0031, mean_late_s=0.0004,
                     clock_published=125)
    text = rep.format()
    assert rep.total == 201
    assert "/m/js" in text and "200" in text and "NOT published: type fake/msg/X" in text
    assert "201 messages on 2 topics in 1.250 s (2 passes)" in text and "max 3.10 ms" in text
    assert topic_list([["/a", "/b"], ["/c"]]) == ("/a", "/b", "/c") and topic_list(None) is None


def test_playback_and_the_play_cli_module_import_no_rclpy():
    """``eaob-replay estimate`` / ``repair`` and ``--help`` import the play module too: rclpy
    must load only when playing (STYLE rule 1 for the core)."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; import eaob_teleop.replay.playback, eaob_teleop.cli._replay_play; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', "
            "'rosidl_runtime_py')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[2], timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
