"""scripts/run_all.sh as users start it: every process of the graph starts, runs, and stops
cleanly at the end of --duration (exit 0, no process left behind)."""

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NODES = ["recorder", "delay_relay", "master/device", "master/observer", "master/controller",
         "slave/device", "slave/observer", "slave/controller", "phantom_sim"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                                       # a zombie is not a running process
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not all(shutil.which(x, path=str(ROOT / ".venv" / "bin"))
                            for x in ("device", "phantom_sim", "observer", "controller", "delay_relay")),
                    reason="device / phantom_sim / observer / controller / delay_relay console scripts "
                           "not installed (bash scripts/setup.sh)")
def test_run_all_realtime_starts_everything_and_stops_cleanly(tmp_path):
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)      # a graph of its own
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    t0 = time.monotonic()
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), "--realtime", "--duration", "3",
                           "--bag-dir", str(tmp_path), "--session", "s"],
                          env=env, capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    started = dict(re.findall(r"\[run_all\] started (\S+) \(pid (\d+)\)", out))
    assert sorted(started) == sorted(NODES), out[-2000:]
    assert "all 9 nodes up; running 3 s" in out
    assert "all processes stopped cleanly" in out
    assert "Traceback" not in out, out[-4000:]
    assert time.monotonic() - t0 >= 3.0
    left = [name for name, pid in started.items() if _alive(int(pid))]
    assert left == [], f"orphan processes: {left}"
    meta = (tmp_path / "s" / "metadata.yaml").read_text()
    for topic in ("/master/torque_cmd", "/slave/inbound", "/master/inbound", "/relay/stats"):
        assert f"name: {topic}\n" in meta, topic                # the graph ran end to end


def test_run_all_rejects_a_bad_option():
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), "--bogus"],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "unknown option: --bogus" in proc.stderr and "usage:" in proc.stderr
