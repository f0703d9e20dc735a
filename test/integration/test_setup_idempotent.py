"""scripts/setup.sh is idempotent and fast when nothing changed (scripts/test.sh ran it already).

Also: the pins in setup.py's install_requires agree with requirements.lock.
"""
import importlib.metadata
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SETUP = ROOT / "scripts" / "setup.sh"
LIMIT_S = 15.0
STEP_RE = re.compile(r"^\[setup\] step (\d+)/(\d+): (.*)$")


def run_setup():
    env = dict(os.environ)
    env.pop("EAOB_SETUP_FORCE", None)
    t0 = time.monotonic()
    proc = subprocess.run(["bash", str(SETUP)], cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=900)
    return proc, time.monotonic() - t0


def steps_and_outcomes(output):
    """[(step number, total, title, [lines printed under that step])]"""
    steps = []
    for line in output.splitlines():
        m = STEP_RE.match(line)
        if m:
            steps.append((int(m.group(1)), int(m.group(2)), m.group(3), []))
        elif steps and line.startswith("[setup]     "):
            steps[-1][3].append(line.strip())
    return steps


def test_second_setup_run_skips_every_step_quickly():
    # A first run brings the tree up to date if something changed since scripts/test.sh ran setup
    # (another file edited meanwhile); the run after it must then find nothing to do.
    first, _ = run_setup()
    assert first.returncode == 0, first.stdout
    second, elapsed = run_setup()
    out = second.stdout
    assert second.returncode == 0, out
    assert elapsed < LIMIT_S, "second setup run took %.1f s:\n%s" % (elapsed, out)

    steps = steps_and_outcomes(out)
    assert steps, out
    total = steps[0][1]
    assert [s[0] for s in steps] == list(range(1, total + 1)), out  # every step announced, in order
    for number, _, title, lines in steps:
        assert lines and all("up to date, skipped" in line for line in lines), (
            "step %d (%s) was not skipped:\n%s" % (number, title, out))
    assert "FAILED" not in out
    assert re.search(r"^\[setup\] done in [0-9.]+ s", out, re.M), out

    stamp = (ROOT / ".venv" / ".eaob_setup_stamp").read_text().split()
    for key in ("packages", "cmake-paths", "msg", "package"):
        assert key in stamp[0::2], stamp


def _norm(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def test_install_requires_pins_match_the_lock():
    lock = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            lock[_norm(name.split("[")[0])] = version
    requires = importlib.metadata.requires("eaob_teleop") or []
    runtime = [r for r in requires if "extra ==" not in r]
    assert {_norm(re.split(r"[=<>!~ ]", r, 1)[0]) for r in runtime} == {
        "numpy", "pin", "filterpy", "mcap", "mcap-ros2-support", "matplotlib", "pyyaml"}
    for req in runtime:
        name, version = req.replace(" ", "").split("==")
        assert lock[_norm(name)] == version, (req, lock.get(_norm(name)))
        assert importlib.metadata.version(name) == version, req


def test_venv_is_this_interpreter():
    # the suite runs in the venv that setup.sh made
    assert Path(sys.prefix).resolve() == (ROOT / ".venv").resolve()
