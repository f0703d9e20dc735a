"""eaob-scenario: run (metrics.json with DESIGN's keys, npz, PNGs), exit codes, list, --help."""

import json
from pathlib import Path

import numpy as np
import pytest

from eaob_teleop.cli.scenario import main

SCEN_DIR = Path(__file__).resolve().parents[2] / "config" / "scenarios"


def test_run_short_override_writes_metrics_with_design_keys(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "thesis_3_7_sim1", "--out", str(out), "--set", "duration_s=0.5", "--no-plots",
               "--progress", "never"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert {"scenario", "duration_s", "dt", "estimators", "tracking", "intervals", "stable"} <= set(m)
    assert m["scenario"] == "thesis_3_7_sim1" and m["duration_s"] == 0.5 and m["dt"] == 0.001
    assert m["stable"] is True
    assert set(m["estimators"]) == {"ieaob1", "nicosia", "rtob", "ndo"}
    for name, e in m["estimators"].items():
        assert e["side"] == "arm"
        assert len(e["force_rmse"]) == 2 and all(isinstance(v, float) for v in e["force_rmse"])
        assert "theta_error_final" in e and "friction_error_final" in e and "te_rmse_contact" in e
    assert len(m["estimators"]["ieaob1"]["theta_error_final"]) == 2
    assert m["estimators"]["rtob"]["theta_error_final"] is None
    assert len(m["tracking"]["position_rms_free"]) == 2 and len(m["tracking"]["torque_rms_contact"]) == 2
    assert isinstance(m["intervals"]["contact"], list)
    assert all(len(iv) == 2 and iv[0] <= iv[1] for iv in m["intervals"]["contact"])
    ts = np.load(out / "timeseries.npz")
    assert ts["t"].shape == (501,) and ts["ieaob1.est_te"].shape == (501, 2)
    assert {"ieaob1.q", "ieaob1.te", "ieaob1.contact", "ieaob1.est_theta", "ieaob1.est_p_diag",
            "ieaob1.est_nis", "ieaob1.tau", "nicosia.est_te"} <= set(ts.files)
    assert (out / "scenario.yaml").is_file()
    assert not list(out.glob("*.png"))
    text = capsys.readouterr().out
    assert "ieaob1" in text and "force_rmse" in text


def test_run_writes_plots_and_default_out_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "thesis_3_8_4", "--set", "duration_s=0.3", "--quiet", "--seed", "3"])
    out = tmp_path / "runs" / "thesis_3_8_4"
    assert rc == 0 and (out / "metrics.json").is_file()
    pngs = {p.name for p in out.glob("*.png")}
    assert {"ieaob1_tracking.png", "ieaob1_te.png", "ieaob1_params.png", "ieaob3_te.png", "te_compare.png"} <= pngs
    assert json.loads((out / "metrics.json").read_text())["seed"] == 3


def test_run_from_file_path(tmp_path):
    rc = main(["run", str(SCEN_DIR / "thesis_3_8_2.yaml"), "--out", str(tmp_path), "--no-plots", "--quiet",
               "--set", "duration_s=0.2", "--set", "estimators={ieaob1: {kind: ieaob, R: 1e-4}}"])
    assert rc == 0
    assert list(json.loads((tmp_path / "metrics.json").read_text())["estimators"]) == ["ieaob1"]


def test_config_error_exit_2_names_key_no_traceback(tmp_path, capsys):
    rc = main(["run", "thesis_3_7_sim1", "--out", str(tmp_path), "--set", "estimators.ieaob1.R=[1e-4]"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "estimators.ieaob1.R" in err and "[0.0001]" in err and "Traceback" not in err
    assert not (tmp_path / "metrics.json").exists()
    assert main(["run", "no_such_scenario"]) == 2


def test_unstable_loop_exit_1(tmp_path, capsys):
    rc = main(["run", "thesis_3_8_2", "--out", str(tmp_path), "--no-plots", "--quiet",
               "--set", "duration_s=0.5", "--set", "runner.divergence_bound=0.3"])
    assert rc == 1
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["stable"] is False
    assert "unstable" in capsys.readouterr().err


def test_list_shows_every_file(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    names = [line.split()[0] for line in out.splitlines() if line.strip()]
    files = sorted(p.stem for p in SCEN_DIR.glob("*.yaml"))
    assert files and set(files) <= set(names)
    for line in out.splitlines():
        assert len(line.split(None, 1)) == 2         # name + description


def test_help(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert "run" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    assert "--set" in capsys.readouterr().out


def test_stability_warnings_are_printed_once_per_side(tmp_path, caplog):
    """phantom_3dof_delayed violates the sampled-data damping bound on both sides: each side's
    warning is logged once, by the law that runs, not again by the scenario's validation."""
    import logging

    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        assert main(["run", "phantom_3dof_delayed", "--set", "duration_s=0.02", "--out", str(tmp_path / "o"),
                     "--no-plots"]) in (0, 1)
    msgs = [r.getMessage() for r in caplog.records if "sampled-data damping bound" in r.getMessage()]
    assert sorted(m.split(":")[0] for m in msgs) == ["delayed_force_position (master)",
                                                     "delayed_force_position (slave)"], msgs
