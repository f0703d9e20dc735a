"""PNG figures of a run, laid out like the thesis figures (matplotlib, Agg backend, no display).

Per estimator NAME:

- ``NAME_tracking.png``: desired (D), actual (A) and estimated (E) position per joint
  (Figures 3.2, 3.12, 3.22 ...), truth contact shaded;
- ``NAME_te.png``: T_e estimate vs simulator truth per joint (Figures 3.3, 3.13, 3.23 ...);
- ``NAME_params.png``: theta_hat / theta_true and vv_hat, vc_hat against the truth, for
  estimators that estimate them (Figures 3.4, 3.5, 3.32, 5.3, 5.4);
- ``NAME_nis.png``: normalized innovation squared and the estimator's contact flag against the
  truth contact, for stochastic estimators.

And ``te_compare.png``: every estimator's T_e on one axis per joint with the truth.

Bilateral runs (:func:`plot_bilateral`): ``position.png``, ``forces.png``, ``delays.png``,
``loss.png`` (:func:`plot_loss`: packets lost per direction, cumulative and in a sliding window)
and ``<side>_params.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_result", "plot_tracking", "plot_te", "plot_params", "plot_nis", "plot_te_compare",
           "plot_bilateral", "plot_loss", "window_loss_rate", "pyplot", "decimate", "shade_contact",
           "save_figure"]

_MAX_POINTS = 4000


def pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def decimate(T: int) -> slice:
    return slice(None, None, max(1, T // _MAX_POINTS))


def shade_contact(ax, t, contact) -> None:
    """Shade the intervals where ``contact`` (T,) holds."""
    if contact.size == 0 or not contact.any():
        return
    d = np.diff(contact.astype(np.int8))
    starts = list(np.flatnonzero(d == 1) + 1)
    stops = list(np.flatnonzero(d == -1))
    if contact[0]:
        starts.insert(0, 0)
    if contact[-1]:
        stops.append(contact.size - 1)
    for a, b in zip(starts, stops):
        ax.axvspan(t[a], t[b], color="0.85", zorder=0, lw=0)


def save_figure(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    pyplot().close(fig)
    return path


def plot_tracking(lp, title: str, path: Path) -> Path:
    plt = pyplot()
    a = lp.arrays
    t = a["t"]
    s = decimate(t.size)
    n = a["q"].shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        shade_contact(ax, t[s], a["contact"][s, i])
        ax.plot(t[s], a["q_d"][s, i], "k--", lw=1.0, label="D (desired)")
        ax.plot(t[s], a["q"][s, i], "b-", lw=1.2, label="A (actual)")
        ax.plot(t[s], a["est_q"][s, i], "r:", lw=1.2, label="E (estimated)")
        ax.set_ylabel(f"q{i + 1} (rad)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_te(lp, title: str, path: Path) -> Path:
    plt = pyplot()
    a = lp.arrays
    t = a["t"]
    s = decimate(t.size)
    n = a["te"].shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        shade_contact(ax, t[s], a["contact"][s, i])
        ax.plot(t[s], a["te"][s, i], "k-", lw=1.2, label="T_e (truth)")
        ax.plot(t[s], a["est_te"][s, i], "r-", lw=0.9, alpha=0.85, label="T_e estimate")
        ax.set_ylabel(f"T_e{i + 1} (N m)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_params(lp, theta_true, vv_true, vc_true, title: str, path: Path) -> Path:
    plt = pyplot()
    a = lp.arrays
    t = a["t"]
    s = decimate(t.size)
    rows = int(lp.estimates_theta) + int(lp.estimates_friction)
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.8 * rows), sharex=True, squeeze=False)
    r = 0
    if lp.estimates_theta:
        ax = axes[r, 0]
        th = np.asarray(theta_true, dtype=float)
        denom = np.where(np.abs(th) < 1e-12, 1.0, th)
        for j in range(th.size):
            ax.plot(t[s], a["est_theta"][s, j] / denom[j], lw=1.0, label=f"theta{j + 1}")
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_ylabel("theta_hat / theta")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(th.size, 5))
        r += 1
    if lp.estimates_friction:
        ax = axes[r, 0]
        n = a["est_vv"].shape[1]
        for j in range(n):
            line, = ax.plot(t[s], a["est_vv"][s, j], lw=1.0, label=f"vv{j + 1}")
            ax.axhline(vv_true[j], color=line.get_color(), ls="--", lw=0.7)
            line, = ax.plot(t[s], a["est_vc"][s, j], lw=1.0, ls="-.", label=f"vc{j + 1}")
            ax.axhline(vc_true[j], color=line.get_color(), ls=":", lw=0.7)
        ax.set_ylabel("friction coefficients")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(2 * n, 6))
    axes[0, 0].set_title(title + " (dashed: truth)")
    axes[-1, 0].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_nis(lp, title: str, path: Path) -> Path:
    plt = pyplot()
    a = lp.arrays
    t = a["t"]
    s = decimate(t.size)
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
    truth = a["contact"].any(axis=1)
    shade_contact(axes[0], t[s], truth[s])
    axes[0].semilogy(t[s], np.maximum(a["est_nis"][s], 1e-12), "b-", lw=0.7)
    axes[0].set_ylabel("NIS")
    axes[0].grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[1].plot(t[s], truth[s].astype(float), "k-", lw=1.2, label="truth contact")
    axes[1].plot(t[s], 0.9 * a["est_contact"][s].astype(float), "r-", lw=1.0, label="estimator flag")
    axes[1].set_ylim(-0.1, 1.1)
    axes[1].legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_te_compare(result, path: Path) -> Path:
    plt = pyplot()
    loops = list(result.loops.values())
    ref = loops[0].arrays
    n = ref["te"].shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        s = decimate(ref["t"].size)
        ax.plot(ref["t"][s], ref["te"][s, i], "k-", lw=1.6, label=f"truth ({loops[0].name} loop)")
        for lp in loops:
            a = lp.arrays
            s = decimate(a["t"].size)
            ax.plot(a["t"][s], a["est_te"][s, i], lw=0.8, alpha=0.85, label=lp.name)
        ax.set_ylabel(f"T_e{i + 1} (N m)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0, 0].set_title(f"{result.scenario.name}: T_e estimates")
    axes[-1, 0].set_xlabel("t (s)")
    return save_figure(fig, path)


def plot_result(result, out_dir) -> list[Path]:
    """All figures of a :class:`~eaob_teleop.run.Result` into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if result.scenario.data.get("type") == "bilateral":
        return plot_bilateral(result, out)
    p = result.scenario.data["plant"]
    paths: list[Path] = []
    for name, lp in result.loops.items():
        if lp.samples < 2:
            continue
        label = f"{result.scenario.name}: {name}" + ("" if lp.stable else f" (stopped at {lp.t_end_s:.2f} s)")
        paths.append(plot_tracking(lp, label, out / f"{name}_tracking.png"))
        paths.append(plot_te(lp, label, out / f"{name}_te.png"))
        if lp.estimates_theta or lp.estimates_friction:
            paths.append(plot_params(lp, p["theta"], p["vv"], p["vc"], label, out / f"{name}_params.png"))
        if np.any(np.nan_to_num(lp.arrays["est_nis"]) > 0):
            paths.append(plot_nis(lp, label, out / f"{name}_nis.png"))
    if any(lp.samples >= 2 for lp in result.loops.values()):
        paths.append(plot_te_compare(result, out / "te_compare.png"))
    return paths


