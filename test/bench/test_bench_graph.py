"""``eaob-bench graph``: a short realtime run of the whole graph (both sites, relay, recorder,
phantom_sim), separate processes and composed sites (and all in one process, and split over two
pinned processes), yields every DESIGN "Performance" ``graph``
key per configuration, finite, and an integer count of recorded messages lost; the top-level keys
are the composed run's; `eaob-bench budget` gives the CPU per period by component. No timing
assertions: the figures depend on the machine and its load."""

import json
import math

import pytest

pytest.importorskip("rclpy")

from eaob_teleop.cli.bench import main as bench_main  # noqa: E402

NODES = ("recorder", "delay_relay", "phantom_sim", *(f"{s}/{n}" for s in ("master", "slave")
                                                      for n in ("device", "observer", "controller")))
COMPOSED = ("recorder", "delay_relay", "phantom_sim", "master/site", "slave/site")


def _check_design_keys(g, processes):
    for side in ("master", "slave"):
        for q in ("p50", "p99"):
            v = g["latency_us"][side][q]
            assert isinstance(v, float) and math.isfinite(v) and v > 0, (side, q, v)
    f = g["late_periods_fraction"]
    assert math.isfinite(f) and 0.0 <= f <= 1.0
    assert isinstance(g["recorded_lost"], int) and g["recorded_lost"] >= 0
    assert set(g["cpu_percent"]) == set(processes)
    for node, v in g["cpu_percent"].items():
        assert math.isfinite(v) and v >= 0, (node, v)


def test_graph_bench_reports_the_design_keys(tmp_path):
    out = tmp_path / "bench.json"
    assert bench_main(["graph", "--seconds", "3", "--keep", str(tmp_path / "run"), "--json", str(out)]) == 0
    g = json.loads(out.read_text())["graph"]
    assert g["separate"]["config"] == "separate" and g["composed"]["config"] == "composed"
    _check_design_keys(g["separate"], NODES)
    _check_design_keys(g["composed"], COMPOSED)
    _check_design_keys(g, COMPOSED)
    assert g["latency_us"] == g["composed"]["latency_us"]
    assert (tmp_path / "run" / "separate" / "graph").is_dir() and (tmp_path / "run" / "composed" / "graph").is_dir()


def test_graph_bench_all_and_split_configurations(tmp_path, monkeypatch):
    """--config all,split: every node in one process, and two processes pinned to one CPU each;
    the DESIGN keys of each, the simulator's own latency (one figure per torque it received) and
    the probe's beside it. Without --keep each configuration's temporary folder is removed once
    its figures are read."""
    import tempfile

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    out = tmp_path / "bench.json"
    assert bench_main(["graph", "--seconds", "2", "--config", "all,split", "--json", str(out)]) == 0
    assert list(tmp.iterdir()) == []
    g = json.loads(out.read_text())["graph"]
    assert g["all"]["bag"] is None and g["split"]["log"] is None
    assert g["all"]["config"] == "all" and g["split"]["config"] == "split"
    _check_design_keys(g["all"], ("all",))
    _check_design_keys(g["split"], ("recorder+relay", "sim+sites"))
    assert g["latency_us"] == g["split"]["latency_us"]          # the last configuration's
    for c in ("all", "split"):
        for side in ("master", "slave"):
            assert g[c]["latency_n"][side] > 0
            assert g[c]["sent"][f"/{side}/hw/torque"] >= g[c]["latency_n"][side]
            assert math.isfinite(g[c]["latency_probe_us"][side]["p99"])
        assert g[c]["periods"] == 2000 or g[c]["diverged"]
        assert set(g[c]["cpu_us_per_period"]) == set(g[c]["cpu_percent"])
        assert all(math.isfinite(v) and v >= 0 for v in g[c]["cpu_us_per_period"].values())
        assert math.isfinite(g[c]["realtime_factor"]) and g[c]["realtime_factor"] > 0


def test_graph_bench_rejects_an_unknown_configuration(capsys):
    with pytest.raises(SystemExit) as e:
        bench_main(["graph", "--config", "separate,bogus"])
    assert e.value.code == 2 and "bogus" in capsys.readouterr().err


