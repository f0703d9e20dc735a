"""Offline re-estimation of a recorded session (``eaob-replay estimate``): one side's estimator
run again over the recorded measurements and applied torques, scored against the recorded truth
and compared with the estimates the observer recorded.

The replay is the ``observer`` node's own loop, without ROS: ``joint_states`` in stamp order
(``position`` = y_k, ``effort`` = tau_{k-1}, the torque applied over the interval that ends at
sample k: DESIGN's causal order), each checked by the node's
:class:`~eaob_teleop.safety.InputGate` (wrong size, NaN/inf, out of order, a gap over
``max_gap_s`` -> rejected; after a gap the stream restarts), the first accepted sample (and the
first after a restart) after ``reset()`` with dt = 0 (it only initializes, (5.3)), then
``step(y_k, tau_{k-1}, dt)`` with dt = the scenario's period when the stamp interval is one
period (the offline runner's dt, bit for bit), else the stamp interval (counted in ``gaps``).
A step that raises (a diverged state) is counted and restarts the filter on the next sample, as
the node does. So on a lockstep session with the same parameters the replay reproduces the
recorded estimates exactly (the graph equals the offline runner bit for bit; docs/findings/replay.md#estimate).

Metrics (DESIGN "metrics.json", key ``estimators.<side>_<name>``), through
:func:`eaob_teleop.run.metrics.estimator_metrics` on the samples that have both an estimate and a
truth message: ``force_rmse`` (T_e_hat - T_ext truth per joint: the slave's T_e, the master's
-T_h), ``theta_error_final`` (relative, vs the scenario's true theta of that side; null without
a scenario or when theta is not estimated), plus ``recorded_force_rmse`` (the same for the
recorded estimates) and ``max_abs_difference_vs_recorded`` / ``max_rel_difference_vs_recorded``
(largest |new - recorded| over every Estimate field and common stamp; relative: each field
divided by its own scale max|recorded|, as README's UD comparison).
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..run import metrics as _metrics
from ..errors import NUMERIC_ERRORS, ConfigError
from ..safety import InputGate
from .session import (ESTIMATE_FIELDS, EstimatorSetup, Session, align, estimate_to_dict,
                      resolve_estimator, times_s, truth_contact)

__all__ = ["ReplayRun", "replay", "compare_estimates", "side_metrics", "estimate_session",
           "parse_sweep", "sweep_grid", "run_sweep", "format_sweep", "write_estimates_bag",
           "plot_estimate"]



@dataclass
class ReplayRun:
    """One replay of an estimator over a side's joint_states.

    Attributes:
        setup: what ran.
        series: the new estimates in the format of a recorded ``estimate`` series
            (``stamp_ns`` + every Estimate message field), one row per accepted sample.
        estimates: the core Estimate objects, same rows.
        rejected: samples the input gate refused (by reason); ``gaps``: steps whose stamp
            interval was not one period; ``errors``: steps that raised (filter restarted).
        stable: no step raised and every estimate is healthy and finite.
        failure: why not ("" when stable).
    """

    setup: EstimatorSetup
    series: dict
    estimates: list
    rejected: dict = field(default_factory=dict)
    gaps: int = 0
    errors: int = 0
    stable: bool = True
    failure: str = ""


def replay(setup: EstimatorSetup, joint_states: dict, dt: float, *,
           max_gap_s: float = 0.1) -> ReplayRun:
    """Run ``setup.estimator`` over recorded joint_states as the observer node does (see the
    module docstring).

    Args:
        setup: from :func:`~eaob_teleop.replay.session.resolve_estimator` (a fresh estimator).
        joint_states: a side's ``joint_states`` series (``stamp_ns``, ``position``, ``effort``).
        dt: the sample period (s), the scenario's.
        max_gap_s: the node's ``max_gap_s`` parameter (default as the node's).
    """
    est = setup.estimator
    n = setup.model.n
    gate = InputGate({"position": n, "effort": n}, max_gap_s=max_gap_s)
    dt_ns = int(round(dt * 1e9))
    stamps, Y, U = joint_states["stamp_ns"], joint_states["position"], joint_states["effort"]
    kept: list[int] = []
    out: list = []
    run = ReplayRun(setup, {}, out)
    last_ns = None
    first_bad = ""
    for i in range(stamps.shape[0]):
        ns = int(stamps[i])
        y, u = Y[i], U[i]
        ok, gate_dt = gate.check(ns, position=y, effort=u)
        if not ok:
            continue
        if gate_dt is None:                   # first sample (or after a gap): re-initialize
            est.reset()
            step_dt = 0.0
        elif ns - last_ns == dt_ns:
            step_dt = dt
        else:
            step_dt = gate_dt
            run.gaps += 1
        last_ns = ns
        try:
            e = est.step(y, u, step_dt)
        except NUMERIC_ERRORS as exc:
            run.errors += 1
            first_bad = first_bad or (f"estimator step raised {type(exc).__name__}: {exc} at "
                                      f"stamp {ns} ns")
            gate.reset()
            continue
        if not first_bad and not (e.healthy and np.all(np.isfinite(e.q)) and np.all(np.isfinite(e.te))):
            first_bad = f"estimate unhealthy or non-finite at stamp {ns} ns"
        kept.append(ns)
        out.append(e)
    run.rejected = {k: v for k, v in gate.rejected.as_dict().items() if v}
    run.series = _series_of(out, np.array(kept, dtype=np.int64), setup)
    run.stable = not first_bad
    run.failure = first_bad
    return run


def _series_of(estimates: list, stamps: np.ndarray, setup: EstimatorSetup) -> dict:
    """Core Estimates -> a series with the recorded ``estimate`` series' keys and shapes."""
    s: dict = {"stamp_ns": stamps, "estimator": getattr(setup.estimator, "name", "") or "",
               "role": setup.name.split("_", 1)[0]}
    T = len(estimates)
    for f, attr in ESTIMATE_FIELDS.items():
        if f == "nis":
            s[f] = np.array([float(e.nis) for e in estimates])
        elif f in ("contact", "healthy"):
            s[f] = np.array([bool(getattr(e, attr)) for e in estimates], dtype=bool)
        else:
            rows = [np.asarray(getattr(e, attr), dtype=float).ravel() for e in estimates]
            width = rows[0].size if rows else 0
            s[f] = np.array(rows).reshape(T, width) if T else np.zeros((0, 0))
    return s


