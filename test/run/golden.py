"""Every scenario's results, recorded before the layout redesign (issue 11) and compared after.

Each scenario file runs in-process through ``eaob-scenario run NAME --set duration_s=0.5``: its
metrics.json (without the wall-clock keys) and a SHA-256 of every array of its timeseries.npz.
``python test/run/golden.py --record`` rewrites ``golden_metrics.json`` (only when the results
are meant to change, with the reason in the commit). The compiled paths that ran are recorded
too, and a fingerprint of this machine's arithmetic (the arrays of 0.05 s runs of one scenario
per model): the results are bit-identical only on the same paths and the same arithmetic (the
IEAOB kernel's step equals the numpy reference to ~1e-9, not bit for bit; another BLAS build or
-march rounds numpy's products or the kernels' contractions differently).
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden_metrics.json"
DURATION_S = 0.5
#: entries that describe the run's machine, not its result: wall-clock figures and which
#: compiled paths ran (recorded separately, as ``paths``)
WALL_KEYS = ("wall_time_s", "wall_s_per_sim_s", "us_per_step", "native")
#: metrics.json keys added after the recording (issue 13), as paths (``*``: every key there).
#: test_golden compares every other key to the recording exactly as before (a recording that
#: has one of these compares it too) and checks these by their definitions
#: (test_golden.check_added_keys): the channel's loss rate, the delay bound the stability
#: conditions take per direction, and the bounds each law took.
ADDED_KEYS = (("channel", "*", "loss_rate"), ("channel", "*", "delay_bound_s"),
              ("channel", "*", "delay_bound_quantile"), ("stability_delay_bounds",))


def strip_wall(o):
    """``o`` without the wall-clock and machine entries (they differ from run to run)."""
    if isinstance(o, dict):
        return {k: strip_wall(v) for k, v in o.items() if k not in WALL_KEYS}
    if isinstance(o, list):
        return [strip_wall(v) for v in o]
    return o


def without_added(got: dict, want: dict) -> dict:
    """``got`` (a metrics dict) without the :data:`ADDED_KEYS` that ``want`` (the recording)
    does not have; every other entry, and an added key the recording has, is kept."""

    def strip(g, w, path):
        if not isinstance(g, dict) or not isinstance(w, dict):
            return g
        head, rest = path[0], path[1:]
        out = dict(g)
        for k in (list(g) if head == "*" else [head] if head in g else []):
            if not rest:
                if k not in w:
                    del out[k]
            elif k in w:
                out[k] = strip(g[k], w[k], rest)
        return out

    for path in ADDED_KEYS:
        got = strip(got, want, path)
    return got


def array_digest(path: Path) -> dict[str, str]:
    """SHA-256 of each array of an .npz (dtype, shape and bytes)."""
    out = {}
    with np.load(path) as z:
        for name in sorted(z.files):
            a = np.ascontiguousarray(z[name])
            h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
            out[name] = h.hexdigest()
    return out


def paths_in_use() -> dict[str, bool]:
    """Which compiled paths this process runs (the results depend on them)."""
    from eaob_teleop import native

    status = native.status()
    return {"ieaob_kernel": status["ieaob"] == "loaded", "plant_kernel": status["plant"] == "loaded"}


#: one scenario per model (and the UD form), run for CANARY_S to fingerprint the arithmetic
CANARIES = ("thesis_4_4_3", "thesis_4_3_4", "thesis_5_4_3", "phantom_3dof_delayed", "thesis_5_3")
CANARY_S = 0.05


def fingerprint() -> str:
    """A SHA-256 over the timeseries of short runs of :data:`CANARIES` on this machine."""
    h = hashlib.sha256()
    with tempfile.TemporaryDirectory() as tmp:
        for name in CANARIES:
            got = run_one(name, Path(tmp), duration_s=CANARY_S)
            h.update(json.dumps(got["arrays"], sort_keys=True).encode())
    return h.hexdigest()


def run_one(name: str, out_root: Path, duration_s: float = DURATION_S) -> dict:
    """One scenario's stripped metrics and array digests."""
    from eaob_teleop.cli.scenario import main

    out = out_root / name
    rc = main(["run", name, "--set", f"duration_s={duration_s}", "--out", str(out), "--no-plots",
               "--no-bag", "--progress", "never", "--quiet"])
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    return {"rc": rc, "metrics": strip_wall(metrics), "arrays": array_digest(out / "timeseries.npz")}


def scenario_names() -> list[str]:
    import eaob_teleop

    folder = Path(eaob_teleop.__file__).resolve().parents[1] / "config" / "scenarios"
    return sorted(p.stem for p in folder.glob("*.yaml"))


def record() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        results = {name: run_one(name, Path(tmp)) for name in scenario_names()}
    doc = {"duration_s": DURATION_S, "paths": paths_in_use(), "fingerprint": fingerprint(),
           "scenarios": results}
    GOLDEN.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"recorded {len(results)} scenarios to {GOLDEN}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python test/run/golden.py --record")
    record()
