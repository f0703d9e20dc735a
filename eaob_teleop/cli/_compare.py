"""``eaob-compare``'s work: a plan of laws x observers x channels on one base scenario, the runs
(a process pool, resumable), the comparison metrics, the table (Markdown, JSON) and the plots.

A plan (YAML)::

    base: thesis_5_4_3              # a scenario name or path (relative to the plan's folder)
    set: [duration_s=12]            # overrides of the base (optional)
    seed: 0                         # the runs' seed (optional: the base's)
    laws:                           # name -> the scenario's controller section (or null: the
      pd: {type: delayed_force_position, Km: [0.8, 0.8], Pm: [2, 2], Ks: [0.8, 0.8], Ps: [2, 2]}
      tdpa: {type: tdpa, K: [0.8, 0.8], P: [2, 2]}
    observers:                      # name -> overrides (a list of key=value) or a mapping that
      ieaob1: []                    #   replaces the estimators section; optional: the base's
    channels:                       # name -> the channel section; optional: the base's
      thesis: {forward: {...}, backward: {...}}

Cases are every law x observer x channel, named ``<law>/<observer>/<channel>``; each is the base
with the controller, estimators and channel replaced and the overrides applied, validated as any
scenario file. A finished case is written to ``OUT/cases/<id>.json`` with a digest of its
resolved scenario; a rerun skips every case whose digest matches (resume after an interruption),
``fresh`` reruns all.

Metrics of a case (all from the runner's arrays; truth where it says so):

- ``stable``, ``failure``, ``max_abs_q`` (rad, both sides, truth);
- ``position_rms_free_mm``: |RMS over free motion of fk(q_m) - fk(q_s)| (5.15), in mm of fk's
  length unit (m);
- ``torque_rms_contact``: |RMS over contact of T_h - T_e| (5.15), N m, truth;
- ``k_felt`` / ``k_env``: along the contact direction d (the principal axis of T_e over contact,
  joint space), the least-squares slope over contact of d . T_h against d . q_m (the stiffness
  the operator feels) and of d . T_e against d . q_s (the environment's, as the slave meets it),
  N m/rad, and ``k_ratio`` = k_felt / k_env (1: transparent);
- ``energy``: the passivity observer of the controllers + channel two-port, seed 001 (7.5):
  ``E(t) = -integral (tau_m . qd_m + tau_s . qd_s) dt``, tau = T_c - g(q_hat, theta_hat) -
  T_f_hat (the control torque beyond the compensation), qd the true velocity; ``energy_created``
  = max(0, -min_t E) (J), the most the network gave out beyond what it took in, and
  ``energy_final`` = E(T);
- ``force_rmse``: |force RMSE| per side (the estimator's te against the side's truth);
- ``channel_stats``: per direction the measured loss rate and delays and the stability bound taken.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["Case", "Plan", "load_plan", "plan_from_flags", "case_metrics", "channel_energy",
           "contact_direction", "felt_stiffness", "build_plan", "write_outputs", "run_plan", "markdown_table", "SERIES_EVERY"]

#: the decimation of the energy series kept in a case's JSON (for the plots)
SERIES_EVERY = 20
_SECTIONS = ("base", "set", "seed", "duration_s", "laws", "observers", "channels", "description")


@dataclass
class Case:
    """One run of a plan: ids, the resolved scenario data and its digest."""

    id: str
    law: str
    observer: str
    channel: str
    data: dict
    overrides: list
    base_path: str
    seed: int | None
    digest: str = ""


@dataclass
class Plan:
    """A parsed plan: the base scenario's data, its path, and the cases."""

    base: str
    base_path: Path
    cases: list = field(default_factory=list)
    description: str = ""


