"""Safe degradation under a CPU hog (the realtime issue's test).

A realtime run of thesis_5_4_3 as users start it (``scripts/run_all.sh --realtime``, separate
processes, 1 kHz), with a busy-loop process on every core started by the test for HOG_S seconds
in the middle and stopped by it. Whatever the graph's speed: nothing crashes and the graph stops
cleanly; both devices stay bounded (|q| within the model's joint range plus the physical bounds'
margin); every late answer of a controller is absent at the device (the safe torque, counted),
the devices' stale-command counters rise during the hog, and after it the devices return to
where they were before it (the stale fraction of the commands after the hog is no higher than
before it: 0 where the host sustains the graph, which then hands the controller's torque back);
the bag is complete.

On the 2-vCPU VM this was written on the graph does not keep up at 1 kHz even when the host is
quiet (README "Realtime"): every command is stale before, during and after the hog, so there the
test shows the safe side only (bounded on the devices' safe torque, counted, recovered to the
same state). No timing assertion: what is asserted is what the devices do with what arrives.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from eaob_teleop.bag import BagReader
from eaob_teleop.safety import BOUND_DEFAULTS
from eaob_teleop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "thesis_5_4_3"
RATE_HZ = 1000.0
QUIET_BEFORE_S = 8.0          # from "all nodes up" to the hog
HOG_S = 10.0
QUIET_AFTER_S = 12.0
#: after the hog: time for the queues to drain and the hand-back to start before "stops" is judged
SETTLE_S = 3.0
SIDES = ("master", "slave")

pytestmark = pytest.mark.skipif(
    not all(shutil.which(x, path=str(ROOT / ".venv" / "bin"))
            for x in ("device", "phantom_sim", "observer", "controller", "delay_relay", "recorder")),
    reason="node console scripts not installed (bash scripts/setup.sh)")


def _hogs() -> list[subprocess.Popen]:
    """One busy loop per core (each its own process group, so it is stopped for sure)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
            for _ in range(os.cpu_count() or 2)]


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
    for p in procs:
        p.wait(timeout=10)


