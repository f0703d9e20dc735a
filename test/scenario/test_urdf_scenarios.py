"""The shipped URDF scenarios (config/scenarios/urdf_planar_2dof*.yaml, the robot
config/urdf/planar_2dof.urdf) run stable through the offline runner, and where they use the same
fixed model as their closed-form originals the loops are the originals' own: the single arm's
Nicosia, RTOB and NDO loops equal thesis_3_7_sim1's (the URDF arm is the closed-form arm), the
bilateral pair's channel equals thesis_4_5_4_small_delay's (same spec and seed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eaob_teleop.cli.scenario import main

RUN = ["--no-plots", "--no-bag", "--progress", "never", "--quiet"]


def _run(name, out, duration):
    assert main(["run", name, "--set", f"duration_s={duration}", "--out", str(out), *RUN]) == 0
    return json.loads((out / "metrics.json").read_text(encoding="utf-8")), np.load(out / "timeseries.npz")


def test_the_single_arm_urdf_scenario_runs_stable_and_its_baselines_are_the_closed_form_loops(tmp_path):
    m, ts = _run("urdf_planar_2dof", tmp_path / "urdf", 1.0)
    assert m["stable"] is True and m["model"] == "urdf"
    assert set(m["estimators"]) == {"ieaob1", "nicosia", "rtob", "ndo"}
    assert all(e["stable"] for e in m["estimators"].values())
    assert len(m["estimators"]["ieaob1"]["theta_error_final"]) == 10
    assert ts["ieaob1.est_theta"].shape == (1001, 10)
    ref_m, ref = _run("thesis_3_7_sim1", tmp_path / "closed", 1.0)
    assert m["intervals"]["contact"] == ref_m["intervals"]["contact"]
    for est in ("nicosia", "rtob", "ndo"):
        for k in ("q", "qd", "tau", "te", "est_te"):
            np.testing.assert_allclose(ts[f"{est}.{k}"], ref[f"{est}.{k}"], rtol=0, atol=1e-8,
                                       err_msg=f"{est}.{k}")


def test_the_bilateral_urdf_scenario_runs_stable(tmp_path):
    m, ts = _run("urdf_planar_2dof_bilateral", tmp_path / "urdf", 0.5)
    assert m["stable"] is True and m["type"] == "bilateral" and m["model"] == "urdf"
    assert set(m["estimators"]) == {"master_ieaob1", "slave_ieaob1"}
    assert all(e["stable"] for e in m["estimators"].values())
    ref_m, _ = _run("thesis_4_5_4_small_delay", tmp_path / "closed", 0.5)
    assert m["channel"] == ref_m["channel"]
    for e in m["estimators"].values():
        assert len(e["theta_error_final"]) == 10 and all(np.isfinite(e["force_rmse"]))
