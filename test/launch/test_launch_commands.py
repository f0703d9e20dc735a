"""The launcher starts what the bash scripts started: for every configuration of run_all.sh,
run_master.sh, run_slave.sh, run_relay.sh and run_recorder.sh (mode, composition, recording,
--sim, scenario), the same processes with the same start names, argv, node names (what the
duration waits for), saved scenario and messages; the graph benchmark's commands too. No ROS:
starting, saving and supervising are recorded, not done.

data/scripts_commands.json was recorded from the bash scripts before they became wrappers
(commit dfbebf9: _launch.sh's ``start``, ``supervise`` and ``save_scenario`` replaced by functions
that print their arguments, nproc = 2); data/bench_commands.json is the old
``bench._graph_commands`` for each configuration (max_steps 3000). Deliberate changes since, in
both: the device's joint_names are the model's physical joints (``[joint1,joint3]`` for the
2-DOF Phantom scenarios, the scripts said ``[joint1,joint2]``; issue 13), run_all /
run_master / run_slave's usage names ``--key-file FILE`` (issue 14), and in lockstep the
controllers wait for the relay's tick instead of phantom_sim (``lockstep_wait_relay:=true``
moved from phantom_sim's argv to each lockstep controller's; realtime issue)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from eaob_teleop.launch import cli, graph, graph_processes
from eaob_teleop.launch.supervise import Supervisor

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
CASES = json.loads((DATA / "scripts_commands.json").read_text().replace("{ROOT}", str(ROOT)))


def _ids(case):
    return f"{case['script']} {' '.join(a or repr(a) for a in case['args'])}"


def _dry_run(case, monkeypatch, capfd) -> tuple[int, list[dict], list[str], str]:
    """Run the launcher's CLI on the case with nothing started; the events as the recording has them."""
    events: list[dict] = []
    monkeypatch.setattr(graph, "usable_cpus", lambda: 2)
    monkeypatch.setattr(cli, "save_scenario", lambda sup, scenario, bag_dir, session:
                        events.append({"save": [bag_dir, session]}))

    def start(self, proc):
        events.append({"argv": list(proc.argv), "node": proc.nodes[0], "start": proc.name})
        self.graph_nodes += proc.nodes

    def supervise(self, duration="0"):
        events.append({"graph_nodes": list(self.graph_nodes), "supervise": duration})
        return 0

    monkeypatch.setattr(Supervisor, "start", start)
    monkeypatch.setattr(Supervisor, "supervise", supervise)
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.setattr(cli, "ROOT", ROOT)
    rc = cli.main([case["script"][:-3], *case["args"]])
    out, err = capfd.readouterr()
    events += [{"stdout": line} for line in out.splitlines()]
    return rc, events, err.splitlines()


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_the_launcher_starts_what_the_scripts_started(case, monkeypatch, capfd):
    rc, events, err = _dry_run(case, monkeypatch, capfd)
    want = case["events"]
    if case["args"] == [] and case["script"] == "run_all.sh":     # the default session: UTC time now
        stamp = re.compile(r"session_\d{8}_\d{6}")
        events = json.loads(stamp.sub("session_T", json.dumps(events)))
        want = json.loads(stamp.sub("session_T", json.dumps(want)))
    assert (rc, events) == (case["rc"], want)
    assert err == case["stderr"]


BENCH = json.loads((DATA / "bench_commands.json").read_text().replace("{ROOT}", str(ROOT)))


@pytest.mark.parametrize("key", sorted(BENCH))
def test_the_benchmark_graph_is_the_scripts_graph(key, monkeypatch):
    """The old benchmark's commands, but for ``lockstep_wait_relay:=true`` (phantom_sim had it
    there, where it only acts in lockstep; it has moved to the lockstep controllers) and the
    order of ``max_steps``: run_all.sh --realtime --bag-dir BAG --session graph with max_steps."""
    monkeypatch.setattr(graph, "usable_cpus", lambda: 2)
    config, scenario = key.split()
    got = graph_processes(config, scenario, bag_dir="/BAG", session="graph", max_steps=3000)
    want = BENCH[key]
    assert [p.name for p in got] == [w[0] for w in want]
    assert [list(p.nodes) for p in got] == [w[1] for w in want]
    for p, (_, _, argv) in zip(got, want):
        got_argv = list(p.argv)
        i = got_argv.index("lockstep_wait_relay:=true") if "lockstep_wait_relay:=true" in got_argv else None
        if i is not None:
            del got_argv[i - 1:i + 1]
        assert got_argv == argv


def test_a_scenario_that_does_not_load_fails_before_anything_starts(monkeypatch, capfd):
    rc, events, err = _dry_run({"script": "run_master.sh", "args": ["--scenario", "no_such_scenario"]},
                               monkeypatch, capfd)
    assert rc == 1 and events == []
    assert err[-1] == "[run_master] FAILED: scenario no_such_scenario does not load"
