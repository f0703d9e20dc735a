"""eaob_teleop.launch.supervise: which child's death stops the session (``exit_policy``).

No ROS here: ``Supervisor.supervise`` runs in a Python subprocess over stand-in children
(``Proc(NAME, ..., (fake_node, ...))``: a bash script that exits with a given status after a given
time, or runs until SIGINT / SIGTERM and then exits 0 like an rclpy node), and the graph-up wait
(``python -m eaob_teleop.launch.graph_up``) replaced by a shell command that reports the graph up
after a moment. Every stand-in writes what happens to it into a file, so the assertions do not depend on
when the output filters flush."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eaob_teleop.launch import exit_policy

ROOT = Path(__file__).resolve().parents[2]

FAKE_NODE = r"""#!/usr/bin/env bash
# fake_node NAME LIFE_S STATUS WAIT_UP: exit STATUS LIFE_S seconds after the graph is up (WAIT_UP=1:
# once $UP_FILE exists; 0: from its start); LIFE_S "-": run until SIGINT / SIGTERM, then exit 0
trap 'echo "$1 stopped" >> "$EVENTS"; exit 0' INT TERM
echo "$1 started" >> "$EVENTS"
if [[ "$4" == 1 ]]; then while [[ ! -e "$UP_FILE" ]]; do sleep 0.02; done; fi
if [[ "$2" == - ]]; then while :; do sleep 0.05; done; fi
sleep "$2"
echo "$1 exits $3" >> "$EVENTS"
exit "$3"
"""

DRIVER = r"""
import json, os, subprocess, sys
from eaob_teleop.launch import Proc, Supervisor

class Launcher(Supervisor):
    def _start_graph_up(self, duration):          # stands in for eaob_teleop.launch.graph_up
        return subprocess.Popen(["bash", "-c", 'sleep "$GRAPH_UP_S"; touch "$UP_FILE"'])

sup = Launcher("launch_test")
sup.install_signal_handlers()
for name, life, status, wait_up in json.loads(os.environ["SPECS"]):
    sup.start(Proc(name, ("/" + name,), (os.environ["FAKE"], name, life, str(status), str(wait_up))))
