"""eaob-compare: plans (file and flags) and their errors, the process-pool run that resumes
from finished cases, the table and plots, and the metrics against independent answers (the
(7.5) observer's energy by hand, the felt stiffness of a known spring)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eaob_teleop.cli import _compare as C
from eaob_teleop.cli.compare import main
from eaob_teleop.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
PLAN = """
description: two laws x two channels, short
base: thesis_4_4_3
duration_s: 0.3
seed: 3
laws:
  fourch: null
  pd: {type: delayed_force_position, K: 5.0, P: 20.0}
channels:
  ideal: null
  delayed: {forward: {delay: 0.01}, backward: {delay: 0.01}}
"""


def test_plan_cases_are_the_product_and_validate(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(PLAN)
    plan = C.load_plan(f)
    assert [c.id for c in plan.cases] == ["fourch/base/ideal", "fourch/base/delayed",
                                         "pd/base/ideal", "pd/base/delayed"]
    assert plan.cases[0].data["controller"]["type"] == "four_channel"     # null: the base's
    assert plan.cases[3].data["channel"]["forward"] == {"delay": 0.01}
    assert "duration_s=0.3" in plan.cases[0].overrides and plan.cases[0].seed == 3
    assert len({c.digest for c in plan.cases}) == 4
    # the committed plans build
    for p in sorted((ROOT / "config" / "compare").glob("*.yaml")):
        assert C.load_plan(p).cases, p


@pytest.mark.parametrize("doc,key", [
    ({"laws": {"a": None}}, "plan.base"),
    ({"base": "thesis_4_4_3"}, "plan.laws"),
    ({"base": "thesis_5_3", "laws": {"a": None}}, "plan.base"),              # single arm
    ({"base": "thesis_4_4_3", "laws": {"a": None}, "colour": 1}, "plan.colour"),
    ({"base": "thesis_4_4_3", "laws": {"a/b": None}}, "plan.laws.a/b"),
    ({"base": "thesis_4_4_3", "laws": {"a": {"type": "nope"}}}, "case a/base/base"),
    ({"base": "thesis_4_4_3", "laws": {"a": None}, "seed": "x"}, "plan.seed"),
])
def test_plan_errors_name_the_key(doc, key):
    with pytest.raises(ConfigError) as exc:
        C.build_plan(doc)
    assert exc.value.key == key or str(exc.value).startswith(key)


def test_run_resume_table_and_plots(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text(PLAN)
    out = tmp_path / "out"
    assert main([str(f), "--out", str(out), "--jobs", "2", "--progress", "never"]) == 0
    table = (out / "table.md").read_text()
    assert table.count("\n| ") == 6 and "fourch | base | ideal" in table
    rows = [ln for ln in table.splitlines() if ln.startswith("| ")]
    cells = [len(ln.replace("\\|", "").split("|")) for ln in rows]
    assert len(set(cells)) == 1, cells             # every row has the header's columns
    doc = json.loads((out / "table.json").read_text())
    assert [r["id"] for r in doc["cases"]] == [c.id for c in C.load_plan(f).cases]
    assert all(r["stable"] and r["seed"] == 3 for r in doc["cases"])
    assert [r["channel"] for r in doc["cases"]] == ["ideal", "delayed", "ideal", "delayed"]
    st = doc["cases"][1]["channel_stats"]["forward"]
    assert st["delay_mean"] == pytest.approx(0.01) and st["loss_rate"] == 0.0
    assert (out / "compare.png").stat().st_size > 0 and (out / "energy.png").stat().st_size > 0
    # resume: an interrupted run left three cases; only the missing one runs again
    first = {p.name: p.read_text() for p in (out / "cases").glob("*.json")}
    (out / "cases" / "pd__base__delayed.json").unlink()
    records, ran, errors = C.run_plan(C.load_plan(f), out, jobs=1, progress=False)
    assert ran == 1 and errors == [] and len(records) == 4
    again = {p.name: json.loads(p.read_text()) for p in (out / "cases").glob("*.json")}
    old = json.loads(first["pd__base__delayed.json"])
    new = again["pd__base__delayed.json"]
    for k in ("wall_s",):
        old.pop(k), new.pop(k)
    assert new == old                                   # reproducible by seed
    assert C.run_plan(C.load_plan(f), out, jobs=1, progress=False)[1] == 0
    # a changed case (another seed) does not resume from the old record
    assert C.run_plan(C.build_plan({**__import__("yaml").safe_load(PLAN), "seed": 4}), out,
                      jobs=2, progress=False)[1] == 4


def test_flags_plan_and_one_line_errors(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["--base", "thesis_4_4_3", "--duration", "0.2", "--law", "fc={type: four_channel, "
               "Kp: 25.0, Kv: 10.0, Kf: 12.0, D: 20.0}", "--observer", "lowR=estimators.master.R=[1e-8]",
               "--out", str(out), "--jobs", "1", "--no-plots", "--quiet"])
    assert rc == 0
    rec = json.loads((out / "table.json").read_text())["cases"]
    assert [r["id"] for r in rec] == ["fc/lowR/base"] and not (out / "compare.png").exists()
    assert main(["--base", "thesis_4_4_3", "--law", "x={type: bogus}", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.type" in err
    assert main(["--quiet"]) == 2


def test_channel_energy_is_the_7_5_integral_by_hand():
    from eaob_teleop.run.bilateral import run_bilateral
    from eaob_teleop.scenario import load_scenario

    r = run_bilateral(load_scenario("thesis_4_4_3", overrides=["duration_s=0.2"]), progress=False)
    t, E = C.channel_energy(r)
    model = r.laws["master"].model
    dt = r.scenario.dt
    want = 0.0
    for k in range(len(t) - 1):
        for s in ("master", "slave"):
            a = r.loops[s].arrays
            tau = a["tau"][k] - model.gravity(a["est_q"][k], a["est_theta"][k]) - a["est_tf"][k]
            want -= float(tau @ a["qd"][k]) * dt
    assert E[0] == 0.0 and E[-1] == pytest.approx(want, rel=1e-9, abs=1e-15)


def test_felt_stiffness_of_a_known_spring():
    rng = np.random.default_rng(0)
    q = rng.uniform(0.3, 0.4, (400, 2))
    K = np.array([[50.0, 0.0], [0.0, 50.0]])
    f = (q - 0.3) @ K.T
    mask = np.ones(400, dtype=bool)
    d = C.contact_direction(f, mask)
    assert np.linalg.norm(d) == pytest.approx(1.0) and np.all(d > 0)
    assert C.felt_stiffness(f, q, mask, d) == pytest.approx(50.0, rel=1e-9)
    assert C.felt_stiffness(f, q, np.zeros(400, dtype=bool), d) is None
    assert C.contact_direction(f, np.zeros(400, dtype=bool)) is None
