"""Metrics and figures of a recorded bilateral session (``eaob-report``), computed by the offline
runner's own functions on the recorded samples.

The session is turned into the runner's :class:`~eaob_teleop.run.bilateral.BilateralResult`
(:func:`session_result`): one row per sample stamp that both sides' ``truth`` have, each side's
arrays filled from the bag as the runner fills them at sample k (truth q, qd, T_ext; the recorded
estimate of stamp t_k; ``y`` = joint_states position; ``tau`` = hw/torque, applied over
[t_k, t_k+1]; ``q_d`` / ``remote_age`` / ``remote_seq`` = the newest inbound packet the
controller could use at t_k: delivered (``header.stamp``) at or before t_k, ``seq`` above every
earlier one; the slave's truth contact from the scenario's environment). Then
:func:`eaob_teleop.run.bilateral.bilateral_metrics` gives ``tracking`` (5.15),
``intervals.contact`` and ``estimators.<side>_<name>`` exactly as for an offline run, and
:func:`eaob_teleop.run.plots.plot_bilateral` the figures. So a lockstep session equals the offline
runner's metrics for the same scenario (docs/findings/replay.md#report).

Differences from an offline run's metrics.json, by construction:
- ``channel``: from the recorded packets, not the channel model: ``sent`` = outbound messages,
  ``delivered`` = inbound messages (duplicates included), ``delivered_unique``, ``duplicated``,
  ``reordered`` (a seq below an earlier one), ``dropped`` / ``in_flight`` from the relay's last
  /relay/stats (null without it), ``loss_rate`` = the last /relay/stats' ``dropped / sent`` (the
  relay's own counts, as the runner's ``loss_rate`` is the channel's; null without relay stats),
  delays = delivery stamp - send stamp per delivered packet
  (``delay_min/mean/p50/p99/max/last``). In lockstep the relay delivers on the first /clock tick
  at or after the model's arrival time, so a recorded delay is the model's rounded up to the
  period (0 to 1 ms more than the runner's ``delay_*``). ``relay_stats`` holds the last
  RelayStats of each direction as published.
- ``duration_s`` is the recorded span (first to last sample stamp); ``scenario_duration_s`` the
  scenario's. ``stable``: every sample up to the scenario's duration is there, truth and
  estimates finite and healthy, |q| within ``runner.divergence_bound``.
- without a scenario (no scenario.yaml, no --params): positions in joint space, contact where
  T_e truth is non-zero, ``theta_error_final`` null, no parameter figure.
- samples with no recorded estimate (a recorder that lost messages) are left out of that
  estimator's metrics (counted in ``estimate_samples_missing``).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..run import metrics as _metrics
from ..scenario import Scenario
from .session import SIDES, Session, align, times_s
from .estimate import side_contact, side_metrics

__all__ = ["session_result", "report_metrics", "channel_stats", "plot_report", "remote_used"]

_DIRECTIONS = {"forward": ("master", "slave", "master_to_slave"),
               "backward": ("slave", "master", "slave_to_master")}


def _stub_scenario(session: Session, dt: float, span: float) -> Scenario:
    """What bilateral_metrics reads of a scenario, for a session without one (unvalidated)."""
    plant = {s: {"theta": None, "vv": None, "vc": None} for s in SIDES}
    return Scenario(name=session.bag_dir.name, data={
        "type": "bilateral", "description": "recorded session (scenario unknown)",
        "duration_s": span, "dt": dt, "seed": -1, "model": None, "controller": {},
        "plant": plant, "runner": {"merge_gap_s": 0.0, "divergence_bound": 50.0}})


def _fill(rows: int, cols: int, src: np.ndarray | None, idx_dst: np.ndarray, idx_src: np.ndarray,
          dtype=float) -> np.ndarray:
    fill = False if dtype is bool else np.nan
    shape = (rows,) if cols == 0 else (rows, cols)
    out = np.full(shape, fill, dtype=dtype)
    if src is not None and idx_dst.size:
        out[idx_dst] = src[idx_src]
    return out


def remote_used(inbound: dict | None, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample stamp: the packet the controller could use (newest accepted delivery at or
    before the stamp; a packet whose seq is not above every earlier one is rejected, as the
    controller node does).

    Returns:
        ``(row of the packet in inbound or -1, its send stamp ns or -1, position (T, n) NaN
        where none)``.
    """
    T = stamps.size
    if inbound is None or inbound["stamp_ns"].size == 0:
        return np.full(T, -1), np.full(T, -1, dtype=np.int64), np.full((T, 0), np.nan)
    order = np.lexsort((inbound["log_ns"], inbound["stamp_ns"]))   # delivery order
    seq = inbound["seq"][order]
    best = np.maximum.accumulate(seq)
    accepted = np.ones(seq.size, dtype=bool)
    accepted[1:] = seq[1:] > best[:-1]
    rows = order[accepted]
    deliv = inbound["stamp_ns"][rows]
    i = np.searchsorted(deliv, stamps, side="right") - 1
    row = np.where(i >= 0, rows[np.maximum(i, 0)], -1)
    send = np.where(row >= 0, inbound["send_ns"][np.maximum(row, 0)], -1)
    pos = np.where((row >= 0)[:, None], inbound["position"][np.maximum(row, 0)], np.nan)
    return row, send, pos


