"""``eaob-bench scenario``: the keys it reports (DESIGN "Performance") and the in-process baseline
it compares against (``run_bilateral(reference=True)``: the same run on the reference paths).
No timing assertions: the figures are only checked to be there and positive."""

import json

import numpy as np
import pytest

from eaob_teleop.bench import SCENARIO_COMPONENTS, bench_scenario
from eaob_teleop.cli.bench import main
from eaob_teleop.scenario import load_scenario
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.run.bilateral import run_bilateral
from eaob_teleop.sim.plant import Plant


def test_bench_scenario_keys_and_baseline():
    r = bench_scenario("phantom_3dof_delayed", 0.05, repeats=2, components=True)
    assert r["name"] == "phantom_3dof_delayed" and r["stable"] and r["runs"] == 2
    for k in ("wall_s_per_sim_s", "baseline_wall_s_per_sim_s", "speedup_vs_baseline", "us_per_step"):
        assert r[k] > 0 and np.isfinite(r[k]), k
    assert len(r["wall_s_per_sim_s_runs"]) == len(r["baseline_wall_s_per_sim_s_runs"]) == 2
    comp = r["components_us_per_step"]
    assert {label for *_, label in SCENARIO_COMPONENTS} <= set(comp)
    assert all(v >= 0 for k, v in comp.items() if k != "other")
    # the instrumentation is removed again
    assert IEAOB.step.__qualname__ == "IEAOB.step" and Plant.step.__qualname__ == "Plant.step"


def test_bench_scenario_without_baseline():
    r = bench_scenario("phantom_3dof_delayed", 0.02, repeats=1, baseline=False)
    assert "speedup_vs_baseline" not in r and r["wall_s_per_sim_s"] > 0


def test_cli_scenario_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["scenario", "--sim-s", "0.02", "--repeats", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())["scenario"]
    assert {"name", "wall_s_per_sim_s", "baseline_wall_s_per_sim_s", "speedup_vs_baseline"} <= set(data)
    assert "x faster" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["phantom_3dof_delayed", "thesis_5_4_3"])
def test_reference_paths_give_the_same_run(name):
    """The baseline is the same case: plants bit-identical (Python RK4), estimates to the numpy
    reference's tolerance over a short run."""
    cfg = load_scenario(name, ["duration_s=0.3"])
    fast = run_bilateral(cfg, progress=False)
    ref = run_bilateral(cfg, progress=False, reference=True)
    assert fast.stable and ref.stable
    for side in ("master", "slave"):
        a, b = fast.loops[side].arrays, ref.loops[side].arrays
        assert set(a) == set(b)
        for key in ("q", "qd", "te", "est_q", "est_te", "est_theta", "tau"):
            np.testing.assert_allclose(a[key], b[key], rtol=1e-7, atol=1e-9, err_msg=f"{side}.{key}")
        assert ref.loops[side].name == fast.loops[side].name