def test_graph_budget_reports_cpu_per_period_by_component(tmp_path):
    """eaob-bench budget: every node in one process; the process CPU per period, the timed
    components (their calls per period: one plant step, two observer steps per period) and the
    one-hop costs, finite. No timing assertions."""
    out = tmp_path / "budget.json"
    assert bench_main(["budget", "--seconds", "0.5", "--json", str(out)]) == 0
    b = json.loads(out.read_text())["budget"]
    assert b["period_us"] == 1000.0 and b["periods"] > 0
    for k in ("cpu_us_per_period", "cpu_us_per_period_timed", "hop_us", "hop_raw_us"):
        assert math.isfinite(b[k]) and b[k] > 0, k
    c = b["components"]
    for name in ("plant (RK4 substeps, both devices)", "observer step (IEAOB)", "bag write (MCAP, zstd chunks)",
                 "publish (rclpy conversion, CDR, DDS write), all topics",
                 "executor + DDS delivery (take, deserialize, dispatch, DDS threads)"):
        assert math.isfinite(c[name]["us_per_period"]), name
    assert c["plant (RK4 substeps, both devices)"]["calls_per_period"] == pytest.approx(1.0, abs=0.01)
    assert c["observer step (IEAOB)"]["calls_per_period"] == pytest.approx(2.0, abs=0.05)
    assert set(b["publish_by_topic"]) >= {"publish encoder", "publish truth", "publish estimate", "publish torque"}


def test_parse_rates_and_the_targets_per_period():
    from eaob_teleop.bench import holds_targets, parse_rates

    assert parse_rates("1000, 250,500,250") == (250.0, 500.0, 1000.0)
    for bad in ("0", "-5", "x", "nan", ""):
        with pytest.raises(ValueError, match="rate"):
            parse_rates(bad)
    run = {"realtime_factor": 0.995, "late_periods_fraction": 0.005, "recorded_lost": 0, "stable": True,
           "latency_us": {"master": {"p99": 3900.0}, "slave": {"p99": 3999.0}}}
    assert holds_targets(run, 250.0) == (True, [])              # p99 within the 4 ms period
    ok, misses = holds_targets(run, 500.0)                       # not within 2 ms
    assert not ok and len(misses) == 2 and all("latency p99" in m for m in misses)
    ok, misses = holds_targets({**run, "realtime_factor": 0.5, "recorded_lost": 3, "stable": False}, 250.0)
    assert not ok and len(misses) == 3


def test_graph_rates_runs_each_rate_and_reports_the_highest_held(tmp_path):
    """--rates: the graph runs at each rate (every node loads the scenario with dt = 1/rate), each
    run is judged against the targets, and the highest rate held is the largest holding one (None
    if none holds). No timing assertions, and no stability one: whether thesis_5_4_3 stays
    stable in realtime at a rate depends on how late this machine's torques arrive (below ~400
    Hz it cannot; docs/NOTES.md), and an unstable run simply misses its targets."""
    out = tmp_path / "bench.json"
    assert bench_main(["graph", "--seconds", "2", "--rates", "500,1000", "--json", str(out)]) == 0
    r = json.loads(out.read_text())["graph_rates"]
    assert r["rates"] == [500.0, 1000.0] and list(r["by_config"]) == ["composed"]
    by = r["by_config"]["composed"]
    assert sorted(by["runs"]) == ["1000", "500"]
    for key, run in by["runs"].items():
        assert run["dt"] == pytest.approx(1.0 / float(key))          # the file every node loaded
        assert 0 < run["periods"] <= 2 * float(key) + 1
        assert run["holds"] == (run["misses"] == [])
        if not run["stable"]:
            assert "not stable" in run["misses"]
        for side in ("master", "slave"):
            assert math.isfinite(run["latency_us"][side]["p99"])
    held = [v["rate_hz"] for v in by["runs"].values() if v["holds"]]
    assert by["highest_rate_held"] == (max(held) if held else None)