def _names(key: str, value, default_name: str | None) -> dict:
    if value is None:
        return {default_name: None} if default_name else {}
    if not isinstance(value, dict) or not value:
        raise ConfigError(key, "expected a mapping name -> entry", value)
    for name in value:
        if not isinstance(name, str) or not name or "/" in name:
            raise ConfigError(f"{key}.{name}", "a name must be a non-empty string without '/'",
                              name)
    return value


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def build_plan(doc: dict, where: Path | None = None) -> Plan:
    """The :class:`Plan` of a plan mapping (see the module docstring).

    Raises:
        ConfigError: an unknown key, a missing base or laws, a case that does not validate
            (naming the case).
    """
    from ..scenario import Scenario, find_scenario, load_yaml

    if not isinstance(doc, dict):
        raise ConfigError("plan", "expected a mapping", doc)
    for k in doc:
        if k not in _SECTIONS:
            raise ConfigError(f"plan.{k}", f"unknown key; known: {', '.join(_SECTIONS)}", doc[k])
    if "base" not in doc:
        raise ConfigError("plan.base", "required (a scenario name or path)", has_value=False)
    base = str(doc["base"])
    cand = Path(base)
    if where is not None and not cand.is_absolute() and (where / cand).is_file():
        cand = where / cand
    base_path = find_scenario(cand if cand.is_file() else base)
    base_data = load_yaml(base_path)
    if not isinstance(base_data, dict) or base_data.get("type") != "bilateral":
        raise ConfigError("plan.base", "expected a bilateral scenario", base)
    sets = doc.get("set") or []
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise ConfigError("plan.set", "expected a list of key=value strings", sets)
    if doc.get("duration_s") is not None:
        sets = list(sets) + [f"duration_s={float(doc['duration_s'])}"]
    seed = doc.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise ConfigError("plan.seed", "expected an integer", seed)
    laws = _names("plan.laws", doc.get("laws"), None)
    if not laws:
        raise ConfigError("plan.laws", "required: at least one law", has_value=False)
    observers = _names("plan.observers", doc.get("observers"), "base")
    channels = _names("plan.channels", doc.get("channels"), "base")
    plan = Plan(base=base, base_path=base_path, description=str(doc.get("description", "")))
    for lname, ctrl in laws.items():
        for oname, obs in observers.items():
            for cname, chan in channels.items():
                data = copy.deepcopy(base_data)
                over = list(sets)
                if ctrl is not None:
                    if not isinstance(ctrl, dict):
                        raise ConfigError(f"plan.laws.{lname}", "expected a controller mapping",
                                          ctrl)
                    data["controller"] = copy.deepcopy(ctrl)
                if isinstance(obs, dict):
                    data["estimators"] = copy.deepcopy(obs)
                elif isinstance(obs, list):
                    over += [str(s) for s in obs]
                elif obs is not None:
                    raise ConfigError(f"plan.observers.{oname}",
                                      "expected a list of key=value or an estimators mapping", obs)
                if chan is not None:
                    if not isinstance(chan, dict):
                        raise ConfigError(f"plan.channels.{cname}", "expected a channel mapping",
                                          chan)
                    data["channel"] = copy.deepcopy(chan)
                cid = f"{lname}/{oname}/{cname}"
                try:
                    Scenario.from_dict(copy.deepcopy(data), name=cid, overrides=over,
                                       path=base_path)
                except ConfigError as exc:
                    raise ConfigError(f"case {cid}", str(exc), has_value=False) from None
                case = Case(cid, lname, oname, cname, data, over, str(base_path), seed)
                case.digest = _digest({"data": data, "overrides": over, "seed": seed})
                plan.cases.append(case)
    return plan


def load_plan(path) -> Plan:
    """Read a plan file (YAML) and build it."""
    from ..scenario import load_yaml

    path = Path(path)
    if not path.is_file():
        raise ConfigError("plan", "no such file", str(path))
    return build_plan(load_yaml(path), path.parent)


def _named_yaml(flag: str, text: str):
    from ..scenario import parse_value

    name, sep, value = text.partition("=")
    if not sep or not name:
        raise ConfigError(flag, "expected NAME=YAML", text)
    return name, parse_value(value) if value.strip() else None


