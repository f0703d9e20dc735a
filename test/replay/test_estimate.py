"""``eaob-replay estimate`` (eaob_teleop.replay.estimate + cli/_replay_estimate).

Reproduction is checked twice: against the offline runner's own estimates (a bag written from
an offline run: same arithmetic, so the difference must be 0) and against the estimates the
lockstep graph recorded in bags/sample/ (documented tolerance 1e-9 absolute on every Estimate
field; measured 0). Numbers asserted: force RMSE equal to the runner's metrics, a changed Q
moving it by more than 5 %, the sweep's row count, exit codes and one-line errors.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from eaob_teleop.bag import BagReader
from eaob_teleop.replay.estimate import estimate_session, parse_sweep, replay, sweep_grid
from eaob_teleop.replay.session import load_session, resolve_estimator, resolve_scenario
from eaob_teleop.errors import ConfigError

from replay_data import SAMPLE, replay_main, write_session

TOL = 1e-9
HAVE_SAMPLE = (SAMPLE / "metadata.yaml").is_file()
needs_sample = pytest.mark.skipif(not HAVE_SAMPLE, reason="bags/sample/ (the committed lockstep "
                                  "sample session) is not there yet")




@pytest.mark.parametrize("side", ["master", "slave"])
def test_replay_reproduces_the_offline_runner(offline, session, side):
    cfg, result, kept = offline
    truth_cfg, _ = resolve_scenario(session)
    entry, run = estimate_session(session, side, resolve_estimator(session, side), truth_cfg, truth_cfg.dt)
    assert len(run.estimates) == 301 and run.stable and run.gaps == 0
    # every field of every step equal to what the runner's estimator returned
    for e, ref in zip(run.estimates, kept[side]):
        for attr in ("q", "qd", "qdd", "te", "theta", "vv", "vc", "p_diag", "innovation"):
            assert np.array_equal(getattr(e, attr), getattr(ref, attr)), attr
        assert e.nis == ref.nis and e.contact == ref.contact
    assert entry["max_abs_difference_vs_recorded"] == 0.0
    assert entry["difference_vs_recorded"]["samples_compared"] == 301
    ref_m = result.metrics["estimators"][f"{side}_ieaob1"]
    assert entry["force_rmse"] == ref_m["force_rmse"]
    assert entry["recorded_force_rmse"] == ref_m["force_rmse"]
    assert entry["theta_error_final"] == ref_m["theta_error_final"]
    assert entry["contact_intervals"] == result.metrics["intervals"]["contact"]


def test_a_gap_restarts_the_filter_as_the_node_does(session):
    js = dict(session.sides["slave"].joint_states)
    keep = np.r_[0:100, 250:301]                       # 0.15 s missing > max_gap_s 0.1
    js = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in js.items()}
    run = replay(resolve_estimator(session, "slave"), js, 1e-3)
    # the sample after the gap is rejected (the node's InputGate), the next one restarts
    assert len(run.estimates) == 150 and run.rejected == {"rejected_gap": 1}
    e = run.estimates[100]                             # initializes only: q_hat = y, qd_hat = 0
    assert np.array_equal(e.q, js["position"][101]) and np.all(e.qd == 0.0)
    run2 = replay(resolve_estimator(session, "slave"), js, 1e-3, max_gap_s=0.5)
    assert run2.gaps == 1 and len(run2.estimates) == 151 and not run2.rejected


def test_sweep_syntax():
    assert parse_sweep("estimators.slave.Q.16=1,10,1e3") == ("estimators.slave.Q.16", ["1", "10", "1e3"])
    assert parse_sweep("a.R=[1e-4,1e-4];[1e-3,1e-3]")[1] == ["[1e-4,1e-4]", "[1e-3,1e-3]"]
    assert parse_sweep("a.R=[1e-4,1e-4],[1e-3,1e-3]")[1] == ["[1e-4,1e-4]", "[1e-3,1e-3]"]
    keys, grid = sweep_grid(["a=1,2,3", "b=x;y"])
    assert keys == ["a", "b"] and len(grid) == 6 and grid[0] == ("1", "x")
    for bad in ("novalue", "a=", "a=[1,2", "a=1,,2"):
        with pytest.raises(ConfigError):
            parse_sweep(bad)
    with pytest.raises(ConfigError, match="swept twice"):
        sweep_grid(["a=1", "a=2"])


def test_cli_set_and_sweep_on_the_synthetic_bag(bag, tmp_path, capsys, monkeypatch, offline):
    out = tmp_path / "base"
    assert replay_main(["estimate", str(bag), "--side", "slave", "--out", str(out), "--no-plots"],
                       monkeypatch) == 0
    base = json.loads((out / "metrics.json").read_text())["estimators"]["slave_ieaob1"]
    assert base["force_rmse"] == offline[1].metrics["estimators"]["slave_ieaob1"]["force_rmse"]
    # the T_e random walk's Q 1000 -> 1 on both joints: a slower force estimate
    q = ["estimators.slave.Q.16=1", "estimators.slave.Q.17=1"]
    out2 = tmp_path / "q1"
    assert replay_main(["estimate", str(bag), "--side", "slave", "--out", str(out2), "--no-plots",
                        "--set", q[0], "--set", q[1]], monkeypatch) == 0
    m2 = json.loads((out2 / "metrics.json").read_text())["estimators"]["slave_ieaob1"]
    for a, b in zip(m2["force_rmse"], base["force_rmse"]):
        assert abs(a - b) > 0.05 * b                  # a different estimate (measured +9 %, -28 %)
    assert m2["recorded_force_rmse"] == base["force_rmse"]
    assert m2["max_abs_difference_vs_recorded"] > 1e-3
    capsys.readouterr()
    out3 = tmp_path / "sweep"
    assert replay_main(["estimate", str(bag), "--side", "slave", "--out", str(out3), "--no-plots",
                        "--sweep", "estimators.slave.Q.16=1,1000",
                        "--sweep", "estimators.slave.R=[1e-4,1e-4];[1e-3,1e-3]"], monkeypatch) == 0
    table = capsys.readouterr().out.splitlines()
    sw = json.loads((out3 / "sweep.json").read_text())
    assert len(sw["rows"]) == 4 and sw["keys"] == ["estimators.slave.Q.16", "estimators.slave.R"]
    assert table[0].startswith("estimators.slave.Q.16") and len(table[2:6]) == 4
    # the row with the file's own values (1000, [1e-4,1e-4]) is the base run
    row = next(r for r in sw["rows"] if r["values"] == {"estimators.slave.Q.16": "1000",
                                                         "estimators.slave.R": "[1e-4,1e-4]"})
    assert row["force_rmse"] == base["force_rmse"] and row["stable"]
    assert len({tuple(r["force_rmse"]) for r in sw["rows"]}) == 4


@pytest.mark.parametrize("case", ["side", "topic", "corrupt", "sweep"])
def test_cli_errors_are_one_line_exit_2(case, bag, offline, tmp_path, capsys, monkeypatch):
    cfg, result, kept = offline
    argv = ["estimate", str(bag), "--side", "slave", "--out", str(tmp_path / "o")]
    if case == "side":
        argv[3] = "left"
        want = "--side: expected master or slave (got 'left')"
    elif case == "topic":
        path = write_session(tmp_path / "partial", cfg, result, kept, drop=("/slave/joint_states",))
        argv[1] = str(path)
        want = "/slave/joint_states is not in the bag"
    elif case == "corrupt":
        d = tmp_path / "corrupt"
        d.mkdir()
        (d / "corrupt_0.mcap").write_bytes(b"not an mcap file at all" * 10)
        argv[1] = str(d)
        want = "is not an MCAP file"
    else:
        argv += ["--sweep", "estimators.slave.Q.16"]
        want = "a sweep is KEY=V1,V2"
    capsys.readouterr()
    assert replay_main(argv, monkeypatch) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("eaob-replay estimate: ") and want in err[0], err


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    if not HAVE_SAMPLE:
        pytest.skip("bags/sample/ (the committed lockstep sample session) is not there yet")
    out = tmp_path_factory.mktemp("sample_est")
    mp = pytest.MonkeyPatch()
    try:
        code = replay_main(["estimate", str(SAMPLE), "--side", "slave", "--out", str(out)], mp)
    finally:
        mp.undo()
    return code, out


@needs_sample
def test_sample_bag_recorded_estimates_are_reproduced(sample_run):
    code, out = sample_run
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    e = m["estimators"]["slave_ieaob1"]
    assert e["difference_vs_recorded"]["only_new"] == 0 and e["difference_vs_recorded"]["only_recorded"] == 0
    assert e["max_abs_difference_vs_recorded"] <= TOL
    assert e["force_rmse"] == pytest.approx(e["recorded_force_rmse"], abs=TOL)
    assert all(0.0 < x < 0.05 for x in e["force_rmse"])
    assert m["stable"] is True and m["dt"] == 1e-3 and len(e["theta_error_final"]) == 8
    for key in ("scenario", "duration_s", "dt", "estimators", "stable"):
        assert key in m
    assert (out / "slave_te.png").stat().st_size > 10_000 and (out / "slave_params.png").is_file()
    # the estimates bag: one Estimate per sample, equal to the recorded ones
    new = load_session(out / "estimates", sides=("slave",), slots=("estimate",), relay=False)
    rec = load_session(SAMPLE, sides=("slave",), slots=("estimate",), relay=False)
    a, b = new.sides["slave"].estimate, rec.sides["slave"].estimate
    assert np.array_equal(a["stamp_ns"], b["stamp_ns"])
    for f in ("external_torque", "theta", "covariance_diagonal", "innovation", "nis"):
        assert np.max(np.abs(a[f] - b[f])) <= TOL, f
    with BagReader(out / "estimates") as r:
        assert r.topics["/slave/estimate"].type == "eaob_teleop_msgs/msg/Estimate"
