"""A run's output folder: metrics.json, timeseries.npz, scenario.yaml, run.mcap and the plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .results import Result

__all__ = ["write_outputs"]


def write_outputs(result: Result, out_dir, plots: bool = True, bag: bool = True) -> dict:
    """Write DIR/metrics.json, DIR/timeseries.npz, DIR/scenario.yaml, (unless ``bag`` is False)
    DIR/run.mcap + DIR/metadata.yaml (the run as the node graph records it,
    :func:`eaob_teleop.run.bag.write_run_bag`) and (unless ``plots`` is False) DIR/*.png.
    Returns {"metrics": path, "timeseries": path, "scenario": path, "bag": path or None,
    "plots": [...]}."""

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict = {}
    mpath = out / "metrics.json"
    mpath.write_text(json.dumps(result.metrics, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    paths["metrics"] = mpath
    flat = {"t": result.t, "q_d": result.q_d, "qd_d": result.qd_d, "qdd_d": result.qdd_d}
    for name, lp in result.loops.items():
        for key, arr in lp.arrays.items():
            if key in ("t", "q_d"):
                continue
            flat[f"{name}.{key}"] = arr
    npz = out / "timeseries.npz"
    np.savez_compressed(npz, **flat)
    paths["timeseries"] = npz
    spath = out / "scenario.yaml"
    spath.write_text(result.scenario.to_yaml(), encoding="utf-8")
    paths["scenario"] = spath
    paths["bag"] = None
    if bag:
        from .bag import write_run_bag

        paths["bag"] = write_run_bag(result, out)
    paths["plots"] = []
    if plots:
        from . import plots as _plots

        paths["plots"] = _plots.plot_result(result, out)
    return paths