def compare_estimates(new: dict, recorded: dict) -> dict:
    """Largest differences between two estimate series on their common stamps.

    Returns:
        ``{"samples_compared", "only_new", "only_recorded", "max_abs", "max_rel",
        "per_field": {field: {"max_abs", "max_rel"}}}``; ``max_rel`` divides each field's
        difference by the field's own scale (max |recorded|, or 1 where that is 0).
        A field whose widths differ counts as an infinite difference.
    """
    common, (i_new, i_rec) = align([new["stamp_ns"], recorded["stamp_ns"]])
    per: dict = {}
    for f in ESTIMATE_FIELDS:
        a = np.asarray(new[f])[i_new].astype(float)
        b = np.asarray(recorded[f])[i_rec].astype(float)
        if a.shape != b.shape:
            per[f] = {"max_abs": math.inf, "max_rel": math.inf}
            continue
        if a.size == 0:
            per[f] = {"max_abs": 0.0, "max_rel": 0.0}
            continue
        d = float(np.max(np.abs(a - b)))
        scale = float(np.max(np.abs(b)))
        per[f] = {"max_abs": d, "max_rel": d / (scale if scale > 0 else 1.0)}
    return {"samples_compared": int(common.size),
            "only_new": int(new["stamp_ns"].size - common.size),
            "only_recorded": int(recorded["stamp_ns"].size - common.size),
            "max_abs": max((v["max_abs"] for v in per.values()), default=0.0),
            "max_rel": max((v["max_rel"] for v in per.values()), default=0.0),
            "per_field": per}


