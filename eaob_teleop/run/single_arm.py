"""Offline runner of single-arm scenarios: one closed loop per estimator, same noise for all.

Causal order of one sample k (DESIGN; :mod:`eaob_teleop.estimation.base`)::

    y_k     = encoder(q(t_k))                          quantization + noise (seeded)
    est_k   = estimator.step(y_k, tau_{k-1}, dt)       propagate over [k-1, k] with tau_{k-1}, correct
    tau_k   = controller(est_k, q_d(t_k), qd_d, qdd_d) computed torque (3.39)/(3.46)/(5.12)
    plant   integrates [t_k, t_k + dt] with tau_k held (RK4 substeps, T_e per stage)

The first ``step`` initializes (tau_{-1} = 0). Each estimator of a scenario drives its own
loop (its estimate feeds the controller), with its own plant started from the same state and an
encoder seeded with the scenario's seed, so every observer sees the same noise realization. An
estimator with ``loop: OTHER`` instead observes OTHER's loop passively (same y and tau).

A loop whose state becomes non-finite, whose |q| exceeds ``runner.divergence_bound``, or whose
estimator reports itself unhealthy or raises a numerical error, stops there: it is marked
``stable: false`` with the reason and time, its arrays are cut at the last good sample, and the
run goes on with the next loop (a divergence is a result, not a crash).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import native
from ..errors import NUMERIC_ERRORS
from ..scenario import Scenario, assemble
from ..sim.recording import Recorder
from ..sim.trajectory import build_trajectory
from . import metrics as _metrics
from .progress import ProgressBar
from .results import TRUTH_FIELDS, LoopResult, Result

__all__ = ["run_scenario", "scenario_metrics"]


def _finite(*arrays) -> bool:
    # a NaN or inf anywhere makes the sum non-finite (an overflowing sum is a divergence too)
    total = 0.0
    for a in arrays:
        total += sum(a.tolist()) if a.ndim == 1 else float(np.sum(a))
    return math.isfinite(total)


def run_scenario(cfg: Scenario, progress=True, seed: int | None = None) -> Result:
    """Run every closed loop of a single-arm scenario and compute its metrics.

    Args:
        cfg: a validated :class:`~eaob_teleop.scenario.Scenario`.
        progress: True (bar on stderr if it is a TTY, for runs over ~1.5 s), "force", or False.
        seed: overrides the scenario's noise seed.

    Returns:
        :class:`Result` with ``metrics`` filled (the metrics.json dict).
    """
    d = cfg.data
    if d.get("type", "single_arm") != "single_arm":
        raise ValueError(f"run_scenario: runs single_arm scenarios, got type {d.get('type')!r}")
    wall0 = time.perf_counter()
    model = cfg.build_model()
    n = model.n
    dt = float(d["dt"])
    N = int(round(d["duration_s"] / dt)) + 1            # samples t_0 = 0 ... t_N-1 = duration
    t = np.round(np.arange(N) * dt, 12)                  # k dt without the float noise of k * dt
    traj = build_trajectory(d["desired"])
    q_d, qd_d, qdd_d = traj.evaluate(t)
    seed = int(d["seed"] if seed is None else seed)
    result = Result(scenario=cfg, t=t, q_d=q_d, qd_d=qd_d, qdd_d=qdd_d)

    ests = d["estimators"]
    hosts = [k for k, v in ests.items() if v.get("loop", "own") == "own"]
    riders = {h: [k for k, v in ests.items() if v.get("loop", "own") == h] for h in hosts}
    bar = ProgressBar(N * len(hosts), enabled=progress)
    for i, host in enumerate(hosts):
        loops = _run_loop(cfg, model, host, riders[host], t, q_d, qd_d, qdd_d, seed, bar, i * N)
        result.loops.update(loops)
    bar.close()
    # keep the file's order
    result.loops = {k: result.loops[k] for k in ests}
    result.wall_time_s = time.perf_counter() - wall0
    result.metrics = scenario_metrics(result)
    result.metrics["native"] = native.status()        # which compiled paths ran
    return result


class _Rider:
    """An estimator riding along another loop: same y and tau, its estimate not used."""

    def __init__(self, spec, model, N: int) -> None:
        self.spec = spec
        self.estimator = assemble.build_estimator(spec, model)
        self.rec = Recorder(N, model.n, model.n_theta, truth=False)
        self.alive, self.failure, self.last = True, "", -1

    def step(self, k: int, y, tau_prev, dt: float) -> None:
        if not self.alive:
            return
        try:
            r = self.estimator.step(y, tau_prev, dt)
            ok = r.healthy and _finite(r.q, r.qd, r.te, r.theta)
        except NUMERIC_ERRORS as exc:
            r, ok = None, False
            self.failure = f"estimator raised {type(exc).__name__}: {exc}"
        if r is not None:
            self.rec.estimate(k, r)
            self.last = k
        if not ok:
            self.alive = False
            self.failure = self.failure or "estimate non-finite or unhealthy"


def _host_step(estimator, ctrl, y, tau_prev, dt, tk, bound, qd_k) -> tuple:
    """The host estimator's step and the controller's torque: (est, tau, "") or (.., failure)."""
    try:
        est = estimator.step(y, tau_prev, dt)
    except NUMERIC_ERRORS as exc:
        return None, None, f"estimator raised {type(exc).__name__}: {exc}"
    if not (est.healthy and _finite(est.q, est.qd, est.te, est.theta)):
        return est, None, f"estimate non-finite or unhealthy at t = {tk:.4f} s"
    if float(np.max(np.abs(est.q))) > bound:
        return est, None, f"estimate |q_hat| exceeded runner.divergence_bound = {bound:g} rad at t = {tk:.4f} s"
    tau = ctrl.torque(est, *qd_k)
    if not _finite(tau):
        return est, None, "control torque non-finite"
    return est, tau, ""


def _integrate(plant, tau, dt: float, tk: float, bound: float) -> str:
    """The plant over [t_k, t_k+1] with tau_k held; "" or why the loop stops."""
    q1, _ = plant.step(tau, dt, tk)
    if not _finite(plant.q, plant.qd):
        return f"plant state non-finite after t = {tk:.4f} s"
    if float(np.max(np.abs(q1))) > bound:
        return f"|q| exceeded runner.divergence_bound = {bound:g} rad after t = {tk:.4f} s"
    return ""


def _run_loop(cfg, model, host, rider_names, t, q_d, qd_d, qdd_d, seed, bar, done0) -> dict:
    """One closed loop (its host estimator feeds the controller) and its riders."""
    N = t.shape[0]
    spec = cfg.spec
    dt, bound = spec.dt, spec.runner.divergence_bound
    device = assemble.build_device(cfg, "arm", model, seed=seed)
    plant, enc, env = device.plant, device.encoder, device.plant.environment
    ctrl = assemble.build_arm_controller(cfg, model)
    entries = {e.name: e for e in spec.estimators}
    estimator = assemble.build_estimator(entries[host], model)
    riders = {nm: _Rider(entries[nm], model, N) for nm in rider_names}
    rec = Recorder(N, model.n, model.n_theta, truth=True)
    tau_prev = np.zeros(model.n)
    host_failure, last = "", -1
    wall0 = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for k in range(N):
            tk = float(t[k])
            q, qd = plant.q, plant.qd
            y = enc.measure(q)
            est, tau, host_failure = _host_step(estimator, ctrl, y, tau_prev, dt, tk, bound,
                                                (q_d[k], qd_d[k], qdd_d[k]))
            if host_failure:
                break
            _truth(rec.a, k, env, tk, q, qd, plant, y, tau)
            rec.estimate(k, est)
            last = k
            for r in riders.values():                       # the same y and tau
                r.step(k, y, tau_prev, dt)
            if k < N - 1:
                host_failure = _integrate(plant, tau, dt, tk, bound)
                if host_failure:
                    break
            tau_prev = tau
            if (k & 255) == 0:
                bar.update(done0 + k, f"{host} {tk:6.2f} s")
    wall = time.perf_counter() - wall0
    bar.update(done0 + N, host)
    out = {host: _loop_result(host, entries[host], estimator, rec.cut(last + 1), host_failure, "own",
                              t, q_d, wall)}
    for nm, r in riders.items():
        samples = r.last + 1
        failure = r.failure
        if host_failure and r.alive:
            failure = failure or f"host loop {host!r} stopped: {host_failure}"
        arrays = r.rec.cut(samples)
        for f in TRUTH_FIELDS:
            arrays[f] = rec.a[f][:samples]
        out[nm] = _loop_result(nm, entries[nm], r.estimator, arrays, failure, host, t, q_d, wall)
    return out


def _loop_result(name, entry, estimator, arrays, failure, loop, t, q_d, wall) -> LoopResult:
    N = t.shape[0]
    samples = arrays["est_q"].shape[0]
    arrays["t"] = t[:samples]
    arrays["q_d"] = q_d[:samples]
    flags = assemble.estimator_flags(entry.kind, entry.params, estimator)
    return LoopResult(
        name=name, kind=entry.kind, loop=loop, arrays=arrays,
        stable=(failure == "" and samples == N), failure=failure or ("" if samples == N else "stopped early"),
        t_end_s=float(t[samples - 1]) if samples else 0.0, wall_time_s=wall,
        estimates_theta=flags[0], estimates_friction=flags[1],
    )


def _truth(a, k, env, tk, q, qd, plant, y, tau) -> None:
    a["q"][k] = q
    a["qd"][k] = qd
    a["te"][k] = env.torque(tk, q, qd)
    a["tf"][k] = plant.friction(qd)
    a["contact"][k] = env.in_contact(tk, q, qd)
    a["y"][k] = y
    a["tau"][k] = tau


def scenario_metrics(result: Result) -> dict:
    """The metrics.json dict of a run (see :mod:`eaob_teleop.run.metrics` for the definitions)."""
    d = result.scenario.data
    gap = float(d["runner"]["merge_gap_s"])
    p = d["plant"]
    per = {}
    for name, lp in result.loops.items():
        m = _metrics.estimator_metrics(
            lp.arrays, theta_true=p["theta"], vv_true=p["vv"], vc_true=p["vc"],
            estimates_theta=lp.estimates_theta, estimates_friction=lp.estimates_friction,
            merge_gap_s=gap, side="arm")
        m.update({"kind": lp.kind, "loop": lp.loop, "stable": lp.stable, "failure": lp.failure or None,
                  "t_end_s": lp.t_end_s, "wall_time_s": lp.wall_time_s,
                  "us_per_step": 1e6 * lp.wall_time_s / max(lp.samples, 1)})
        per[name] = m
    # the primary loop is the file's first estimator that drives its own loop: top-level
    # tracking and contact intervals are its (each loop has its own truth; every estimator's
    # own intervals are in estimators.NAME.contact_intervals)
    primary = next(nm for nm, lp in result.loops.items() if lp.loop == "own")
    return _metrics.json_safe({
        "scenario": result.scenario.name,
        "description": result.scenario.description,
        "duration_s": float(d["duration_s"]),
        "dt": float(d["dt"]),
        "seed": int(d["seed"]),
        "model": d["model"],
        "estimators": per,
        "primary": primary,
        "tracking": dict(per[primary]["tracking"], estimator=primary),
        "intervals": {"contact": per[primary]["contact_intervals"]},
        "stable": result.stable,
        "wall_time_s": result.wall_time_s,
        "overrides": list(result.scenario.overrides),
    })