def plan_from_flags(base: str, laws: list[str], observers: list[str], channels: list[str],
                    sets: list[str], seed: int | None, duration_s: float | None) -> Plan:
    """A plan from ``--base``, ``--law NAME=YAML``, ``--observer NAME=key=value;...``,
    ``--channel NAME=YAML`` and ``--set``."""
    doc: dict = {"base": base, "set": list(sets)}
    if seed is not None:
        doc["seed"] = seed
    if duration_s is not None:
        doc["duration_s"] = duration_s
    doc["laws"] = dict(_named_yaml("--law", t) for t in laws) or None
    if observers:
        obs = {}
        for t in observers:
            name, _, rest = t.partition("=")
            obs[name] = [s for s in rest.split(";") if s]
        doc["observers"] = obs
    if channels:
        doc["channels"] = dict(_named_yaml("--channel", t) for t in channels)
    return build_plan(doc)


# ----------------------------------------------------------------------------------------------
# metrics
# ----------------------------------------------------------------------------------------------


def channel_energy(result) -> tuple[np.ndarray, np.ndarray]:
    """``(t, E)``: the passivity observer of the controllers + channel two-port (7.5),
    ``E(t_k) = -sum_{l < k} (tau_m . qd_m + tau_s . qd_s)(t_l) dt`` with tau = T_c -
    g(q_hat, theta_hat) - T_f_hat and qd the true velocity at t_l (the torque is held over
    [t_l, t_l+1])."""
    t = result.t
    T = t.shape[0]
    if T == 0:
        return t, np.zeros(0)
    model = result.laws["master"].model
    dt = float(result.scenario.dt)
    power = np.zeros(T)
    for side in ("master", "slave"):
        a = result.loops[side].arrays
        g = np.array([model.gravity(a["est_q"][k], a["est_theta"][k]) for k in range(T)])
        tau = a["tau"] - g - a["est_tf"]
        power += np.einsum("ki,ki->k", tau, a["qd"])
    E = np.concatenate([[0.0], -np.cumsum(power[:-1]) * dt])
    return t, E