def run_with_hog(tmp: Path) -> dict:
    """The run; returns what the assertions need (also for a manual look: python this_file)."""
    # the scenario as it is, long enough that the simulator does not finish before --duration
    cfg = load_scenario(SCENARIO, overrides=["duration_s=120.0"])
    scenario = str(tmp / f"{SCENARIO}_hog.yaml")
    Path(scenario).write_text(cfg.to_yaml(), encoding="utf-8")
    duration = QUIET_BEFORE_S + HOG_S + QUIET_AFTER_S
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    proc = subprocess.Popen(["bash", str(ROOT / "scripts" / "run_all.sh"), scenario, "--realtime",
                             "--duration", f"{duration:g}", "--bag-dir", str(tmp), "--session", "hog"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    up = threading.Event()

    def _read():
        for line in proc.stdout:
            lines.append(line)
            if "nodes up; running" in line:
                up.set()

    reader = threading.Thread(target=_read, daemon=True)
    reader.start()
    hogs: list[subprocess.Popen] = []
    window = None
    try:
        assert up.wait(120), "".join(lines[-50:])
        time.sleep(QUIET_BEFORE_S)
        t0 = time.time_ns()
        hogs = _hogs()
        time.sleep(HOG_S)
        _stop(hogs)
        window = (t0, time.time_ns())
        rc = proc.wait(timeout=duration + 90)
    finally:
        _stop(hogs)
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
        reader.join(timeout=10)
    return {"rc": rc, "out": "".join(lines), "window": window, "bag": tmp / "hog",
            "scenario": scenario}


def _device_counts(bag: Path) -> dict[str, list[tuple[int, dict]]]:
    """Per side: (receive time ns, the device's /diagnostics values) in order."""
    out: dict[str, list] = {s: [] for s in SIDES}
    with BagReader(bag) as r:
        for m in r.decoded_messages("/diagnostics"):
            for st in m.msg.status:
                for s in SIDES:
                    if st.name == f"/{s}/device":
                        out[s].append((m.t_ns, {kv.key: kv.value for kv in st.values}))
    return out


def _count_at(series, t_ns: int, key: str) -> int:
    """The counter's value in the last report at or before ``t_ns`` (0 before the first)."""
    v = 0
    for t, vals in series:
        if t > t_ns:
            break
        v = int(vals.get(key, 0))
    return v


@pytest.fixture(scope="module")
def hog_run(tmp_path_factory):
    return run_with_hog(tmp_path_factory.mktemp("hog"))


def test_the_graph_survives_the_hog_and_stops_cleanly(hog_run):
    out = hog_run["out"]
    assert hog_run["rc"] == 0, out[-4000:]
    assert "all processes stopped cleanly" in out
    for bad in ("Traceback", "FATAL", "died", "diverged"):
        assert bad not in out, out[-4000:]


def test_both_devices_stay_within_their_range(hog_run):
    cfg = load_scenario(hog_run["scenario"])
    lo, hi = cfg.build_model().joint_limits()
    margin = BOUND_DEFAULTS["position_margin"]
    with BagReader(hog_run["bag"]) as r:
        for s in SIDES:
            q = np.array([m.msg.position for m in r.decoded_messages(f"/{s}/truth")])
            assert len(q) > RATE_HZ, s                   # at least a second of samples
            assert np.all(np.isfinite(q)), s
            assert np.all(q >= lo - margin) and np.all(q <= hi + margin), (s, q.min(0), q.max(0))


def _fraction_stale(series, a_ns: int, b_ns: int) -> tuple[float, int]:
    """(stale / (stale + accepted) of the commands between two reports, their number)."""
    st = _count_at(series, b_ns, "commands_rejected_stale") - _count_at(series, a_ns, "commands_rejected_stale")
    ok = _count_at(series, b_ns, "commands_accepted") - _count_at(series, a_ns, "commands_accepted")
    return (st / (st + ok) if st + ok else 0.0), st + ok


def test_stale_commands_rise_during_the_hog_and_recover_after_it(hog_run):
    t0, t1 = hog_run["window"]
    series = _device_counts(hog_run["bag"])
    start = min(t for s in SIDES for t, _ in series[s])
    end = max(t for s in SIDES for t, _ in series[s])
    assert end > t1 + (SETTLE_S + 5.0) * 1e9, "no device report well after the hog"
    rose = 0
    for s in SIDES:
        rose += (_count_at(series[s], t1 + int(1e9), "commands_rejected_stale")
                 - _count_at(series[s], t0, "commands_rejected_stale"))
        last = series[s][-1][1]
        # every stale command was a late answer (newer than the last accepted): each one put the
        # device on its safe torque at once
        assert int(last["commands_absent"]) == int(last["commands_rejected_stale"]), (s, last)
        before, n_before = _fraction_stale(series[s], start + int(2e9), t0)
        after, n_after = _fraction_stale(series[s], t1 + int(SETTLE_S * 1e9), end)
        assert n_before > 0 and n_after > 0, (s, n_before, n_after)
        assert after <= before + 0.05, (s, before, after)            # back to where it was
    assert rose > 0, "the hog made no command stale (not a test of degradation)"


def test_no_report_period_goes_without_a_torque(hog_run):
    """The device never let a report period of samples pass without sending a torque (its
    /diagnostics ERROR "no torque sent"): the controller's, or its own safe torque when that is
    late or missing. (Not every sample gets a torque of its own: with latest-wins a sample whose
    answer was skipped up the chain keeps the previous torque for its period, 2.4 % of the
    master's samples in one CI run here, so no per-sample ratio is asserted.)"""
    series = _device_counts(hog_run["bag"])
    for s in SIDES:
        samples = 0
        for _, vals in series[s]:
            n, o = int(vals.get("encoder_messages_last_period", 0)), int(vals.get("outputs_last_period", 0))
            assert not (n > 0 and o == 0), (s, vals)
            samples += n
        assert samples > RATE_HZ, (s, samples)


def test_the_bag_is_complete(hog_run):
    with BagReader(hog_run["bag"]) as r:
        assert r.complete and r.metadata is not None
        counts = r.counts
    for s in SIDES:
        for t in ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "hw/torque",
                  "outbound", "inbound"):
            assert counts.get(f"/{s}/{t}", 0) > 0, f"/{s}/{t}"
    assert (hog_run["bag"] / "scenario.yaml").is_file()


if __name__ == "__main__":          # a manual run: the figures the assertions look at
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        res = run_with_hog(Path(d))
        print("rc", res["rc"])
        t0, t1 = res["window"]
        ser = _device_counts(res["bag"])
        for s in SIDES:
            for t, vals in ser[s]:
                tag = "HOG" if t0 <= t <= t1 else "   "
                print(s, tag, f"{(t - t0) / 1e9:7.1f}", {k: vals.get(k) for k in (
                    "commands_accepted", "commands_rejected_stale", "commands_absent", "safe_outputs",
                    "skipped_commands")})
        with BagReader(res["bag"]) as r:
            for s in SIDES:
                q = np.array([m.msg.position for m in r.decoded_messages(f"/{s}/truth")])
                print(s, "q min", q.min(0), "max", q.max(0), "n", len(q))