def side_metrics(series: dict, truth: dict, contact: np.ndarray, t0_ns: int, side: str, *,
                 truth_params: dict | None, estimates_theta: bool, estimates_friction: bool,
                 merge_gap_s: float = 0.0) -> dict:
    """:func:`eaob_teleop.run.metrics.estimator_metrics` of an estimate series against the recorded
    truth, on the samples that have both (``contact`` is per truth row).

    Args:
        truth_params: the side's true ``{"theta", "vv", "vc"}`` (the scenario's plant), or None.
    """
    common, (ie, it) = align([series["stamp_ns"], truth["stamp_ns"]])
    tp = truth_params or {}
    q = truth["position"][it]
    rec = {"t": times_s(common, t0_ns), "q": q, "qd": truth["velocity"][it],
           "te": truth["effort"][it], "contact": contact[it],
           "q_d": q, "tau": truth["effort"][it],            # only for the single-arm tracking (dropped)
           "est_q": series["position"][ie], "est_qd": series["velocity"][ie],
           "est_te": series["external_torque"][ie], "est_theta": series["theta"][ie],
           "est_vv": series["viscous"][ie], "est_vc": series["coulomb"][ie],
           "est_nis": series["nis"][ie], "est_contact": series["contact"][ie]}
    m = _metrics.estimator_metrics(rec, theta_true=tp.get("theta"), vv_true=tp.get("vv"),
                                   vc_true=tp.get("vc"), estimates_theta=estimates_theta,
                                   estimates_friction=estimates_friction, merge_gap_s=merge_gap_s,
                                   side=side)
    m.pop("tracking", None)
    m["truth"] = "-T_h (the master's T_ext of (3.9))" if side == "master" else "T_e"
    return m


def _truth_params(cfg, side: str) -> dict | None:
    if cfg is None:
        return None
    p = (cfg.data.get("plant") or {}).get(side)
    return {k: p[k] for k in ("theta", "vv", "vc")} if p else None


def estimate_session(session: Session, side: str, setup: EstimatorSetup, truth_cfg, dt: float, *,
                     max_gap_s: float = 0.1, contact=None) -> tuple[dict, ReplayRun]:
    """Replay ``setup`` over ``side`` of ``session`` and score it (see the module docstring).

    Args:
        truth_cfg: the scenario that produced the session (plant truth, environment), or None.
        dt: sample period (s).
        contact: precomputed ``(contact, how)`` of :func:`truth_contact` (a sweep reuses it).

    Returns:
        ``(entry, run)``: the ``estimators.<side>_<name>`` entry and the replay.

    Raises:
        MissingTopicError: no joint_states or truth of that side, or no slave truth.
    """
    js = session.require(side, "joint_states")
    truth = session.require(side, "truth")
    if contact is None:
        contact = side_contact(session, side, truth_cfg)
    run = replay(setup, js, dt, max_gap_s=max_gap_s)
    tp = _truth_params(truth_cfg, side)
    gap = float((truth_cfg.data.get("runner") or {}).get("merge_gap_s", 0.0)) if truth_cfg else 0.0
    t0 = session.t0_ns
    entry = side_metrics(run.series, truth, contact[0], t0, side, truth_params=tp,
                         estimates_theta=setup.estimates_theta,
                         estimates_friction=setup.estimates_friction, merge_gap_s=gap)
    entry.update({"kind": setup.kind, "stable": run.stable, "failure": run.failure or None,
                  "source": setup.source, "contact_truth": contact[1],
                  "replay": {"steps": len(run.estimates), "rejected": run.rejected,
                             "gaps": run.gaps, "errors": run.errors}})
    recorded = getattr(session.sides[side], "estimate", None)
    if recorded is not None and recorded["stamp_ns"].size:
        rec_m = side_metrics(recorded, truth, contact[0], t0, side, truth_params=tp,
                             estimates_theta=setup.estimates_theta,
                             estimates_friction=setup.estimates_friction, merge_gap_s=gap)
        diff = compare_estimates(run.series, recorded)
        entry["recorded_force_rmse"] = rec_m["force_rmse"]
        entry["recorded_theta_error_final"] = rec_m["theta_error_final"]
        entry["recorded_estimator"] = recorded.get("estimator", "")
        entry["max_abs_difference_vs_recorded"] = diff["max_abs"]
        entry["max_rel_difference_vs_recorded"] = diff["max_rel"]
        entry["difference_vs_recorded"] = diff
    else:
        entry["recorded_force_rmse"] = None
        entry["max_abs_difference_vs_recorded"] = None
        entry["max_rel_difference_vs_recorded"] = None
    return _metrics.json_safe(entry), run