def session_result(session: Session, cfg: Scenario | None):
    """The session as a :class:`~eaob_teleop.run.bilateral.BilateralResult` (module docstring).

    Raises:
        MissingTopicError: /master/truth or /slave/truth missing.
    """
    from ..run.bilateral import BilateralResult
    from ..run.results import LoopResult

    from .session import _from_scenario

    truths = {s: session.require(s, "truth") for s in SIDES}
    stamps, (im, is_) = align([truths["master"]["stamp_ns"], truths["slave"]["stamp_ns"]])
    idx = {"master": im, "slave": is_}
    t0 = session.t0_ns
    t = times_s(stamps, t0)
    T = stamps.size
    dt = cfg.dt if cfg is not None else (session.sample_dt() or 0.0)
    span = float(t[-1] - t[0]) if T else 0.0
    scen = cfg if cfg is not None else _stub_scenario(session, dt, span)
    model = cfg.build_model() if cfg is not None else None
    contact_s, how = side_contact(session, "slave", cfg)
    contact = contact_s[idx["slave"]]
    loops, names, notes = {}, {}, []
    row_of = {int(ns): k for k, ns in enumerate(stamps)}
    for side in SIDES:
        sd = session.sides[side]
        tr = truths[side]
        n = tr["position"].shape[1]
        a: dict = {"t": t, "q": tr["position"][idx[side]], "qd": tr["velocity"][idx[side]],
                   "te": tr["effort"][idx[side]], "tf": np.full((T, n), np.nan), "contact": contact}
        for key, slot, f in (("y", "joint_states", "position"), ("tau", "torque", "effort")):
            s = getattr(sd, slot)
            if s is None:
                a[key] = np.full((T, n), np.nan)
                continue
            _, (i_dst, i_src) = align([stamps, s["stamp_ns"]])
            a[key] = _fill(T, n, s[f], i_dst, i_src)
        est = sd.estimate
        m_theta = est["theta"].shape[1] if est is not None and est["stamp_ns"].size else 0
        if est is not None and est["stamp_ns"].size:
            _, (i_dst, i_src) = align([stamps, est["stamp_ns"]])
        else:
            i_dst = i_src = np.zeros(0, dtype=int)
        for key, f, cols in (("est_q", "position", n), ("est_qd", "velocity", n),
                             ("est_qdd", "acceleration", n), ("est_te", "external_torque", n),
                             ("est_tf", "friction_torque", n), ("est_vv", "viscous", n),
                             ("est_vc", "coulomb", n), ("est_theta", "theta", m_theta)):
            a[key] = _fill(T, cols, est[f] if est is not None else None, i_dst, i_src)
        a["est_nis"] = _fill(T, 0, est["nis"] if est is not None else None, i_dst, i_src)
        a["est_contact"] = _fill(T, 0, est["contact"] if est is not None else None, i_dst, i_src, bool)
        a["x"] = (np.array([np.asarray(model.fk(r), dtype=float).ravel() for r in a["q"]])
                  if model is not None and T else a["q"].copy())
        row, send, pos = remote_used(sd.inbound, stamps)
        a["q_d"] = pos if pos.shape[1] == n else np.full((T, n), np.nan)
        a["remote_age"] = np.where(send >= 0, (stamps - send) / 1e9, np.nan)
        a["remote_seq"] = np.array([row_of.get(int(s), -1) if s >= 0 else -1 for s in send],
                                   dtype=np.int64)
        if side == "master":
            a["th"] = -a["te"]
        else:
            a["te_env"] = a["te"].copy()
        kind, theta_f, fric_f = "unknown", False, False
        if cfg is not None:                  # the scenario's estimator of this side (its flags)
            setup = _from_scenario(cfg, side, cfg.name)
            kind, theta_f, fric_f = setup.kind, setup.estimates_theta, setup.estimates_friction
        label = est.get("estimator") if est is not None and est["stamp_ns"].size else ""
        names[side] = f"{side}_{label or kind}"
        loops[side] = LoopResult(name=names[side], kind=kind, loop="own", arrays=a,
                                 t_end_s=float(t[-1]) if T else 0.0,
                                 estimates_theta=theta_f, estimates_friction=fric_f)
        missing = T - i_dst.size
        if missing:
            notes.append(f"/{side}/estimate: {missing} of {T} samples have no recorded estimate")
    qdd = np.gradient(loops["master"].arrays["qd"], dt, axis=0) if T > 1 else loops["master"].arrays["qd"] * 0
    res = BilateralResult(scenario=scen, t=t, q_d=loops["master"].arrays["q"],
                          qd_d=loops["master"].arrays["qd"], qdd_d=qdd, loops=loops,
                          t_end_s=float(t[-1]) if T else 0.0, names=names)
    res.channel_log = channel_stats(session)
    res.loss_series = {direction: d["dropped_series"] for direction, d in res.channel_log.items()
                       if "dropped_series" in d}
    res.contact_how = how
    res.notes = notes
    return res


