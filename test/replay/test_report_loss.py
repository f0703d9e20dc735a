"""``eaob-report``'s ``channel.<direction>.loss_rate`` and loss plot (issue 13).

Independent answer: the bag's own /relay/stats, read with a third-party reader (rosbags): the
report's loss rate per direction is the last RelayStats' ``dropped / sent`` of that direction.
On the committed sample bag (lossless: 0 of 3001 dropped each way) and on the bag of an offline
run with Bernoulli loss p = 0.1 forward (run.mcap, whose /relay/stats are the channel's
counters every 0.1 s), where it is also the runner's own loss rate up to the last stats tick.
"""

from __future__ import annotations

import json
import math

import pytest

from eaob_teleop.cli import report as cli
from eaob_teleop.cli.scenario import main as scenario_main
from eaob_teleop.replay.report import plot_report, report_metrics
from eaob_teleop.replay.session import load_session, resolve_scenario

from replay_data import SAMPLE

rosbags = pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

DIRECTION = {"master_to_slave": "forward", "slave_to_master": "backward"}
LOSSY = ("channel={forward: {delay: [0.04, 0.2], loss: {type: bernoulli, p: 0.1}}, "
         "backward: {delay: [0.04, 0.2]}}")


def relay_stats_rates(bag) -> tuple[dict[str, float], dict[str, tuple[int, int]]]:
    """Per direction the last /relay/stats message's dropped / sent, and its (sent, dropped),
    read with rosbags."""
    last: dict = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = [c for c in r.connections if c.topic == "/relay/stats"]
        for c, t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            last[DIRECTION[m.direction]] = (int(m.sent), int(m.dropped))
    return {d: dropped / sent for d, (sent, dropped) in last.items()}, last


@pytest.mark.skipif(not (SAMPLE / "metadata.yaml").is_file(), reason="bags/sample not present")
def test_the_sample_bags_loss_rate_is_its_relay_stats():
    rates, last = relay_stats_rates(SAMPLE)
    assert set(rates) == {"forward", "backward"}
    s = load_session(SAMPLE)
    m, _ = report_metrics(s, resolve_scenario(s)[0])
    for direction, want in rates.items():
        c = m["channel"][direction]
        assert c["loss_rate"] == want == 0.0
        assert c["dropped"] == last[direction][1] == 0
        assert c["relay_stats"]["sent"] == last[direction][0]


@pytest.fixture(scope="module")
def lossy_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("lossy") / "run"
    rc = scenario_main(["run", "thesis_5_4_3", "--set", LOSSY, "--set", "duration_s=1",
                        "--out", str(out), "--no-plots", "--progress", "never", "--quiet"])
    assert rc == 0
    return out, json.loads((out / "metrics.json").read_text())


def test_a_lossy_runs_bag_reports_its_relay_stats_loss_rate(lossy_bag, tmp_path):
    bag, runner = lossy_bag
    rates, last = relay_stats_rates(bag)
    s = load_session(bag)
    m, res = report_metrics(s, resolve_scenario(s)[0])
    f, b = m["channel"]["forward"], m["channel"]["backward"]
    assert f["loss_rate"] == rates["forward"] and b["loss_rate"] == rates["backward"] == 0.0
    assert f["dropped"] > 0 and f["loss_rate"] == last["forward"][1] / last["forward"][0]
    # the last stats tick (t = 1.0 s, before that tick's packets) counts 1000 of the 1001 sent
    assert last["forward"][0] == 1000
    p, n = 0.1, last["forward"][0]
    assert abs(f["loss_rate"] - p) <= 4.0 * math.sqrt(p * (1 - p) / n)
    assert f["loss_rate"] == pytest.approx(runner["channel"]["forward"]["loss_rate"], abs=1.5e-3)
    # the loss plot from the relay's series, beside the report's other figures
    assert set(res.loss_series) == {"forward", "backward"}
    assert int(res.loss_series["forward"]["dropped"][-1]) == f["dropped"]
    paths = {p.name for p in plot_report(res, tmp_path / "plots")}
    assert {"loss.png", "channel.png", "delays.png"} <= paths
    assert (tmp_path / "plots" / "loss.png").stat().st_size > 10_000


def test_the_cli_writes_it_and_without_relay_stats_it_is_null(lossy_bag, tmp_path):
    bag, _ = lossy_bag
    code = cli.main([str(bag), "--out", str(tmp_path / "r"), "--no-plots"])
    assert code == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["channel"]["forward"]["loss_rate"] > 0      # the CLI writes it too
    from eaob_teleop.replay.report import channel_stats

    s = load_session(bag)
    s.relay_stats = {}
    assert {d: c["loss_rate"] for d, c in channel_stats(s).items()} == {"forward": None,
                                                                         "backward": None}