def side_contact(session: Session, side: str, truth_cfg) -> tuple[np.ndarray, str]:
    """The run's truth contact (the slave's, as the offline runner uses for both sides) on the
    rows of ``side``'s truth. Raises MissingTopicError without /slave/truth."""
    slave = session.require("slave", "truth")
    c, how = truth_contact(truth_cfg, slave, times_s(slave["stamp_ns"], session.t0_ns))
    if side == "slave":
        return c, how
    truth = session.require(side, "truth")
    out = np.zeros((truth["stamp_ns"].size, c.shape[1]), dtype=bool)
    common, (i_side, i_slave) = align([truth["stamp_ns"], slave["stamp_ns"]])
    out[i_side] = c[i_slave]
    return out, how


# --------------------------------------------------------------------------------------------
# sweeps
# --------------------------------------------------------------------------------------------

_SPLIT = re.compile(r"[;,]")


def _split_values(text: str, spec: str) -> list[str]:
    """Split at ``;`` or ``,`` outside brackets/braces: ``1,10,100`` -> 3 values,
    ``[1e-4,1e-4];[1e-3,1e-3]`` or ``[1e-4,1e-4],[1e-3,1e-3]`` -> 2 lists."""
    parts, depth, cur = [], 0, []
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
            if depth < 0:
                raise ConfigError(spec, "unbalanced brackets in the sweep values")
        if depth == 0 and _SPLIT.fullmatch(ch):
            parts.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    if depth != 0:
        raise ConfigError(spec, "unbalanced brackets in the sweep values")
    parts.append("".join(cur).strip())
    if any(not p for p in parts):
        raise ConfigError(spec, "an empty value in the sweep (two separators in a row?)")
    return parts