def channel_stats(session: Session) -> dict:
    """Per direction (``forward`` master -> slave, ``backward``), from the recorded packets and
    /relay/stats (see the module docstring)."""
    out = {}
    for direction, (src, dst, relay_name) in _DIRECTIONS.items():
        ob = session.sides[src].outbound if src in session.sides else None
        ib = session.sides[dst].inbound if dst in session.sides else None
        d: dict = {"sent": None, "delivered": None, "delivered_unique": None, "dropped": None,
                   "duplicated": None, "reordered": None, "in_flight": None, "loss_rate": None}
        if ob is not None:
            d["sent"] = int(np.unique(ob["seq"]).size)
        if ib is not None:
            order = np.lexsort((ib["log_ns"], ib["stamp_ns"]))
            seq = ib["seq"][order]
            delay = (ib["stamp_ns"][order] - ib["send_ns"][order]) / 1e9
            d["delivered"] = int(seq.size)
            d["delivered_unique"] = int(np.unique(seq).size)
            d["duplicated"] = d["delivered"] - d["delivered_unique"]
            d["reordered"] = int(np.sum(seq[1:] < np.maximum.accumulate(seq)[:-1])) if seq.size else 0
            if delay.size:
                d.update({"delay_min": float(delay.min()), "delay_mean": float(delay.mean()),
                          "delay_p50": float(np.percentile(delay, 50)),
                          "delay_p99": float(np.percentile(delay, 99)),
                          "delay_max": float(delay.max()), "delay_last": float(delay[-1])})
            d["delay_series"] = {"send_s": times_s(ib["send_ns"][order], session.t0_ns),
                                 "delay_s": delay}
        rs = session.relay_stats.get(relay_name)
        if rs is not None and rs["stamp_ns"].size:
            last = {k: (v[-1].item() if isinstance(v, np.ndarray) else v) for k, v in rs.items()}
            d["relay_stats"] = last
            d["dropped"] = int(last["dropped"])
            d["loss_rate"] = int(last["dropped"]) / int(last["sent"]) if int(last["sent"]) else 0.0
            if d["delivered_unique"] is not None and d["sent"] is not None:
                d["in_flight"] = d["sent"] - d["delivered_unique"] - d["dropped"]
            d["dropped_series"] = {"t_s": times_s(rs["stamp_ns"], session.t0_ns),
                                   "dropped": rs["dropped"], "sent": rs["sent"]}
        out[direction] = d
    return out