def window_loss_rate(t_s, sent, dropped, window_s: float) -> np.ndarray:
    """Loss rate over the trailing window ``(t - window_s, t]`` at each time of cumulative
    counts ``sent`` / ``dropped`` (non-decreasing, sampled at ``t_s``): the packets lost over the
    packets sent in the window; NaN where none was sent. Before a full window has passed it is
    the rate since the start."""
    t = np.asarray(t_s, dtype=float)
    s = np.asarray(sent, dtype=float)
    d = np.asarray(dropped, dtype=float)
    # the last sample at or before t - W (1e-9 W: 0.5 - 0.4 is 0.09999999999999998)
    j = np.searchsorted(t, t - window_s * (1.0 - 1e-9), side="right") - 1
    s0 = np.where(j >= 0, s[np.maximum(j, 0)], 0.0)
    d0 = np.where(j >= 0, d[np.maximum(j, 0)], 0.0)
    ds = s - s0
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ds > 0, (d - d0) / ds, np.nan)


def plot_loss(series: dict, name: str, path: Path, window_s: float | None = None) -> Path:
    """``loss.png``: per direction (``forward`` master -> slave, ``backward``) the cumulative
    packets lost against time (the legend gives lost / sent at the end, the run's
    ``loss_rate``), and the loss rate in a sliding window (default: a tenth of the span, at
    least 0.1 s) with the whole run's rate dashed.

    Args:
        series: ``{direction: {"t_s": (T,), "sent": (T,), "dropped": (T,)}}``, cumulative counts.
        name: the title's run name.
        path: the PNG to write.
        window_s: the sliding window (s).
    """
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    span = max((float(v["t_s"][-1] - v["t_s"][0]) for v in series.values() if len(v["t_s"])),
               default=0.0)
    w = window_s if window_s is not None else max(0.1, span / 10.0)
    for i, (direction, v) in enumerate(series.items()):
        t, sent, dropped = (np.asarray(v[k]) for k in ("t_s", "sent", "dropped"))
        if t.size == 0:
            continue
        total = int(sent[-1])
        rate = float(dropped[-1]) / total if total else 0.0
        sl = decimate(t.size)
        color = f"C{i}"
        axes[0].step(t[sl], dropped[sl], where="post", color=color,
                     label=f"{direction}: {int(dropped[-1])} of {total} lost ({rate:.3%})")
        axes[1].plot(t[sl], window_loss_rate(t, sent, dropped, w)[sl], color=color, lw=0.9,
                     label=f"{direction}, {w:g} s window")
        axes[1].axhline(rate, color=color, ls="--", lw=0.8)
    axes[0].set_ylabel("packets lost (cumulative)")
    axes[1].set_ylabel("loss rate")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[0].set_title(f"{name}: packet loss per direction (dashed: the whole run's rate)")
    return save_figure(fig, path)