def parse_sweep(spec: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` (or ``;``-separated) -> ``(KEY, [V1, V2, ...])`` (values as text, each
    parsed as YAML by the override machinery later).

    Raises:
        ConfigError: no ``=``, no key, or no value.
    """
    key, sep, values = spec.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ConfigError(spec, "a sweep is KEY=V1,V2,... (values separated by ',' or ';', a "
                                "YAML list as one value: KEY=[1,2];[3,4])")
    return key, _split_values(values, spec)


def sweep_grid(specs: Sequence[str]) -> tuple[list[str], list[tuple[str, ...]]]:
    """Several ``--sweep`` specs -> (keys, every combination of their values) (the grid)."""
    parsed = [parse_sweep(s) for s in specs]
    keys = [k for k, _ in parsed]
    if len(set(keys)) != len(keys):
        raise ConfigError("--sweep", f"a key is swept twice: {keys}")
    return keys, list(itertools.product(*(v for _, v in parsed)))


def run_sweep(session: Session, side: str, specs: Sequence[str], *, params=None,
              overrides: Iterable[str] = (), truth_cfg=None, dt: float, max_gap_s: float = 0.1) -> dict:
    """Every combination of the sweep values, each as extra ``--set`` overrides on top of
    ``overrides``: one replay each, scored as :func:`estimate_session`.

    Returns:
        ``{"keys": [...], "rows": [{"values": {key: value}, "force_rmse": [...],
        "theta_error_final": ..., "stable": bool, "failure": ...}, ...]}``.

    Raises:
        ConfigError: a bad spec, or a combination that does not configure (names the key).
    """
    keys, combos = sweep_grid(specs)
    contact = side_contact(session, side, truth_cfg)
    rows = []
    base = list(overrides)
    for combo in combos:
        extra = [f"{k}={v}" for k, v in zip(keys, combo)]
        setup = resolve_estimator(session, side, params, base + extra)
        entry, run = estimate_session(session, side, setup, truth_cfg, dt, max_gap_s=max_gap_s,
                                      contact=contact)
        rows.append({"values": dict(zip(keys, combo)), "name": setup.name,
                     "force_rmse": entry["force_rmse"],
                     "theta_error_final": entry["theta_error_final"],
                     "stable": bool(run.stable), "failure": run.failure or None})
    return {"keys": keys, "rows": rows}


def format_sweep(result: dict) -> str:
    """The sweep as a plain-text table: one row per combination, force RMSE per joint, stable."""
    keys = result["keys"]
    head = keys + ["force_rmse (N m)", "stable"]
    body = []
    for r in result["rows"]:
        rmse = "[" + ", ".join("-" if x is None else f"{x:.4g}" for x in (r["force_rmse"] or [])) + "]"
        body.append([str(r["values"][k]) for k in keys] + [rmse, "yes" if r["stable"] else "no"])
    widths = [max(len(row[i]) for row in [head] + body) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(head, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in body]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------------


def write_estimates_bag(path, run: ReplayRun, side: str) -> Path:
    """The new estimates as a bag (rosbag2 layout): topic ``/<side>/estimate``,
    eaob_teleop_msgs/msg/Estimate filled as the observer node fills it, log time = stamp."""
    from ..bag import write_timeseries_bag

    name = getattr(run.setup.estimator, "name", "") or ""
    msgs = [(int(ns), estimate_to_dict(e, int(ns), estimator=name, role=side))
            for ns, e in zip(run.series["stamp_ns"], run.estimates)]
    return write_timeseries_bag(path, {f"/{side}/estimate": ("eaob_teleop_msgs/msg/Estimate", msgs)})


def plot_estimate(session: Session, side: str, run: ReplayRun, truth_cfg, out_dir,
                  contact: np.ndarray | None = None) -> list[Path]:
    """``<side>_te.png`` (T_e truth, recorded and new estimate per joint, truth contact shaded)
    and ``<side>_params.png`` (theta_hat / theta and friction vs the truth; relative to the
    estimator's initial values when the truth is unknown), via :mod:`eaob_teleop.run.plots`."""
    from ..run import plots as P
    from ..run.results import LoopResult

    out = Path(out_dir)
    truth = session.require(side, "truth")
    new = run.series
    rec = session.sides[side].estimate
    t0 = session.t0_ns
    paths: list[Path] = []
    if new["stamp_ns"].size < 2:
        return paths
    plt = P.pyplot()
    n = truth["effort"].shape[1]
    label = "-T_h" if side == "master" else "T_e"
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.4 * n), sharex=True, squeeze=False)
    tt = times_s(truth["stamp_ns"], t0)
    st = P.decimate(tt.size)
    tn = times_s(new["stamp_ns"], t0)
    sn = P.decimate(tn.size)
    for j in range(n):
        ax = axes[j, 0]
        if contact is not None:
            P.shade_contact(ax, tt[st], contact[st].any(axis=1))
        ax.plot(tt[st], truth["effort"][st, j], "k-", lw=1.4, label=f"{label} truth")
        if rec is not None and rec["stamp_ns"].size:
            tr = times_s(rec["stamp_ns"], t0)
            sr = P.decimate(tr.size)
            ax.plot(tr[sr], rec["external_torque"][sr, j], "b-", lw=1.0, alpha=0.8,
                    label=f"recorded ({rec.get('estimator', '')})")
        ax.plot(tn[sn], new["external_torque"][sn, j], "r--", lw=0.9, label=f"replayed ({run.setup.name})")
        ax.set_ylabel(f"joint {j + 1} (N m)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=7)
    axes[0, 0].set_title(f"{side}: {label} estimate vs truth ({run.setup.source})", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    paths.append(P.save_figure(fig, out / f"{side}_te.png"))
    if run.setup.estimates_theta or run.setup.estimates_friction:
        tp = _truth_params(truth_cfg, side)
        if tp is None:                          # unknown truth: relative to the initial values
            first = run.estimates[0]
            tp = {"theta": first.theta, "vv": first.vv, "vc": first.vc}
        lp = LoopResult(name=run.setup.name, kind=run.setup.kind, loop="replay",
                        arrays={"t": tn, "est_theta": new["theta"], "est_vv": new["viscous"],
                                "est_vc": new["coulomb"]},
                        estimates_theta=run.setup.estimates_theta,
                        estimates_friction=run.setup.estimates_friction)
        paths.append(P.plot_params(lp, tp["theta"], tp["vv"], tp["vc"],
                                   f"{side}: {run.setup.name} (replayed)", out / f"{side}_params.png"))
    return paths