rc = sup.supervise(os.environ["DURATION"])
print(f"supervise returned {rc}", flush=True)
"""


def _pgrp(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()          # after "(comm)": state, ppid, pgrp, ...
    return None if fields[0] == "Z" else int(fields[2])


def _left_over(pids: list[int]) -> list[int]:
    """Processes still running in the process group of any started child (the child itself, its
    output filters, anything it left behind)."""
    groups = set(pids)
    return [int(p) for p in os.listdir("/proc") if p.isdigit() and _pgrp(int(p)) in groups]


def _supervise(tmp_path: Path, children: list[tuple[str, str, int, int]], duration: float,
               graph_up_s: float = 0.2) -> tuple[int, str, str, list[int], float]:
    """Run ``supervise DURATION`` over stand-in children (NAME, LIFE_S, STATUS, WAIT_UP).

    Returns the driver's output, the events file, supervise's return value, the children's pids
    and the wall time; asserts that nothing of the children is left running afterwards."""
    fake = tmp_path / "fake_node"
    fake.write_text(FAKE_NODE)
    fake.chmod(0o755)
    events = tmp_path / "events"
    events.write_text("")
    env = dict(os.environ, SPECS=json.dumps(children), FAKE=str(fake), EVENTS=str(events),
               UP_FILE=str(tmp_path / "up"), GRAPH_UP_S=str(graph_up_s), DURATION=str(duration),
               STOP_TIMEOUT_S="5")
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", DRIVER], env=env, capture_output=True, text=True,
                          timeout=60)
    elapsed = time.monotonic() - t0
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out                  # the driver itself ran to its end
    m = re.search(r"supervise returned (\d+)", out)
    assert m, out
    pids = [int(p) for p in re.findall(r"\[launch_test\] started \S+ \(pid (\d+)\)", out)]
    assert len(pids) == len(children), out
    deadline = time.monotonic() + 5.0                 # output filters end a moment after their node
    while _left_over(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _left_over(pids) == [], f"left running: {_left_over(pids)}\n{out}"
    return int(m.group(1)), out, events.read_text(), pids, elapsed


def test_a_non_critical_exit_is_reported_and_the_session_runs_to_its_end(tmp_path):
    rc, out, events, pids, elapsed = _supervise(tmp_path, [
        ("recorder", "0.5", 3, 1), ("delay_relay", "-", 0, 1), ("master/device", "-", 0, 1),
        ("master/observer", "-", 0, 1), ("master/controller", "-", 0, 1), ("phantom_sim", "-", 0, 1)],
        duration=2)
    assert rc == 1, out                                                    # degraded
    assert re.search(r"\[launch_test\] recorder \(pid \d+\) exited with status 3; the session continues: "
                     r"nothing more is recorded\n", out), out
    assert out.count("the session continues") == 1, out
    # every other node ran on until the duration was over and was then stopped by supervise
    assert "stopping (duration 2 s over): delay_relay master/device master/observer master/controller " \
           "phantom_sim\n" in out, out
    for name in ("delay_relay", "master/device", "master/observer", "master/controller", "phantom_sim"):
        assert f"{name} stopped\n" in events, events
    assert "recorder exits 3\n" in events
    assert re.search(r"DEGRADED: the session went on without recorder \(pid \d+, status 3\); ", out), out
    assert "the remaining processes stopped cleanly" in out and "FAILED" not in out, out
    assert 2.0 <= elapsed < 30.0


@pytest.mark.parametrize("name", ["master/controller", "slave/site", "master/gripper"])  # the last: unknown
def test_a_critical_exit_stops_everything_at_once(tmp_path, name):
    rc, out, events, pids, elapsed = _supervise(tmp_path, [
        ("recorder", "-", 0, 1), ("delay_relay", "-", 0, 1), ("slave/observer", "-", 0, 1),
        (name, "0.3", 4, 1), ("phantom_sim", "-", 0, 1)], duration=60)
    assert rc == 1, out
    assert re.search(rf"FAILED: {re.escape(name)} \(pid \d+\) exited with status 4; see its output above\n",
                     out), out
    assert f"stopping (FAILED: {name} (pid " in out, out
    for other in ("recorder", "delay_relay", "slave/observer", "phantom_sim"):
        assert f"{other} stopped\n" in events, events
    assert "the session continues" not in out and "DEGRADED" not in out, out
    assert elapsed < 30.0                                  # long before the 60 s duration


def test_with_every_child_gone_the_session_ends_degraded(tmp_path):
    # run_recorder.sh without --duration: the recorder is all there is; nothing is left to wait for
    rc, out, events, pids, elapsed = _supervise(tmp_path, [("recorder", "0.3", 2, 0)], duration=0)
    assert rc == 1, out
    assert "recorder (pid" in out and "the session continues: nothing more is recorded" in out, out
    assert "stopping (no process left): nothing left" in out, out
    assert "DEGRADED: the session went on without recorder (pid" in out, out
    assert elapsed < 30.0


def test_a_non_critical_exit_before_the_graph_is_up_is_a_failed_start(tmp_path):
    rc, out, events, pids, elapsed = _supervise(tmp_path, [
        ("master/device", "-", 0, 0), ("master/observer", "0.2", 1, 0), ("master/controller", "-", 0, 0)],
        duration=5, graph_up_s=1.0)
    assert rc == 1, out
    assert re.search(r"FAILED: master/observer \(pid \d+\) exited with status 1 before every node was up; ",
                     out), out
    assert "the session continues" not in out and "running 5 s" not in out, out
    assert "master/device stopped\n" in events and "master/controller stopped\n" in events, events


def test_exit_policy_table():
    names = ["recorder", "delay_relay", "master/observer", "slave/observer", "recorder+relay",
             "master/device", "slave/device", "master/controller", "slave/controller", "master/site",
             "slave/site", "all", "sim+sites", "phantom_sim", "master/phantom_sim", "slave/phantom_sim",
             "observer", "master/recorder", "nonsense", ""]
    got = {n: exit_policy(n) for n in names}
    assert got["recorder"] == "continue: nothing more is recorded"
    assert got["delay_relay"].startswith("continue: the link is down; the controllers go to their safe torque "
                                         "on their link timeout")
    for side in ("master", "slave"):
        assert got[f"{side}/observer"] == ("continue: no estimates, so the controller sends no commands and the "
                                           "device's watchdog applies zero torque plus damping")
    assert got["recorder+relay"].startswith("continue: nothing more is recorded and the link is down")
    critical = [n for n in names if not got[n].startswith("continue: ")]
    assert all(got[n] == "stop" for n in critical)
    # the critical ones, and every name not in the table (a bare "observer" is no name start uses)
    assert critical == names[5:]