def contact_direction(force: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
    """The unit joint-space direction d of the largest spread of ``force`` over ``mask`` (its
    first principal axis, sign so that the mean of d . force is >= 0); None if no contact."""
    f = force[mask]
    f = f[np.all(np.isfinite(f), axis=1)]
    if f.shape[0] < 2:
        return None
    _, _, vt = np.linalg.svd(f, full_matrices=False)
    d = vt[0]
    return d if float(np.mean(f @ d)) >= 0.0 else -d


def felt_stiffness(force: np.ndarray, q: np.ndarray, mask: np.ndarray, d: np.ndarray | None,
                   minimum: int = 50) -> float | None:
    """The least-squares slope (with intercept) of ``d . force`` against ``d . q`` over the
    samples of ``mask``: a stiffness along the contact direction d (N m/rad); None where fewer
    than ``minimum`` samples, no direction or no spread of q."""
    if d is None:
        return None
    ok = mask & np.all(np.isfinite(force), axis=1) & np.all(np.isfinite(q), axis=1)
    f, x = force[ok] @ d, q[ok] @ d
    if f.size < minimum or float(np.ptp(x)) <= 1e-9:
        return None
    xc = x - x.mean()
    return float(np.dot(xc, f - f.mean()) / np.dot(xc, xc))


def _norm(v):
    if v is None:
        return None
    vals = [x for x in v if x is not None]
    if not vals or len(vals) != len(v):
        return None
    return float(math.sqrt(sum(x * x for x in vals)))


def case_metrics(result) -> dict:
    """The comparison metrics of one :class:`~eaob_teleop.run.bilateral.BilateralResult`
    (module docstring)."""
    m = result.metrics
    tr = m["tracking"]
    a_m, a_s = result.loops["master"].arrays, result.loops["slave"].arrays
    T = result.t.shape[0]
    contact = np.asarray(a_s["contact"], dtype=bool).any(axis=1) if T else np.zeros(0, bool)
    d = contact_direction(a_s["te_env"], contact) if T else None
    k_felt = felt_stiffness(a_m["th"], a_m["q"], contact, d) if T else None
    k_env = felt_stiffness(a_s["te_env"], a_s["q"], contact, d) if T else None
    ratio = None if (k_felt is None or k_env is None or abs(k_env) < 1e-12) else k_felt / k_env
    t, E = channel_energy(result)
    force = {}
    for name, est in m["estimators"].items():
        force[est.get("side", name.split("_")[0])] = _norm(est.get("force_rmse"))
    pos = _norm(tr.get("position_rms_free"))
    max_q = max((float(np.max(np.abs(result.loops[s].arrays["q"]))) if T else 0.0)
                for s in ("master", "slave"))
    return {
        "stable": bool(result.stable),
        "failure": result.failure or None,
        "t_end_s": float(result.t_end_s),
        "max_abs_q": max_q,
        "position_rms_free_mm": None if pos is None else 1e3 * pos,
        "torque_rms_contact": _norm(tr.get("torque_rms_contact")),
        "contact_fraction": float(contact.mean()) if T else 0.0,
        "contact_direction": None if d is None else d.tolist(),
        "k_felt": k_felt,
        "k_env": k_env,
        "k_ratio": ratio,
        "energy_created": float(max(0.0, -float(E.min()))) if E.size else 0.0,
        "energy_final": float(E[-1]) if E.size else 0.0,
        "force_rmse": force,
        "stability_warnings": m.get("stability_warnings"),
        "channel_stats": {d: {k: c.get(k) for k in ("loss_rate", "delay_mean", "delay_max",
                                               "delay_bound_s")}
                    for d, c in (m.get("channel") or {}).items()},
        "energy_series": {"t": t[::SERIES_EVERY].tolist(), "E": E[::SERIES_EVERY].tolist()},
    }


# ----------------------------------------------------------------------------------------------
# runs
# ----------------------------------------------------------------------------------------------


def _case_file(out: Path, case: Case) -> Path:
    return out / "cases" / (case.id.replace("/", "__") + ".json")


def run_case(case: Case) -> dict:
    """Run one case (in a worker process) and return its record."""
    import logging

    from ..run.bilateral import run_bilateral
    from ..scenario import Scenario

    logging.getLogger("eaob_teleop").setLevel(logging.ERROR)
    cfg = Scenario.from_dict(copy.deepcopy(case.data), name=case.id, overrides=case.overrides,
                             path=Path(case.base_path))
    wall0 = time.perf_counter()
    with np.errstate(all="ignore"):
        result = run_bilateral(cfg, progress=False, seed=case.seed)
        metrics = case_metrics(result)
    return {"id": case.id, "law": case.law, "observer": case.observer, "channel": case.channel,
            "digest": case.digest, "seed": case.seed if case.seed is not None else cfg.seed,
            "controller": cfg.data["controller"].get("type"),
            "wall_s": time.perf_counter() - wall0, **metrics}


def _done(out: Path, case: Case) -> dict | None:
    f = _case_file(out, case)
    if not f.is_file():
        return None
    try:
        rec = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("digest") == case.digest else None


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def run_plan(plan: Plan, out: Path, *, jobs: int | None = None, fresh: bool = False,
             progress=True, log=None) -> tuple[list[dict], int, list[str]]:
    """Run every unfinished case of ``plan`` on a process pool of ``jobs`` workers (default
    ``os.cpu_count()``), each finished case written at once to OUT/cases/.

    Returns:
        ``(records in plan order, cases run now, errors)``; a case that raised is an error
        ``"<id>: <exception>"`` and has no record.
    """
    from ..run.progress import ProgressBar

    out = Path(out)
    records: dict[str, dict] = {}
    todo = []
    for case in plan.cases:
        rec = None if fresh else _done(out, case)
        if rec is not None:
            records[case.id] = rec
        else:
            todo.append(case)
    if log and records:
        log(f"{len(records)} of {len(plan.cases)} cases already done (resumed)")
    errors: list[str] = []
    bar = ProgressBar(len(plan.cases), enabled=progress, delay_s=0.0)
    bar.update(len(records), f"{len(records)}/{len(plan.cases)} cases")
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    if todo:
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
            futures = {pool.submit(run_case, c): c for c in todo}
            pending = set(futures)
            try:
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        case = futures[fut]
                        try:
                            rec = fut.result()
                        except Exception as exc:  # noqa: BLE001 - reported per case
                            errors.append(f"{case.id}: {type(exc).__name__}: {exc}")
                            continue
                        _write_atomic(_case_file(out, case), json.dumps(rec, indent=1) + "\n")
                        records[case.id] = rec
                        if log:
                            log(f"done {case.id}: stable={rec['stable']} ({rec['wall_s']:.0f} s)")
                    bar.update(len(records) + len(errors),
                               f"{len(records)}/{len(plan.cases)} cases")
            except KeyboardInterrupt:
                for fut in pending:
                    fut.cancel()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    bar.update(len(plan.cases))
    bar.close()
    ordered = [records[c.id] for c in plan.cases if c.id in records]
    return ordered, len(todo), errors


# ----------------------------------------------------------------------------------------------
# table and plots
# ----------------------------------------------------------------------------------------------


def _f(x, fmt="{:.3g}") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return fmt.format(x)


def _kk(r) -> str:
    if r.get("k_felt") is None or r.get("k_env") is None:
        return "-"
    return f"{_f(r['k_felt'], '{:.3g}')} / {_f(r['k_env'], '{:.3g}')} = {_f(r['k_ratio'], '{:.2f}')}"


#: the table's header (a pipe inside a cell is escaped)
COLUMNS = ("law", "observer", "channel", "stable", r"max \|q\| (rad)", "position RMS free (mm)",
           "T_h - T_e RMS contact (N m)", "k_felt / k_env (N m/rad)", "energy created (J)",
           "E final (J)", "force RMSE master / slave (N m)")


def markdown_table(records: list[dict]) -> str:
    """The comparison table (one row per case) in Markdown."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "| " + " | ".join("---" for _ in COLUMNS) + " |"]
    for r in records:
        stable = "yes" if r["stable"] else f"**no** ({_f(r['t_end_s'], '{:.2f}')} s)"
        fr = r.get("force_rmse") or {}
        lines.append("| " + " | ".join([
            r["law"], r["observer"], r["channel"], stable, _f(r["max_abs_q"], "{:.3f}"),
            _f(r["position_rms_free_mm"], "{:.3g}"), _f(r["torque_rms_contact"], "{:.3g}"),
            _kk(r), _f(r["energy_created"], "{:.3g}"),
            _f(r["energy_final"], "{:.3g}"),
            f"{_f(fr.get('master'), '{:.3g}')} / {_f(fr.get('slave'), '{:.3g}')}"]) + " |")
    return "\n".join(lines) + "\n"


def write_outputs(plan: Plan, records: list[dict], out: Path, plots: bool = True) -> list[Path]:
    """OUT/table.md, OUT/table.json and (``plots``) OUT/compare.png and OUT/energy.png."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    head = f"Base `{plan.base}`" + (f": {plan.description}" if plan.description else "")
    md = out / "table.md"
    md.write_text(head + "\n\n" + markdown_table(records), encoding="utf-8")
    js = out / "table.json"
    rows = [{k: v for k, v in r.items() if k != "energy_series"} for r in records]
    js.write_text(json.dumps({"base": plan.base, "description": plan.description, "cases": rows},
                             indent=1) + "\n", encoding="utf-8")
    written = [md, js]
    if plots and records:
        written += _plots(records, out)
    return written


def _plots(records: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [r["id"] for r in records]
    y = np.arange(len(records))
    panels = (("position_rms_free_mm", "position RMS free (mm)"),
              ("torque_rms_contact", "T_h - T_e RMS contact (N m)"),
              ("energy_created", "energy created (J)"), ("max_abs_q", "max |q| (rad)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 0.35 * len(records) + 1.5),
                             sharey=True)
    for ax, (key, title) in zip(axes, panels):
        vals = [r.get(key) if r.get(key) is not None else np.nan for r in records]
        colors = ["tab:blue" if r["stable"] else "tab:red" for r in records]
        ax.barh(y, vals, color=colors)
        ax.set_xscale("symlog", linthresh=1e-3)      # unstable runs are orders larger
        ax.set_title(title, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y)
    axes[0].set_yticklabels(labels, fontsize=7)
    axes[0].invert_yaxis()
    fig.tight_layout()
    p1 = out / "compare.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for r in records:
        s = r.get("energy_series") or {}
        ax.plot(s.get("t", []), s.get("E", []), lw=1, label=r["id"],
                ls="-" if r["stable"] else "--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("E(t) (J), (7.5) observer")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    p2 = out / "energy.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]
