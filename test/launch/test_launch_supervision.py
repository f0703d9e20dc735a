"""scripts/run_all.sh takes its nodes along however it ends: SIGKILL of the launcher, a second
Ctrl-C 0.5 s after the first, SIGHUP (a closed terminal). After each, no process of the graph's
ROS domain is left 5 s later (the nodes arm a parent-death SIGTERM: nodes/runtime.die_with_parent;
the launcher is eaob_teleop.launch, which run_all.sh execs).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "test" / "nodes"))
from node_harness import domain_processes  # noqa: E402

pytestmark = pytest.mark.skipif(
    not all(shutil.which(x, path=str(ROOT / ".venv" / "bin"))
            for x in ("device", "phantom_sim", "observer", "controller", "delay_relay", "recorder")),
    reason="node console scripts not installed (bash scripts/setup.sh)")


def _domain_processes(domain: str, exclude: int) -> list[int]:
    return domain_processes(domain, (exclude,))


def _default_signals() -> None:
    """INT, TERM and HUP at their defaults in the launcher, as a terminal gives them (a test run
    under nohup or in the background would hand an ignored SIGHUP / SIGINT on, and a shell
    cannot trap a signal ignored at its start)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _start(tmp_path, domain: str, offset: int):
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = domain
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    log = tmp_path / f"run_all_{offset}.log"
    f = open(log, "w")
    proc = subprocess.Popen(["bash", str(ROOT / "scripts" / "run_all.sh"), "--realtime",
                             "--duration", "120", "--bag-dir", str(tmp_path), "--session",
                             f"s{offset}"], env=env, stdout=f, stderr=subprocess.STDOUT,
                            start_new_session=True,        # as from its own terminal:
                            preexec_fn=_default_signals)   # however this test run was started
    t_end = time.monotonic() + 90
    while "nodes up; running" not in log.read_text():
        assert proc.poll() is None, log.read_text()[-3000:]
        assert time.monotonic() < t_end, "the graph did not come up: " + log.read_text()[-3000:]
        time.sleep(0.2)
    pids = [int(p) for p in re.findall(r"started \S+ \(pid (\d+)\)", log.read_text())]
    assert len(pids) == 9
    return proc, f, log, pids


def _none_left(domain: str, launcher: int, timeout: float = 5.0) -> list[int]:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        left = _domain_processes(domain, launcher)
        if not left:
            return []
        time.sleep(0.2)
    return _domain_processes(domain, launcher)


def _cleanup(domain: str, launcher: int) -> None:
    for pid in _domain_processes(domain, launcher):      # a failed test must not leak a graph
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.parametrize("how", ["sigkill", "double_ctrl_c", "sighup"])
def test_no_node_outlives_the_launcher(tmp_path, how):
    domain = str(150 + (os.getpid() + ["sigkill", "double_ctrl_c", "sighup"].index(how)) % 80)
    proc, f, log, pids = _start(tmp_path, domain, ["sigkill", "double_ctrl_c", "sighup"].index(how))
    try:
        assert all(p in _domain_processes(domain, proc.pid) for p in pids)
        if how == "sigkill":
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        elif how == "double_ctrl_c":
            os.kill(proc.pid, signal.SIGINT)
            time.sleep(0.5)
            os.kill(proc.pid, signal.SIGINT)
            proc.wait(timeout=60)
            assert "signal while stopping: the stop goes on" in log.read_text()
        else:
            os.kill(proc.pid, signal.SIGHUP)
            proc.wait(timeout=60)
            assert "all processes stopped cleanly" in log.read_text(), log.read_text()[-3000:]
        left = _none_left(domain, proc.pid)
        assert left == [], f"left running 5 s after {how}: {left}\n" + log.read_text()[-2000:]
    finally:
        if proc.poll() is None:
            proc.kill()
        _cleanup(domain, proc.pid)
        f.close()