def plot_bilateral(result, out_dir) -> list[Path]:
    """Figures of a bilateral run: master vs slave position (task space and joints), T_h vs T_e
    with their estimates, the channel's delays (age of the packet each side used), its losses
    (``loss.png``, from ``result.loss_series`` when it has one), parameter convergence per side."""
    plt = pyplot()
    out = Path(out_dir)
    lm, ls = result.loops["master"], result.loops["slave"]
    a_m, a_s = lm.arrays, ls.arrays
    t = a_m["t"]
    paths: list[Path] = []
    if t.shape[0] < 2:
        return paths
    sl = decimate(t.shape[0])
    name = result.scenario.name + ("" if result.stable else f" (stopped at {result.t_end_s:.2f} s)")
    contact = np.asarray(a_s["contact"], dtype=bool).any(axis=1)
    n = a_m["q"].shape[1]
    # positions
    m = a_m["x"].shape[1]
    fig, axes = plt.subplots(m + n, 1, figsize=(9, 2.0 * (m + n)), sharex=True, squeeze=False)
    for i in range(m):
        ax = axes[i, 0]
        ax.plot(t[sl], a_m["x"][sl, i], label="master (true)")
        ax.plot(t[sl], a_s["x"][sl, i], label="slave (true)")
        ax.set_ylabel(f"x{i + 1} (m)")
        shade_contact(ax, t, contact)
    for j in range(n):
        ax = axes[m + j, 0]
        ax.plot(t[sl], a_m["q"][sl, j], label="q_m")
        ax.plot(t[sl], a_s["q"][sl, j], label="q_s")
        ax.plot(t[sl], a_s["q_d"][sl, j], "--", lw=0.8, label="q_m as received by the slave")
        ax.set_ylabel(f"q{j + 1} (rad)")
        shade_contact(ax, t, contact)
    axes[0, 0].legend(loc="best", fontsize=7)
    axes[m, 0].legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{name}: master vs slave position")
    paths.append(save_figure(fig, out / "position.png"))
    # forces
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.4 * n), sharex=True, squeeze=False)
    for j in range(n):
        ax = axes[j, 0]
        ax.plot(t[sl], a_m["th"][sl, j], label="T_h (true)")
        ax.plot(t[sl], -a_m["est_te"][sl, j], "--", lw=0.8, label=f"T_h_hat ({lm.name})")
        ax.plot(t[sl], a_s["te_env"][sl, j], label="T_e (true)")
        ax.plot(t[sl], a_s["est_te"][sl, j], "--", lw=0.8, label=f"T_e_hat ({ls.name})")
        ax.set_ylabel(f"joint {j + 1} (N m)")
        shade_contact(ax, t, contact)
    axes[0, 0].legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{name}: T_h vs T_e and estimates")
    paths.append(save_figure(fig, out / "forces.png"))
    # delays
    fig, ax = plt.subplots(1, 1, figsize=(9, 3))
    ax.plot(t[sl], a_s["remote_age"][sl], lw=0.8, label="forward (master -> slave): age at the slave")
    ax.plot(t[sl], a_m["remote_age"][sl], lw=0.8, label="backward (slave -> master): age at the master")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("delay (s)")
    ax.legend(loc="best", fontsize=7)
    ax.set_title(f"{name}: channel delays")
    paths.append(save_figure(fig, out / "delays.png"))
    # losses
    series = getattr(result, "loss_series", None)
    if series:
        paths.append(plot_loss(series, name, out / "loss.png"))
    # parameters
    p = result.scenario.data["plant"]
    for side, lp in (("master", lm), ("slave", ls)):
        if lp.estimates_theta or lp.estimates_friction:
            paths.append(plot_params(lp, p[side]["theta"], p[side]["vv"], p[side]["vc"],
                                     f"{name}: {lp.name}", out / f"{side}_params.png"))
    return paths
