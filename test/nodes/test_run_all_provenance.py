"""Session provenance: scripts/run_all.sh saves the resolved scenario into the session directory
(``bags/<session>/scenario.yaml``, the format of ``eaob-scenario run``'s DIR/scenario.yaml), and the
bag tools (reader, metadata.yaml, repair) do not mind the extra file."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from eaob_teleop.bag import BagReader, load_metadata, repair
from eaob_teleop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SAVE = ROOT / "scripts" / "_save_scenario.py"
PARAMS = [ROOT / "config" / "nodes" / f for f in ("phantom_sim.yaml", "delay_relay.yaml",
                                                  "controller_master.yaml", "controller_slave.yaml")]
HAVE_NODES = all(shutil.which(x, path=str(ROOT / ".venv" / "bin"))
                 for x in ("device", "phantom_sim", "observer", "controller", "delay_relay", "recorder"))


def _env() -> dict:
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)      # a graph of its own
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def test_save_scenario_writes_what_load_scenario_reads_back(tmp_path):
    out = tmp_path / "scenario.yaml"
    proc = subprocess.run([sys.executable, str(SAVE), "thesis_5_4_3", str(out), *map(str, PARAMS)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    # the same text as eaob-scenario's DIR/scenario.yaml, plus the per-node overrides as comments
    cfg = load_scenario("thesis_5_4_3")
    head, _, body = cfg.to_yaml().partition("\n")
    assert text.startswith(head + "\n") and text.endswith(body)
    assert "#   /phantom_sim: runner.divergence_bound=50.0\n" in text
    back = load_scenario(out)
    assert back.data == cfg.data and back.data["duration_s"] == 12.0
    assert not (tmp_path / "scenario.yaml.tmp").exists()


def test_save_scenario_bad_name_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, str(SAVE), "no_such_scenario", str(tmp_path / "s.yaml")],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "no_such_scenario" in proc.stderr
    assert not (tmp_path / "s.yaml").exists()


def test_run_all_refuses_a_session_that_holds_a_bag(tmp_path):
    sess = tmp_path / "old"
    sess.mkdir()
    (sess / "old_0.mcap").write_bytes(b"x")
    (sess / "scenario.yaml").write_text("kept\n")
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), "sample_session", "--lockstep",
                           "--bag-dir", str(tmp_path), "--session", "old"],
                          env=_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "already holds a bag" in proc.stderr
    assert "started" not in proc.stderr                       # nothing was started
    assert (sess / "scenario.yaml").read_text() == "kept\n"   # the old session's file untouched


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    if not HAVE_NODES:
        pytest.skip("node console scripts not installed (bash scripts/setup.sh)")
    bag_dir = tmp_path_factory.mktemp("prov")
    # 6 s of wall time from "all nodes up": the lockstep handshake (every subscription matched)
    # took up to 2.9 s of the former 3 s on a loaded 2-vCPU host, leaving 0 steps recorded
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_all.sh"), "sample_session", "--lockstep",
                           "--duration", "6", "--bag-dir", str(bag_dir), "--session", "s"],
                          env=_env(), capture_output=True, text=True, timeout=180)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert f"scenario saved to {bag_dir}/s/scenario.yaml" in out
    return bag_dir / "s"


def test_recorded_session_holds_the_resolved_scenario(session):
    assert sorted(p.name for p in session.iterdir()) == ["metadata.yaml", "s_0.mcap", "scenario.yaml"]
    saved = load_scenario(session / "scenario.yaml")
    assert saved.data == load_scenario("sample_session").data
    assert saved.duration_s == 3.0 and saved.data["environment"][0]["point"][0] == -0.038
    # the recorder wrote a valid bag next to it: metadata.yaml names only the MCAP
    meta = load_metadata(session)
    assert meta["relative_file_paths"] == ["s_0.mcap"]
    with BagReader(session) as r:
        assert r.complete and r.metadata is not None
        n_clock = r.counts["/clock"]
        # the graph is stopped mid-run (--duration 6): the step in flight at the stop may have
        # its /clock recorded but not yet its encoder sample
        assert n_clock > 10 and n_clock - 1 <= r.counts["/master/hw/encoder"] <= n_clock


def test_repair_of_a_killed_session_keeps_scenario_yaml(session, tmp_path):
    bag = tmp_path / "s"
    shutil.copytree(session, bag)
    scenario = (bag / "scenario.yaml").read_bytes()
    mcap = bag / "s_0.mcap"
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    end = max(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    total = summary.statistics.message_count
    # a killed recorder: every chunk written, then part of a record, no summary, no metadata.yaml
    mcap.write_bytes(mcap.read_bytes()[: end + 5])
    (bag / "metadata.yaml").unlink()
    report = repair(bag)
    assert not report.was_complete and report.metadata_written
    assert report.recovered_messages == total and report.chunks_recovered == len(summary.chunk_indexes)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "s_0.mcap", "scenario.yaml"]
    assert (bag / "scenario.yaml").read_bytes() == scenario
    with BagReader(bag) as r:
        assert r.complete and r.message_count == report.recovered_messages
