"""``eaob-bench lockstep``: a short lockstep run of the graph run_all.sh --lockstep starts (one
process per node) reports its figures (steps, wall time, steps/s, realtime factor, CPU per
process, load, CPU model, compiled paths, timeouts), every step done, no timeout, the bag equal
to the offline runner bit for bit (--check-equal: 0.0 on every topic), every process stopped
cleanly and none left behind. No timing assertions: the speed depends on the machine and its
load, and is reported, never judged."""

import json
import math
import os
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from eaob_teleop.cli.bench import main as bench_main  # noqa: E402

STEPS = 300
NODES = ("recorder", "delay_relay", "phantom_sim", *(f"{s}/{n}" for s in ("master", "slave")
                                                      for n in ("device", "observer", "controller")))
EQUAL = {f"/{s}/{t}" for s in ("master", "slave") for t in ("hw/torque", "torque_cmd", "estimate", "truth",
                                                           "hw/encoder")}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _our_children() -> list[int]:
    """Processes started with this process as their launcher (Supervisor's parent-death request,
    EAOB_DIE_WITH_PARENT = our pid) that still exist."""
    mark = f"EAOB_DIE_WITH_PARENT={os.getpid()}".encode()
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if mark in (d / "environ").read_bytes().split(b"\0"):
                out.append(int(d.name))
        except OSError:
            pass
    return out


def test_lockstep_bench_reports_speed_and_equals_the_offline_runner(tmp_path, capfd):
    out = tmp_path / "bench.json"
    assert bench_main(["lockstep", "--steps", str(STEPS), "--config", "separate", "--check-equal",
                       "--json", str(out)]) == 0
    printed = capfd.readouterr().out
    assert "lockstep (thesis_5_4_3" in printed and "steps/s" in printed
    r = json.loads(out.read_text())["lockstep"]
    assert r["configs"] == ["separate"] and r["steps"] == STEPS
    for k in ("loadavg_1min_start", "loadavg_1min_end", "cpu_model", "cpus", "native", "commit"):
        assert k in r, k
    g = r["separate"]
    assert g["config"] == "separate" and g["steps_wanted"] == STEPS
    # every step done, phantom_sim finished, the probe saw step 0 and the last step
    assert g["steps"] == STEPS and g["finished"]
    assert g["first_step"] == 0 and g["last_step"] == STEPS - 1
    assert g["lockstep_timeouts"] == 0 and g["lockstep_timeouts_by_side"] == {"master": 0, "slave": 0}
    assert g["relay_tick_timeouts"] == 0
    assert g["recorded_missing"] == {} and g["recorded"]["/clock"] == STEPS
    # the figures are there and finite (their values are the machine's)
    for k in ("wall_s", "steps_per_s", "realtime_factor", "cpu_window_s", "cpu_us_per_step_sum", "startup_s"):
        assert isinstance(g[k], float) and math.isfinite(g[k]) and g[k] > 0, (k, g[k])
    assert g["realtime_factor"] == pytest.approx(g["steps_per_s"] * g["dt"])
    assert set(g["cpu_percent"]) == set(g["cpu_us_per_step"]) == set(NODES)
    for name in NODES:
        for key in ("cpu_percent", "cpu_us_per_step"):
            assert math.isfinite(g[key][name]) and g[key][name] >= 0, (key, name, g[key][name])
    for k in ("loadavg_1min_start", "loadavg_1min_end"):
        assert math.isfinite(g[k]) and g[k] >= 0
    assert g["cpus"] >= 1 and g["cpu_model"] and set(g["native"]) >= {"ieaob", "plant"}
    # --check-equal: the recorded torques, estimates, states and encoder samples are the runner's
    assert set(g["equal_max_abs_diff"]) == EQUAL
    assert g["equal_max_abs_diff"] == {t: 0.0 for t in EQUAL}, g["equal_max_abs_diff"]
    assert all(d == 0.0 for fields in g["equal_by_field"].values() for d in fields.values())
    assert all(g["equal_stamps"].values()) and all(a == b == STEPS for a, b in g["equal_samples"].values())
    assert g["bit_identical"] is True
    # every process stopped cleanly, none is left, and the temporary bag is gone (no --keep)
    assert set(g["exit_codes"]) == set(NODES) and all(c == 0 for c in g["exit_codes"].values()), g["exit_codes"]
    assert [n for n, pid in g["pids"].items() if _alive(pid)] == []
    assert _our_children() == []
    assert g["bag"] is None


def test_lockstep_bench_arguments(capsys):
    with pytest.raises(SystemExit) as e:
        bench_main(["lockstep", "--config", "separate,bogus"])
    assert e.value.code == 2 and "bogus" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        bench_main(["graph", "--check-equal"])
    assert e.value.code == 2 and "--check-equal" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        bench_main(["lockstep", "--steps", "1"])
    assert e.value.code == 2 and "--steps" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        bench_main(["--help"])
    assert e.value.code == 0 and "--check-equal" in capsys.readouterr().out


def test_compare_with_offline_counts_nan_and_shape():
    import numpy as np

    from eaob_teleop.bench.lockstep import _max_abs_diff

    a = np.array([[1.0, np.nan], [2.0, 3.0]])
    assert _max_abs_diff(a, a.copy()) == 0.0                    # NaN at the same place: equal
    assert _max_abs_diff(a, np.array([[1.0, 0.0], [2.0, 3.0]])) == math.inf
    assert _max_abs_diff(a, a[:1]) == math.inf                   # a count mismatch
    assert _max_abs_diff(a, a + np.array([[0.0, 0.0], [0.5, 0.0]])) == 0.5
    assert _max_abs_diff(np.zeros((3, 0)), np.zeros((3, 0))) == 0.0
