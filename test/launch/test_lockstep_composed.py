"""Lockstep composed as users start it, in real processes: `run_all.sh SCENARIO --lockstep
--composed sites` (each site's device, observer and controller in one `site` process, the relay,
recorder and phantom_sim beside them) and `--composed all` (every node in one process) equal the
offline runner bit for bit: every estimate field, both torques, the plant states and encoder
samples of every step, with no lockstep timeout and every step answered on the relay's tick.

Each composed process drives its nodes' clocks from one /clock subscription (site.share_sim_time)
and each controller answers estimate k only after the relay's /relay/tick k (its
lockstep_wait_relay): what these runs exercise beside the separate processes of test_hosts.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from eaob_teleop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "test" / "integration"))
from lockstep_reference import bag_messages as _messages, max_differences, offline_with_estimates  # noqa: E402

SIDES = ("master", "slave")
DURATION = 1.2                     # past t = 1 s: the nodes' 1 Hz diagnostics


def _scenario(tmp_path) -> Path:
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "thesis_5_4_3.yaml").read_text())
    data["duration_s"] = DURATION
    path = tmp_path / "thesis_5_4_3_short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run(tmp_path, composition: str, scenario: Path) -> str:
    """run_all.sh --lockstep --composed COMPOSITION until phantom_sim's last step, a drain, then
    Ctrl-C (as demo.sh stops it); the log."""
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    log_path = tmp_path / "run_all.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            ["bash", str(ROOT / "scripts" / "run_all.sh"), str(scenario), "--lockstep", "--composed",
             composition, "--duration", "240", "--bag-dir", str(tmp_path / "bags"), "--session", "s"],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        t_end = time.monotonic() + 240.0
        while "steps done" not in log_path.read_text(errors="replace"):
            assert proc.poll() is None, log_path.read_text(errors="replace")[-3000:]
            assert time.monotonic() < t_end, log_path.read_text(errors="replace")[-3000:]
            time.sleep(0.2)
        time.sleep(3.0)                               # the last messages into the bag
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            rc = proc.wait(timeout=60.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            rc = proc.wait()
    text = log_path.read_text(errors="replace")
    assert rc == 0, text[-3000:]
    return text


def _last_status(msgs, name: str) -> dict:
    found = [{kv.key: kv.value for kv in st.values}
             for m in msgs.get("/diagnostics", []) for st in m.status if st.name == name]
    assert found, f"no /diagnostics from {name}"
    return found[-1]


@pytest.mark.parametrize("composition", ["sites", "all"])
def test_lockstep_composed_equals_the_offline_runner(tmp_path, composition):
    scenario = _scenario(tmp_path)
    text = _run(tmp_path, composition, scenario)
    assert "Traceback" not in text
    rates = [line for line in text.splitlines() if "steps/s" in line]
    print(f"lockstep --composed {composition}:", rates[-1] if rates else "(no progress line)")
    off, kept = offline_with_estimates(load_scenario(str(scenario)))
    msgs = _messages(tmp_path / "bags" / "s")
    worst = max_differences(msgs, off, kept)
    bad = {k: v for k, v in worst.items() if v != 0.0}
    assert not bad, bad
    sim = _last_status(msgs, "/phantom_sim")
    assert int(sim["lockstep_timeouts_master"]) == int(sim["lockstep_timeouts_slave"]) == 0, sim
    for s in SIDES:
        ctl = _last_status(msgs, f"/{s}/controller")
        assert int(ctl["relay_tick_timeouts"]) == int(ctl["late_deliveries"]) == 0, ctl
