"""``eaob-bench scenario``: wall seconds per simulated second of the offline bilateral runner
(run_bilateral) on one scenario, one process, one core; the median of interleaved runs against
the reference paths (``run_bilateral(reference=True)``: Python RK4 plants, numpy IEAOB step) and
their ratio (``speedup_vs_baseline``, which load on the machine affects far less than the absolute
figure); optionally the per-step cost of each component and a cProfile top.

Why: the runner is what every scenario, test and sweep spends its time in.
"""

from __future__ import annotations

import contextlib
import cProfile
import importlib
import io
import os
import pstats
import statistics
import time

from .. import native
from ..scenario import load_scenario
from ..run.bilateral import run_bilateral

__all__ = ["SCENARIO_COMPONENTS", "bench_scenario"]


#: the per-step calls ``bench_scenario(components=True)`` times: (module, class, method, label)
SCENARIO_COMPONENTS = (
    ("eaob_teleop.estimation.ieaob", "IEAOB", "step", "observer"),
    ("eaob_teleop.sim.sensors", "Encoder", "measure", "encoder"),
    ("eaob_teleop.control._common", "BilateralLaw", "torque", "law"),
    ("eaob_teleop.sim.plant", "Plant", "step", "plant"),
    ("eaob_teleop.network.channel", "Channel", "send", "channel"),
    ("eaob_teleop.network.channel", "Channel", "latest", "channel"),
    ("eaob_teleop.sim.recording", "Recorder", "estimate", "recording"),
    ("eaob_teleop.sim.plant", "Plant", "env_series", "truth_after_run"),
)


def _timed_components(totals: dict):
    """Context: wrap the methods of :data:`SCENARIO_COMPONENTS` with a perf_counter_ns timer
    that adds into ``totals[label]``; restores the classes on exit."""
    @contextlib.contextmanager
    def ctx():
        saved = []
        clock = time.perf_counter_ns
        try:
            for mod, cls_name, meth, label in SCENARIO_COMPONENTS:
                cls = getattr(importlib.import_module(mod), cls_name)
                orig = cls.__dict__[meth]
                totals.setdefault(label, 0)

                def wrapper(*a, _f=orig, _label=label, **kw):
                    t0 = clock()
                    try:
                        return _f(*a, **kw)
                    finally:
                        totals[_label] += clock() - t0

                saved.append((cls, meth, orig))
                setattr(cls, meth, wrapper)
            yield totals
        finally:
            for cls, meth, orig in reversed(saved):
                setattr(cls, meth, orig)

    return ctx()


def bench_scenario(name: str = "phantom_3dof_delayed", duration_s: float | None = 4.0,
                   profile: bool = False, repeats: int = 3, baseline: bool = True,
                   components: bool = False) -> dict:
    """Wall seconds per simulated second of the bilateral runner on ``name`` (one process, one
    core) over ``duration_s`` simulated seconds (None: the file's duration), the median of
    ``repeats`` runs; with ``baseline`` as many runs of the reference paths
    (``run_bilateral(reference=True)``: Python RK4 plants, numpy IEAOB step) interleaved with them
    in this process, and their ratio (``speedup_vs_baseline``), which load on the machine affects
    far less than the absolute figure. ``components``: one more (instrumented, so slower) run
    with the per-step calls of :data:`SCENARIO_COMPONENTS` timed, in us per step
    (``other`` is the rest of the loop: packets, checks, recording of the plant state).
    ``profile``: the top of a cProfile (tottime) as text."""
    overrides = [] if duration_s is None else [f"duration_s={duration_s}"]
    cfg = load_scenario(name, overrides)
    out: dict = {"name": name, "native": native.status()}
    if profile:
        pr = cProfile.Profile()
        pr.enable()
        run_bilateral(cfg, progress=False)
        pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(15)
        out["profile"] = buf.getvalue()
    load0 = os.getloadavg()[0]
    fast, ref = [], []
    res = None
    for _ in range(max(1, int(repeats))):    # interleaved: a change of load hits both alike
        t0 = time.perf_counter()
        res = run_bilateral(cfg, progress=False)
        fast.append(time.perf_counter() - t0)
        if baseline:
            t0 = time.perf_counter()
            run_bilateral(cfg, progress=False, reference=True)
            ref.append(time.perf_counter() - t0)
    sim = max(res.t_end_s, 1e-9)
    steps = max(res.t.shape[0], 1)
    wall = statistics.median(fast)
    out.update({"wall_s_per_sim_s": wall / sim, "sim_s": sim, "wall_s": wall, "stable": res.stable,
                "us_per_step": 1e6 * wall / steps, "runs": len(fast),
                "wall_s_per_sim_s_runs": [w / sim for w in fast]})
    if baseline:
        wref = statistics.median(ref)
        out.update({"baseline": "run_bilateral(reference=True): Python RK4 plants, numpy IEAOB step",
                    "baseline_wall_s_per_sim_s": wref / sim,
                    "baseline_wall_s_per_sim_s_runs": [w / sim for w in ref],
                    "speedup_vs_baseline": statistics.median(r / f for r, f in zip(ref, fast))})
    if components:
        totals: dict = {}
        with _timed_components(totals):
            t0 = time.perf_counter()
            r2 = run_bilateral(cfg, progress=False)
            w2 = time.perf_counter() - t0
        n2 = max(r2.t.shape[0], 1)
        comp = {k: v * 1e-3 / n2 for k, v in totals.items()}
        comp["total_instrumented"] = 1e6 * w2 / n2
        comp["other"] = comp["total_instrumented"] - sum(v for k, v in totals.items()) * 1e-3 / n2
        out["components_us_per_step"] = comp
    out["loadavg_1min"] = [load0, os.getloadavg()[0]]
    return out
