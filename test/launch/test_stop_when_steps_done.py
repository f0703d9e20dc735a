"""scripts/_launch.sh stop_when_steps_done: shows phantom_sim's lockstep progress lines while the
graph runs (each once), and stops the graph once every step is done (demo.sh, record_sample.sh)."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

from eaob_teleop.nodes.phantom_sim import progress_line

ROOT = Path(__file__).resolve().parents[2]


def test_progress_line():
    assert progress_line(3000, 12001, 10.0) == "lockstep: 3000 of 12001 steps (300 steps/s, ~30 s left)"
    assert progress_line(0, 10, 0.0).endswith("(0 steps/s, ~inf s left)")


def test_progress_is_shown_and_the_graph_stopped_when_done(tmp_path):
    log = tmp_path / "graph.log"
    log.write_text("[run_all] all 9 nodes up\n")
    graph = subprocess.Popen(["sleep", "60"], preexec_fn=lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL))
    watcher = subprocess.Popen(
        ["bash", "-c", f'source scripts/_launch.sh; stop_when_steps_done {graph.pid} "{log}" 0'],
        cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        with log.open("a") as f:
            for line in (progress_line(1000, 3001, 5.0), progress_line(2000, 3001, 10.0)):
                f.write(f"[phantom_sim] [INFO] [1.0] [phantom_sim]: {line}\n")
                f.flush()
                time.sleep(1.2)                       # the watcher polls every 0.5 s
            f.write("[phantom_sim] [INFO] [2.0] [phantom_sim]: lockstep: 3001 steps done (t = 3.000000 s)\n")
        _, err = watcher.communicate(timeout=20)
        assert watcher.returncode == 0
        assert graph.wait(timeout=10) == -signal.SIGTERM
        shown = [ln for ln in err.splitlines() if "graph:" in ln]
        assert shown == ["[bash] graph: 1000 of 3001 steps (200 steps/s, ~10 s left)",
                         "[bash] graph: 2000 of 3001 steps (200 steps/s, ~5 s left)"]
    finally:
        for p in (graph, watcher):
            if p.poll() is None:
                p.kill()
                p.wait()