def report_metrics(session: Session, cfg: Scenario | None) -> tuple[dict, object]:
    """metrics.json of a session (DESIGN keys, module docstring) and the result it came from."""
    from ..run.bilateral import bilateral_metrics

    res = session_result(session, cfg)
    T = res.t.size
    bound = float(res.scenario.data["runner"].get("divergence_bound", 50.0))
    failure = ""
    if cfg is not None and T < int(round(cfg.duration_s / cfg.dt)) + 1:
        failure = (f"{T} samples recorded, the scenario has {int(round(cfg.duration_s / cfg.dt)) + 1} "
                   f"(session stopped at t = {res.t_end_s:.3f} s)")
    for side, lp in res.loops.items():
        a = lp.arrays
        ok_rows = np.isfinite(a["est_te"]).all(axis=1)
        if not np.all(np.isfinite(a["q"])) or (T and float(np.max(np.abs(a["q"]))) > bound):
            failure = failure or f"{side} truth non-finite or beyond divergence_bound {bound:g} rad"
        if ok_rows.any() and not np.all(np.isfinite(a["est_q"][ok_rows])):
            failure = failure or f"{side} estimate non-finite"
    res.stable = not failure
    res.failure = failure
    for lp in res.loops.values():
        lp.stable, lp.failure = res.stable, failure
    m = bilateral_metrics(res)
    # estimators: over the samples that have an estimate (bilateral_metrics's when all have one)
    for side, lp in res.loops.items():
        est = session.sides[side].estimate
        if est is None or est["stamp_ns"].size == 0:
            m["estimators"].pop(lp.name, None)
            continue
        if np.isfinite(lp.arrays["est_te"]).all():
            continue
        tp = None if cfg is None else {k: cfg.data["plant"][side][k] for k in ("theta", "vv", "vc")}
        c, _ = side_contact(session, side, cfg)
        entry = side_metrics(est, session.sides[side].truth, c, session.t0_ns, side,
                             truth_params=tp, estimates_theta=lp.estimates_theta,
                             estimates_friction=lp.estimates_friction)
        entry["estimate_samples_missing"] = int(np.sum(~np.isfinite(lp.arrays["est_te"]).all(axis=1)))
        m["estimators"][lp.name] = _metrics.json_safe(entry)
    if cfg is None:
        m["tracking"]["position_space"] = "joint (no scenario: no model for fk), master minus slave, truth"
        m["seed"] = None
        m["model"] = None
    chan = {}
    for direction, d in res.channel_log.items():
        chan[direction] = {k: v for k, v in d.items() if not k.endswith("_series")}
    m["channel"] = _metrics.json_safe(chan)
    m["duration_s"] = float(res.t[-1] - res.t[0]) if T else 0.0
    m["scenario_duration_s"] = float(cfg.duration_s) if cfg is not None else None
    m["samples"] = int(T)
    m["contact_truth"] = res.contact_how
    m["notes"] = list(session.notes) + list(res.notes)
    m["bag"] = str(session.path)
    for k in ("wall_time_s", "wall_s_per_sim_s"):
        m.pop(k, None)
    return m, res


def plot_report(res, out_dir) -> list[Path]:
    """:func:`eaob_teleop.run.plots.plot_bilateral` (position.png, forces.png, delays.png,
    loss.png from the relay's stats, <side>_params.png when the truth is known) plus
    ``channel.png``: every delivered packet's delay against its send time and the relay's
    dropped count, per direction."""
    from ..run import plots as P

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if res.scenario.data["plant"]["master"]["theta"] is None:      # truth unknown
        res = replace(res, loops={s: replace(lp, estimates_theta=False, estimates_friction=False)
                                  for s, lp in res.loops.items()})
    paths = P.plot_bilateral(res, out)
    plt = P.pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    drew = False
    for direction, d in res.channel_log.items():
        ds = d.get("delay_series")
        if ds is not None and ds["delay_s"].size:
            s = P.decimate(ds["delay_s"].size)
            axes[0].plot(ds["send_s"][s], ds["delay_s"][s], ".", ms=2, label=direction)
            drew = True
        dr = d.get("dropped_series")
        if dr is not None:
            axes[1].step(dr["t_s"], dr["dropped"], where="post", label=f"{direction} dropped")
            drew = True
    axes[0].set_ylabel("delivery - send (s)")
    axes[1].set_ylabel("packets dropped (relay)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[0].set_title(f"{res.scenario.name}: recorded packet delays and losses")
    if drew:
        paths.append(P.save_figure(fig, out / "channel.png"))
    else:
        plt.close(fig)
    return paths
