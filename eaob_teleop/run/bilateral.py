"""Offline runner of bilateral teleoperation scenarios (``type: bilateral``).

Two true plants (the master driven by the operator's torque T_h, the slave touching the
environment), two encoders, one estimator per side, one control law per side and a two-way
:class:`~eaob_teleop.network.Link` (forward master -> slave, backward slave -> master).

Causal order of one sample k (DESIGN: measurement k -> estimate k -> torque k applied over
[k, k+1])::

    y_m,k = enc_m(q_m(t_k))           y_s,k = enc_s(q_s(t_k))          quantization + noise
    est_m,k = obs_m.step(y_m,k, tau_m,k-1)   est_s,k = obs_s.step(y_s,k, tau_s,k-1)
    forward.send(Packet(k, t_k, est_m,k))    backward.send(Packet(k, t_k, est_s,k))
    remote_m = backward.latest(t_k)          remote_s = forward.latest(t_k)
    tau_m,k = law_m(est_m,k, remote_m, t_k)  tau_s,k = law_s(est_s,k, remote_s, t_k)
    both plants integrate [t_k, t_k+1] with tau_k held (RK4 substeps, T_h / T_e per stage)

A packet carries ``seq = k``, ``send_time = t_k`` and the sender's estimated q, qd, qdd and
``torque = est.te`` (on the master -T_h_hat, on the slave T_e_hat; the laws convert, see
:mod:`eaob_teleop.control`). With a zero-delay channel the packet sent at t_k is the one read at
t_k. Observers and laws never see the truth (T_h, T_e, true q): only encoder samples, their own
torque and delivered packets.

Divergence (non-finite state or estimate, |q| above ``runner.divergence_bound`` on either side,
an unhealthy estimator or a numerical exception) stops the run at that sample: ``stable`` is
False with the reason and time, the arrays are cut at the last good sample (never a crash).

Metrics (metrics.json): ``estimators.<side>_<name>`` with ``force_rmse`` against that side's
truth (master: the observer's te against -T_h; slave: against T_e), ``tracking`` per (5.15):
``position_rms_free`` = RMS over free motion (slave not in contact) of fk(q_m) - fk(q_s) per task
axis, ``torque_rms_contact`` = RMS over contact of T_h - T_e per joint (truth), and
``intervals.contact`` (slave truth contact, listed); plus ``channel`` statistics per direction
(``forward`` master -> slave, ``backward``): the channel's counters and delays, ``loss_rate`` =
dropped / sent, and ``delay_bound_s`` / ``delay_bound_quantile``, the upper delay bound the
stability conditions take from that direction (the delay model's own, quantile null; for an
unbounded delay its ``bound_quantile`` point, :meth:`eaob_teleop.network.Link.stability_bounds`);
``stability_delay_bounds.<side>``: the ``t1max`` / ``t2max`` each law took and their ``source``
(``channel``, or ``controller.delay_bounds`` when the file states them).
Other readings in ``tracking`` (extra keys): ``torque_rms_contact_delayed`` / ``_displayed`` /
``torque_ms_contact`` (:func:`eaob_teleop.run.metrics.delayed_torque_readings`) and, for the delayed
P+d law, ``contact_error_terms`` (:func:`eaob_teleop.run.metrics.pd_contact_error_terms`); for the
four-channel law without a channel, ``contact_error_terms`` of
:func:`eaob_teleop.run.metrics.four_channel_contact_error_terms` (inertia, force servo, anchoring, ...).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import native
from . import metrics as _metrics
from ..scenario import Scenario
from ..errors import NUMERIC_ERRORS
from ..scenario import assemble
from ..scenario.assemble import Side
from ..sim.plant import fk_series
from ..sim.recording import Recorder
from .progress import ProgressBar
from .results import LoopResult
from .single_arm import _finite

__all__ = ["BilateralResult", "run_bilateral", "SIDES"]

SIDES = ("master", "slave")


@dataclass
class BilateralResult:
    """A bilateral run; compatible with :func:`~eaob_teleop.run.write_outputs`.

    ``loops`` has one :class:`LoopResult` per side (keys ``master``, ``slave``); each side's
    arrays hold its truth (``q``, ``qd``, ``te`` = the side's T_ext of (3.9), ``tf``,
    ``contact``, ``y``, ``tau``), its estimates (``est_*``), ``x`` = fk(q) (truth), and what it
    received: ``q_d`` = the latest remote packet's q (the delayed remote position the law used),
    ``remote_age``, ``remote_seq``; the master also ``th`` (T_h), the slave ``te_env`` (T_e).
    ``q_d``/``qd_d``/``qdd_d`` of the result are the master's true q, qd, qdd.
    """

    scenario: Scenario
    t: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray
    loops: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    stable: bool = True
    failure: str = ""
    t_end_s: float = 0.0
    channel_log: dict = field(default_factory=dict)
    names: dict = field(default_factory=dict)
    #: per direction ``{"t_s", "sent", "dropped"}``: the cumulative packets sent and lost by
    #: time ``t_s`` (the loss plot; the runner: every sample, ``eaob-report``: the relay's stats)
    loss_series: dict = field(default_factory=dict)
    #: per direction ``{"delay_bound_s", "delay_bound_quantile"}``: the upper delay bound the
    #: stability conditions take from the channel (``Link.stability_notes``)
    delay_bound_notes: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------------


def _copy(a) -> np.ndarray:
    return np.array(a, dtype=float)


def _remote(latest, cls):
    """``RemoteSample.from_latest`` for the packets :func:`run_bilateral` builds (float arrays
    under every key, so ``from_packet``'s conversions return them unchanged)."""
    packet, age = latest
    if packet is None:
        return None
    d = packet.data
    return cls(d["q"], d["qd"], d["qdd"], d["torque"], float(age))


def _finite2(a, b) -> bool:
    """``_finite(a, b)`` (its sums, in its order) for two 1-D arrays, without its loop."""
    if type(a) is np.ndarray and type(b) is np.ndarray and a.ndim == 1 and b.ndim == 1:
        return math.isfinite(sum(a.tolist()) + sum(b.tolist()))
    return _finite(a, b)


def _packet(k: int, tk: float, e, Packet):
    """The packet of sample k: float copies of the estimate's q, qd, qdd and te (one (4, n) copy,
    one view per key; per-key copies when the shapes differ)."""
    try:
        b = np.array((e.q, e.qd, e.qdd, e.te), dtype=float)
    except ValueError:
        b = None
    if b is None or b.ndim != 2:
        return Packet(k, tk, {"q": _copy(e.q), "qd": _copy(e.qd), "qdd": _copy(e.qdd),
                              "torque": _copy(e.te)})
    return Packet(k, tk, {"q": b[0], "qd": b[1], "qdd": b[2], "torque": b[3]})


def _estimate_problem(side: str, e, bound: float, tk: float) -> str:
    """Why the estimate ``e`` stops the run ("" if it does not): non-finite or unhealthy, or
    |q_hat| above the divergence bound."""
    q, qd, te, theta = e.q, e.qd, e.te, e.theta
    if q.ndim == 1 and q.size and qd.ndim == 1 and te.ndim == 1 and theta.ndim == 1:
        # _finite's sums on the lists (the same additions in the same order), then max |q|
        ql = q.tolist()
        ok = e.healthy and math.isfinite(sum(ql) + sum(qd.tolist()) + sum(te.tolist())
                                         + sum(theta.tolist()))
        big = max(map(abs, ql)) if ok else 0.0
    else:
        ok = e.healthy and _finite(e.q, e.qd, e.te, e.theta)
        big = float(np.max(np.abs(q))) if ok else 0.0
    if not ok:
        return f"{side} estimate non-finite or unhealthy at t = {tk:.4f} s"
    if big > bound:
        return (f"{side} estimate |q_hat| exceeded runner.divergence_bound = {bound:g} rad "
                f"at t = {tk:.4f} s")
    return ""


class _SideRun:
    """One side's objects and recorded arrays during :func:`run_bilateral`."""

    def __init__(self, side: Side, outbox, inbox, N: int, n: int, n_theta: int) -> None:
        self.side = side.device.side
        self.plant, self.encoder = side.device.plant, side.device.encoder
        self.estimator, self.law = side.estimator, side.law
        self.outbox, self.inbox = outbox, inbox            # the channel it sends on / reads from
        self.rec = Recorder(N, n, n_theta, truth=True)
        self.lost: list[int] = []                          # samples whose packet the channel lost
        a = self.rec.a
        a["q_d"] = np.full((N, n), np.nan)
        a["remote_age"] = np.full(N, np.nan)
        a["remote_seq"] = np.full(N, -1, dtype=np.int64)
        # the recorded arrays this loop fills row by row (bound once, not looked up per sample)
        self._rows = (a["q"], a["qd"], a["y"], a["tau"])
        self._remote_rows = (a["q_d"], a["remote_age"], a["remote_seq"])
        self.tau_prev = np.zeros(n)

    def record(self, k: int, q, qd, y, tau, est, remote, latest) -> None:
        rq, rqd, ry, rtau = self._rows
        rq[k] = q
        rqd[k] = qd
        ry[k] = y
        rtau[k] = tau
        self.rec.estimate(k, est)
        if remote is not None:
            rqd_d, rage, rseq = self._remote_rows
            rqd_d[k] = remote.q
            rage[k] = remote.age_s
            rseq[k] = latest[0].seq


def _step_all(runs, k: int, tk: float, dt: float, bound: float, Packet, RemoteSample) -> tuple[list, str]:
    """Sample k on every side: measure, estimate, send, receive, torque. Returns the torques
    and "" or why the run stops at k."""
    # one pass per stage over the sides (the order of the stages is the causal order above)
    states = []
    ys = []
    for r in runs:
        q = r.plant.q
        states.append((q, r.plant.qd))
        ys.append(r.encoder.measure(q))
    ests = []
    try:
        for r, y in zip(runs, ys):
            ests.append(r.estimator.step(y, r.tau_prev, dt))
    except NUMERIC_ERRORS as exc:
        return [], f"estimator raised {type(exc).__name__}: {exc} at t = {tk:.4f} s"
    for r, e in zip(runs, ests):
        bad = _estimate_problem(r.side, e, bound, tk)
        if bad:
            return [], bad
    # --- packets out (the sender's estimates at t_k), then the latest delivered ones in
    for r, e in zip(runs, ests):
        if not r.outbox.send(_packet(k, tk, e, Packet), tk):
            r.lost.append(k)
    latest = []
    remotes = []
    for r in runs:
        lat = r.inbox.latest(tk)
        latest.append(lat)
        remotes.append(_remote(lat, RemoteSample))
    taus = [r.law.torque(e, rem, tk) for r, e, rem in zip(runs, ests, remotes)]
    if not _finite2(*taus):
        return [], f"control torque non-finite at t = {tk:.4f} s"
    # --- record (truth for metrics only)
    for r, (q, qd), y, tau, e, rem, lat in zip(runs, states, ys, taus, ests, remotes, latest):
        r.record(k, q, qd, y, tau, e, rem, lat)
    return taus, ""


def _integrate_all(runs, taus, dt: float, tk: float, bound: float) -> str:
    """Every plant over [t_k, t_k+1] with tau_k held; "" or why the run stops."""
    total, qs = 0.0, []
    for r, tau in zip(runs, taus):
        q1, qd1 = r.plant.step(tau, dt, tk)
        lq = q1.tolist()
        total = total + sum(lq) + sum(qd1.tolist())      # a NaN / inf anywhere: non-finite
        qs += lq
    if not math.isfinite(total):
        return f"plant state non-finite after t = {tk:.4f} s"
    if max(map(abs, qs)) > bound:
        return f"|q| exceeded runner.divergence_bound = {bound:g} rad after t = {tk:.4f} s"
    return ""


def _truth_series(runs, t: np.ndarray, ns: int) -> None:
    """The truth at the recorded samples from the recorded (t, q, qd): T_e of each plant's
    external torque (the compiled kernel's when the plant runs it), T_h = -T_ext on the master,
    the slave's contact, friction (3.10)."""
    for r in runs:
        a = r.rec.a
        te, contact = r.plant.env_series(t[:ns], a["q"][:ns], a["qd"][:ns])
        a["te"][:ns] = te
        a["tf"][:ns] = r.plant.friction(a["qd"][:ns])
        if r.side == "master":
            a["th"][:ns] = -te                         # T_h = -T_ext; -(-v) == v exactly
        else:
            a["te_env"][:ns] = te
            a["contact"][:ns] = contact


def run_bilateral(cfg: Scenario, progress=True, seed: int | None = None, *,
                  reference: bool = False) -> BilateralResult:
    """Run a bilateral scenario and compute its metrics.

    Args:
        cfg: a validated bilateral :class:`~eaob_teleop.scenario.Scenario`.
        progress: True (bar on stderr if a TTY, for runs over ~1.5 s), "force", or False.
        seed: overrides the scenario's seed (encoders and channel).
        reference: run the reference paths instead of the compiled ones: the plants' Python RK4
            (``Plant(fast=False)``, bit-identical) and the IEAOBs' numpy step (``kernel="numpy"``,
            equal to ~1e-9): the in-process baseline of ``eaob-bench scenario``.

    Returns:
        :class:`BilateralResult` with ``metrics`` filled.
    """
    from ..control import RemoteSample
    from ..network.packet import Packet

    if cfg.type != "bilateral":
        raise ValueError(f"run_bilateral: runs bilateral scenarios, got type {cfg.type!r}")
    wall0 = time.perf_counter()
    spec = cfg.spec
    model = cfg.build_model()
    n, n_theta = model.n, model.n_theta
    dt, N = spec.dt, spec.samples
    t = np.round(np.arange(N) * dt, 12)
    seed = spec.seed if seed is None else int(seed)
    link = assemble.build_link(cfg, seed)
    sides = {s: assemble.build_side(cfg, s, model, link, seed=seed, reference=reference) for s in SIDES}
    runs = [_SideRun(sides["master"], link.forward, link.backward, N, n, n_theta),
            _SideRun(sides["slave"], link.backward, link.forward, N, n, n_theta)]
    runs[0].rec.a["th"] = np.full((N, n), np.nan)
    runs[1].rec.a["te_env"] = np.full((N, n), np.nan)
    bound = spec.runner.divergence_bound
    failure = ""
    last = -1
    bar = ProgressBar(N, enabled=progress)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for k, tk in enumerate(t.tolist()):     # tk: float(t[k])
            taus, failure = _step_all(runs, k, tk, dt, bound, Packet, RemoteSample)
            if failure:
                break
            last = k
            if k < N - 1:
                failure = _integrate_all(runs, taus, dt, tk, bound)
                if failure:
                    break
            for r, tau in zip(runs, taus):
                r.tau_prev = tau
            if (k & 255) == 0:
                bar.update(k, f"{tk:6.2f} s")
        _truth_series(runs, t, last + 1)
    bar.update(N)
    bar.close()
    return _result(cfg, model, sides, runs, link, t, last + 1, failure, wall0)


def _result(cfg, model, sides, runs, link, t, samples, failure, wall0) -> BilateralResult:
    """The run's :class:`BilateralResult` (arrays cut at ``samples``) with its metrics."""
    wall = time.perf_counter() - wall0
    N = t.shape[0]
    stable = failure == "" and samples == N
    if not stable and not failure:
        failure = "stopped early"
    ts = t[:samples]
    loops = {}
    for r in runs:
        s = sides[r.side]
        arrays = r.rec.cut(samples)
        arrays["t"] = ts
        q = arrays["q"]
        x = fk_series(model, q) if samples else None        # the kernel's fk, bit-identical
        arrays["x"] = (x if x is not None else
                       np.array([np.asarray(model.fk(row), dtype=float).ravel() for row in q])
                       if samples else np.zeros((0, 0)))
        flags = assemble.estimator_flags(s.kind, s.params, s.estimator)
        loops[r.side] = LoopResult(name=s.name, kind=s.kind, loop="own", arrays=arrays, stable=stable,
                                   failure=failure, t_end_s=float(ts[-1]) if samples else 0.0,
                                   wall_time_s=wall, estimates_theta=flags[0], estimates_friction=flags[1])
    # the slave's "master" view uses the true master state: record it on the result
    a_m = loops["master"].arrays
    dt = cfg.spec.dt
    qdd_true = np.gradient(a_m["qd"], dt, axis=0) if samples > 1 else np.zeros_like(a_m["qd"])
    result = BilateralResult(scenario=cfg, t=ts, q_d=a_m["q"], qd_d=a_m["qd"], qdd_d=qdd_true,
                             loops=loops, stable=stable, failure=failure,
                             t_end_s=float(ts[-1]) if samples else 0.0,
                             names={s: sides[s].name for s in SIDES})
    result.channel_log = {"forward": link.forward.stats.as_dict(), "backward": link.backward.stats.as_dict()}
    result.delay_bound_notes = link.stability_notes()
    for r in runs:                    # the master sends forward, the slave backward
        lost = np.zeros(samples, dtype=np.int64)
        lost[[k for k in r.lost if k < samples]] = 1
        result.loss_series["forward" if r.side == "master" else "backward"] = {
            "t_s": ts, "sent": np.arange(1, samples + 1, dtype=np.int64), "dropped": np.cumsum(lost)}
    result.laws = {s: sides[s].law for s in SIDES}
    result.wall_time_s = time.perf_counter() - wall0
    result.metrics = bilateral_metrics(result)
    result.metrics["native"] = native.status()        # which compiled paths ran
    return result


def four_channel_terms(result: BilateralResult) -> dict | None:
    """The parts of T_h - T_e under the four-channel law (4.23), summed over both sides, for
    :func:`eaob_teleop.run.metrics.four_channel_contact_error_terms` (its docstring has the algebra).

    Only for a run without a channel: each side's law then read the other side's estimate of the
    same sample (checked on ``remote_seq``), so the terms are exact; None otherwise, or when the
    run has no samples.
    """
    laws = getattr(result, "laws", None) or {}
    if len(laws) != 2 or result.t.shape[0] == 0:
        return None
    T = result.t.shape[0]
    a = {side: result.loops[side].arrays for side in SIDES}
    if any(not np.array_equal(a[s]["remote_seq"], np.arange(T)) for s in SIDES):
        return None
    d = result.scenario.data
    model = laws["master"].model                 # the run's model (both laws were built on it)
    n = model.n
    zero = np.zeros(n)

    def rows(q, qd, theta):                      # h = C(q, qd) qd + g(q) per sample
        th = np.broadcast_to(theta, (T, len(theta))) if np.ndim(theta) == 1 else theta
        return np.array([model.rnea(q[k], qd[k], zero, th[k]) for k in range(T)])

    out = {key: np.zeros((T, n)) for key in ("inertia", "force", "anchoring", "coupling",
                                              "compensation")}
    for side, other in (("master", "slave"), ("slave", "master")):
        law, x, r = laws[side], a[side], a[other]
        theta_true = np.asarray(d["plant"][side]["theta"], dtype=float)
        h_true = rows(x["q"], x["qd"], theta_true)
        h_hat = rows(x["est_q"], x["est_qd"], x["est_theta"])
        out["inertia"] += x["tau"] - x["te"] - x["tf"] - h_true
        out["compensation"] += h_true + x["tf"] - h_hat - (x["est_tf"] if law.compensate_friction else 0.0)
        coup = (-(x["est_qd"] - r["est_qd"]) @ law.Kv.T - (x["est_q"] - r["est_q"]) @ law.Kp.T)
        servo = -(x["est_te"] + r["est_te"]) @ law.Kf.T
        anch = -x["est_qd"] @ law.D.T
        if law.gains == "acceleration":
            G = np.array([model.inertia(x["est_q"][k], x["est_theta"][k]) for k in range(T)])
            g = lambda v, G=G: np.einsum("kij,kj->ki", G, v)
        else:
            g = lambda v: v
        out["coupling"] -= g(coup)
        out["force"] -= g(servo) + (x["est_te"] if law.compensate_external else 0.0)
        out["anchoring"] -= g(anch)
    return out


def _delayed_error(a_s: dict, x_m: np.ndarray) -> np.ndarray:
    """fk(q_s(t)) - fk(q_m(t - t1)) with t1 the age of the master packet the slave used
    (true master position at that packet's send sample); NaN rows before the first packet."""
    seq = a_s["remote_seq"]
    out = np.full_like(a_s["x"], np.nan)
    ok = seq >= 0
    out[ok] = a_s["x"][ok] - x_m[seq[ok]]
    return out


def bilateral_metrics(result: BilateralResult) -> dict:
    """The metrics.json dict of a bilateral run (see the module docstring)."""
    d = result.scenario.data
    gap = float(d["runner"]["merge_gap_s"])
    p = d["plant"]
    lm, ls = result.loops["master"], result.loops["slave"]
    a_m, a_s = lm.arrays, ls.arrays
    T = result.t.shape[0]
    contact_s = np.asarray(a_s["contact"], dtype=bool)
    contact_any = contact_s.any(axis=1) if T else np.zeros(0, dtype=bool)
    intervals = _metrics.contact_intervals(result.t, contact_s, gap)
    per = {}
    for side, lp in result.loops.items():
        rec = dict(lp.arrays)
        rec["contact"] = contact_s            # the slave's truth contact is the run's contact
        m = _metrics.estimator_metrics(
            rec, theta_true=p[side]["theta"], vv_true=p[side]["vv"], vc_true=p[side]["vc"],
            estimates_theta=lp.estimates_theta, estimates_friction=lp.estimates_friction,
            merge_gap_s=gap, side=side)
        m.pop("tracking", None)               # the run's tracking is the bilateral one below
        m.update({"kind": lp.kind, "stable": lp.stable, "failure": lp.failure or None,
                  "t_end_s": lp.t_end_s,
                  "truth": "-T_h (the master's T_ext of (3.9))" if side == "master" else "T_e"})
        if T:
            m["theta_series_final"] = _metrics.finite_list(lp.arrays["est_theta"][-1])
        per[lp.name] = m
    free = ~contact_any
    ex = a_m["x"] - a_s["x"] if T else np.zeros((0, 1))
    eq = a_m["q"] - a_s["q"] if T else np.zeros((0, 1))
    dtorque = a_m["th"] - a_s["te_env"] if T else np.zeros((0, 1))
    ex_del = _delayed_error(a_s, a_m["x"]) if T else np.zeros((0, 1))
    ok_del = free & np.all(np.isfinite(ex_del), axis=1) if T else free
    tracking = {
        "position_rms_free": _metrics.finite_list(_metrics.masked_rmse(ex, free)),
        "torque_rms_contact": _metrics.finite_list(_metrics.masked_rmse(dtorque, contact_any)),
        "torque_rms_contact_estimated": _metrics.finite_list(_metrics.masked_rmse(
            (-a_m["est_te"] - a_s["est_te"]) if T else dtorque, contact_any)),
        "position_rms_free_joint": _metrics.finite_list(_metrics.masked_rmse(eq, free)),
        "position_rms_free_delayed": _metrics.finite_list(_metrics.masked_rmse(np.nan_to_num(ex_del), ok_del)),
        "position_space": "task (model.fk), master minus slave, truth",
        "free_fraction": float(np.mean(free)) if T else None,
    }
    if T and "remote_seq" in a_m:
        tracking.update(_metrics.delayed_torque_readings(
            a_m["th"], a_s["te_env"], -a_m["est_te"], a_s["est_te"], contact_any, a_m["remote_seq"]))
        laws = getattr(result, "laws", None) or {}
        if d["controller"].get("type") == "delayed_force_position" and len(laws) == 2:
            tracking["contact_error_terms"] = _metrics.pd_contact_error_terms(
                dtorque, contact_any, K_m=laws["master"].K, K_s=laws["slave"].K,
                P_m=laws["master"].P, P_s=laws["slave"].P, qd_m=a_m["est_qd"], qd_s=a_s["est_qd"],
                q_m=a_m["est_q"], q_s=a_s["est_q"], q_s_recv=a_m["q_d"], q_m_recv=a_s["q_d"])
        if d["controller"].get("type") == "four_channel" and len(laws) == 2:
            terms = four_channel_terms(result)
            if terms is not None:
                tracking["contact_error_terms"] = _metrics.four_channel_contact_error_terms(
                    dtorque, contact_any, terms, intervals, result.t)
    chan = {}
    for direction, st in result.channel_log.items():
        chan[direction] = {k: st.get(k) for k in ("sent", "delivered", "delivered_unique", "dropped",
                                                   "duplicated", "reordered", "in_flight",
                                                   "delay_min", "delay_mean", "delay_max", "delay_last",
                                                   "loss_rate")}
        chan[direction].update(result.delay_bound_notes.get(direction)
                               or {"delay_bound_s": None, "delay_bound_quantile": None})
    age = {}
    for side, lp in result.loops.items():
        ra = lp.arrays["remote_age"]
        ra = ra[np.isfinite(ra)]
        age[side] = ({"min": float(ra.min()), "mean": float(ra.mean()), "max": float(ra.max())}
                     if ra.size else None)
    motion = {side: {"q_min": _metrics.finite_list(np.min(lp.arrays["q"], axis=0)) if T else None,
                     "q_max": _metrics.finite_list(np.max(lp.arrays["q"], axis=0)) if T else None}
              for side, lp in result.loops.items()}
    warnings = {side: list(getattr(law, "stability_warnings", []))
                for side, law in getattr(result, "laws", {}).items()}
    bounds = {side: {"t1max": law.t1max, "t2max": law.t2max,
                     "source": getattr(law, "delay_bounds_source", None)}
              for side, law in getattr(result, "laws", {}).items()}
    return _metrics.json_safe({
        "scenario": result.scenario.name,
        "type": "bilateral",
        "description": result.scenario.description,
        "duration_s": float(d["duration_s"]),
        "dt": float(d["dt"]),
        "seed": int(d["seed"]),
        "model": d["model"],
        "controller": d["controller"].get("type"),
        "estimators": per,
        "tracking": tracking,
        "intervals": {"contact": intervals},
        "channel": chan,
        "remote_age": age,
        "motion": motion,
        "stable": result.stable,
        "failure": result.failure or None,
        "t_end_s": result.t_end_s,
        "stability_warnings": warnings,
        "stability_delay_bounds": bounds,
        "wall_time_s": result.wall_time_s,
        "wall_s_per_sim_s": result.wall_time_s / max(result.t_end_s, 1e-9),
        "overrides": list(result.scenario.overrides),
    })
