"""``eaob-report`` (eaob_teleop.replay.report + cli/report).

Independent answer: a bag written from an offline bilateral run with contacts; its report must
give the runner's own tracking (5.15), contact intervals and force RMSE exactly (same samples,
same functions). Then the committed sample bag: keys and sane numbers, and (the lockstep graph
equals the runner bit for bit) the runner's metrics on its scenario.yaml.
"""

from __future__ import annotations

import json

import pytest

from eaob_teleop.replay.report import report_metrics
from eaob_teleop.replay.session import load_session, resolve_scenario
from eaob_teleop.cli import report as cli

from replay_data import SAMPLE, write_session

TRACKING = ("position_rms_free", "torque_rms_contact", "position_rms_free_joint",
            "position_rms_free_delayed", "torque_rms_contact_estimated", "free_fraction")




def test_report_equals_the_offline_runner(offline, bag):
    cfg, result, kept = offline
    s = load_session(bag)
    m, _ = report_metrics(s, resolve_scenario(s)[0])
    ref = result.metrics
    assert len(ref["intervals"]["contact"]) == 4            # free motion and contact
    for k in TRACKING:
        assert m["tracking"][k] == ref["tracking"][k], k
    assert m["intervals"] == ref["intervals"]
    for name in ("master_ieaob1", "slave_ieaob1"):
        for k in ("force_rmse", "te_rmse_contact", "theta_error_final", "friction_error_final"):
            assert m["estimators"][name][k] == ref["estimators"][name][k], (name, k)
    assert m["stable"] is True and m["duration_s"] == 0.3 and m["dt"] == 1e-3 and m["samples"] == 301
    assert m["tracking"]["torque_rms_contact"][0] > 0.01
    # packet ages from integer ns (as the controller node computes them) vs the runner's float
    # seconds t_k - t_send: equal to rounding
    for side in ("master", "slave"):
        for k in ("min", "mean", "max"):
            assert m["remote_age"][side][k] == pytest.approx(ref["remote_age"][side][k], abs=1e-15)


def test_cli_without_scenario_and_missing_truth(offline, tmp_path, capsys):
    cfg, result, kept = offline
    path = write_session(tmp_path / "noscen", cfg, result, kept, scenario_file=False)
    assert cli.main([str(path), "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["tracking"]["position_space"].startswith("joint")
    assert m["estimators"]["slave_ieaob1"]["theta_error_final"] is None
    assert m["estimators"]["slave_ieaob1"]["force_rmse"] == result.metrics["estimators"]["slave_ieaob1"]["force_rmse"]
    # contact from T_e != 0 (no environment to ask): inside the environment's own intervals,
    # split where the wall's damping cancels the spring (T_e clipped to 0 while penetrating)
    assert m["contact_truth"].startswith("recorded T_e truth != 0")
    ref = result.metrics["intervals"]["contact"]
    got = m["intervals"]["contact"]
    assert len(got) == 6 and len(ref) == 4
    assert all(any(a0 <= b0 and b1 <= a1 for a0, a1 in ref) for b0, b1 in got)
    bad = write_session(tmp_path / "notruth", cfg, result, kept, drop=("/master/truth",))
    capsys.readouterr()
    assert cli.main([str(bad), "--out", str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/master/truth is not in the bag" in err[0]


@pytest.fixture(scope="module")
def sample_report(tmp_path_factory):
    if not (SAMPLE / "metadata.yaml").is_file():
        pytest.skip("bags/sample/ (the committed lockstep sample session) is not there yet")
    out = tmp_path_factory.mktemp("sample_report")
    code = cli.main([str(SAMPLE), "--out", str(out)])
    return code, out, json.loads((out / "metrics.json").read_text())


def test_sample_report_keys_and_numbers(sample_report):
    code, out, m = sample_report
    assert code == 0 and m["stable"] is True
    assert m["scenario"] == "sample_session" and m["duration_s"] == 3.0 and m["dt"] == 1e-3
    assert m["intervals"]["contact"] and 2.0 < m["intervals"]["contact"][0][0] < 2.2
    assert len(m["tracking"]["position_rms_free"]) == 3 and len(m["tracking"]["torque_rms_contact"]) == 2
    assert all(0 < x < 0.05 for x in m["tracking"]["position_rms_free"])
    assert all(0 < x < 1.0 for x in m["tracking"]["torque_rms_contact"])
    for side in ("master", "slave"):
        e = m["estimators"][f"{side}_ieaob1"]
        assert e["side"] == side and all(0 < x < 0.05 for x in e["force_rmse"])
    for direction in ("forward", "backward"):
        c = m["channel"][direction]
        assert c["sent"] == 3001 and c["delivered"] == c["delivered_unique"] > 2500
        assert c["dropped"] == 0 and c["sent"] == c["delivered_unique"] + c["in_flight"]
        assert 0.04 <= c["delay_min"] <= c["delay_mean"] <= c["delay_max"] <= 0.2 + 1e-3 + 1e-12
    for png in ("position", "forces", "delays", "channel", "loss", "master_params", "slave_params"):
        assert (out / f"{png}.png").stat().st_size > 10_000, png


def test_sample_report_equals_the_offline_runner(sample_report):
    from eaob_teleop.run.bilateral import run_bilateral

    _, _, m = sample_report
    cfg, _ = resolve_scenario(SAMPLE)
    ref = run_bilateral(cfg, progress=False).metrics
    for k in TRACKING:
        assert m["tracking"][k] == pytest.approx(ref["tracking"][k], rel=1e-9, abs=1e-12), k
    assert m["intervals"] == ref["intervals"]
