"""Metrics of a run: pure functions on arrays, reused by the scenario runner, replay and report.

metrics.json (DESIGN, "metrics.json"; the keys checks read, more are added freely)::

    {"scenario": str, "duration_s": float, "dt": float,
     "estimators": {NAME: {"side": "arm", "force_rmse": [per joint], "theta_error_final": [..] | null,
                           "friction_error_final": [vv..., vc...] | null, "te_rmse_contact": [..], ...}},
     "tracking": {"position_rms_free": [per joint], "torque_rms_contact": [per joint]},
     "intervals": {"contact": [[t0, t1], ...]},
     "stable": bool}

Definitions (single arm; every error is estimate minus simulator truth):

- ``force_rmse``: RMS of T_e_hat - T_e over the whole run, per joint (N m).
- ``te_rmse_contact`` / ``te_rmse_free``: the same over the samples where that joint is / the arm
  is not in (truth) contact; ``null`` for a joint that never is.
- ``theta_error_final``: (theta_hat - theta)/|theta| at the last sample, per parameter (absolute
  where |theta| < 1e-12); ``null`` for an estimator that does not estimate theta.
  ``friction_error_final``: the same for [vv..., vc...].
- ``tracking`` (5.15) for a single arm: ``position_rms_free`` = RMS of q_d - q (truth) per joint
  over free motion (no joint in contact); ``torque_rms_contact`` = RMS of T_c - T_e per joint
  over that joint's contact samples (the command plays the part of T_h of (5.15)).
- ``intervals.contact``: closed [t_first, t_last] sample times of truth contact (any joint),
  adjacent samples merged, and runs separated by at most ``merge_gap_s`` merged too.
  In a scenario with several closed loops every loop has its own truth: each estimator entry has
  its loop's ``contact_intervals``; the top-level ``tracking`` and ``intervals`` are those of the
  primary loop (the file's first estimator, named by the top-level ``primary``).

Non-finite numbers are written as ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = [
    "rmse",
    "finite_list",
    "masked_rmse",
    "contact_intervals",
    "merge_intervals",
    "relative_error",
    "estimator_metrics",
    "json_safe",
    "delayed_torque_readings",
    "pd_contact_error_terms",
    "four_channel_contact_error_terms",
]


def rmse(err: np.ndarray) -> np.ndarray:
    """Root mean square over rows (time), per column: (T, n) -> (n,); (T,) -> scalar array."""
    err = np.asarray(err, dtype=float)
    if err.shape[0] == 0:
        return np.full(err.shape[1:], np.nan)
    return np.sqrt(np.mean(err * err, axis=0))


def masked_rmse(err: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """RMS per column over the rows where ``mask`` holds; NaN for a column with no such row.

    Args:
        err: (T, n) errors.
        mask: (T,) for all columns, or (T, n) per column.
    """
    err = np.asarray(err, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim == 1:
        mask = np.repeat(mask[:, None], err.shape[1], axis=1)
    count = mask.sum(axis=0)
    sq = np.where(mask, err * err, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.sqrt(sq / count)
    return np.where(count > 0, out, np.nan)


def contact_intervals(t: np.ndarray, mask: np.ndarray, merge_gap_s: float = 0.0) -> list[list[float]]:
    """Intervals [t_first, t_last] where ``mask`` holds (any column of a 2-D mask).

    Adjacent samples form one interval; two intervals separated by free samples lasting at most
    ``merge_gap_s`` (i.e. t0_next - t1_prev <= merge_gap_s + one sample period) are merged, so
    0 merges only adjacent samples.
    """
    t = np.asarray(t, dtype=float)
    m = np.asarray(mask, dtype=bool)
    if m.ndim == 2:
        m = m.any(axis=1)
    if m.size == 0 or not m.any():
        return []
    d = np.diff(m.astype(np.int8))
    starts = list(np.flatnonzero(d == 1) + 1)
    stops = list(np.flatnonzero(d == -1))
    if m[0]:
        starts.insert(0, 0)
    if m[-1]:
        stops.append(m.size - 1)
    raw = [[float(t[a]), float(t[b])] for a, b in zip(starts, stops)]
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return merge_intervals(raw, merge_gap_s + step * (1.0 + 1e-6))


def merge_intervals(intervals: Sequence[Sequence[float]], gap: float = 0.0) -> list[list[float]]:
    """Sort and merge intervals that overlap or are separated by at most ``gap``."""
    items = sorted([float(a), float(b)] for a, b in intervals)
    out: list[list[float]] = []
    for a, b in items:
        if out and a - out[-1][1] <= gap:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def relative_error(estimate, truth, tiny: float = 1e-12) -> np.ndarray:
    """(estimate - truth) / |truth| elementwise; the absolute error where |truth| < ``tiny``."""
    est = np.asarray(estimate, dtype=float)
    tru = np.asarray(truth, dtype=float)
    denom = np.where(np.abs(tru) < tiny, 1.0, np.abs(tru))
    return (est - tru) / denom


def finite_list(x) -> list | None:
    if x is None:
        return None
    return [None if not math.isfinite(v) else float(v) for v in np.asarray(x, dtype=float).ravel()]


def estimator_metrics(
    rec: Mapping[str, np.ndarray],
    *,
    theta_true=None,
    vv_true=None,
    vc_true=None,
    estimates_theta: bool = False,
    estimates_friction: bool = False,
    merge_gap_s: float = 0.0,
    side: str = "arm",
) -> dict:
    """Metrics of one closed loop from its recorded arrays.

    Args:
        rec: arrays over the recorded samples (T rows): ``t`` (T,), ``q_d``, ``q``, ``te``,
            ``tau`` (T, n), ``contact`` (T, n) bool (truth), ``est_q``, ``est_qd``, ``est_te``
            (T, n), ``est_theta`` (T, n_theta), ``est_vv``, ``est_vc`` (T, n); optional
            ``qd``, ``est_nis`` (T,), ``est_contact`` (T,) bool.
        theta_true, vv_true, vc_true: the plant's parameters (for the final errors).
        estimates_theta, estimates_friction: whether the estimator estimates them (else the
            errors are ``null``).
        merge_gap_s: gap below which contact intervals are merged.
        side: "arm" for a single-arm run ("master"/"slave" in bilateral runs).

    Returns:
        A JSON-ready dict (lists, floats, None).
    """
    t = np.asarray(rec["t"], dtype=float)
    T = t.shape[0]
    contact = np.asarray(rec["contact"], dtype=bool)
    if contact.ndim == 1:
        contact = contact[:, None]
    free = ~contact.any(axis=1)
    te_err = np.asarray(rec["est_te"]) - np.asarray(rec["te"])
    out: dict = {"side": side, "samples": int(T)}
    out["force_rmse"] = finite_list(rmse(te_err))
    out["te_rmse_contact"] = finite_list(masked_rmse(te_err, contact))
    out["te_rmse_free"] = finite_list(masked_rmse(te_err, free))
    out["te_max_abs_error"] = finite_list(np.max(np.abs(te_err), axis=0)) if T else None
    out["position_rmse_estimate"] = finite_list(rmse(np.asarray(rec["est_q"]) - np.asarray(rec["q"])))
    if "qd" in rec and "est_qd" in rec:
        out["velocity_rmse_estimate"] = finite_list(rmse(np.asarray(rec["est_qd"]) - np.asarray(rec["qd"])))
    if estimates_theta and theta_true is not None and T:
        out["theta_error_final"] = finite_list(relative_error(np.asarray(rec["est_theta"])[-1], theta_true))
    else:
        out["theta_error_final"] = None
    if estimates_friction and vv_true is not None and vc_true is not None and T:
        final = np.concatenate([np.asarray(rec["est_vv"])[-1], np.asarray(rec["est_vc"])[-1]])
        out["friction_error_final"] = finite_list(relative_error(final, np.concatenate([vv_true, vc_true])))
    else:
        out["friction_error_final"] = None
    if T:
        out["theta_final"] = finite_list(np.asarray(rec["est_theta"])[-1])
        out["vv_final"] = finite_list(np.asarray(rec["est_vv"])[-1])
        out["vc_final"] = finite_list(np.asarray(rec["est_vc"])[-1])
    out["tracking"] = {
        "position_rms_free": finite_list(masked_rmse(np.asarray(rec["q_d"]) - np.asarray(rec["q"]), free)),
        "torque_rms_contact": finite_list(masked_rmse(np.asarray(rec["tau"]) - np.asarray(rec["te"]), contact)),
    }
    out["contact_intervals"] = contact_intervals(t, contact, merge_gap_s)
    if "est_nis" in rec and T:
        nis = np.asarray(rec["est_nis"], dtype=float)
        out["nis_mean"] = float(np.mean(nis[1:])) if T > 1 else 0.0
    if "est_contact" in rec and T:
        flag = np.asarray(rec["est_contact"], dtype=bool)
        truth = contact.any(axis=1)
        out["contact_flag"] = {
            "agreement": float(np.mean(flag == truth)),
            "true_positive_rate": float(np.mean(flag[truth])) if truth.any() else None,
            "false_positive_rate": float(np.mean(flag[~truth])) if (~truth).any() else None,
        }
    return out


def _rows_at(a: np.ndarray, seq: np.ndarray) -> np.ndarray:
    """``a[seq[k]]`` per row k (NaN rows where seq < 0, i.e. no packet yet)."""
    a = np.asarray(a, dtype=float)
    seq = np.asarray(seq)
    out = np.full(a.shape, np.nan)
    ok = seq >= 0
    out[ok] = a[seq[ok]]
    return out


def delayed_torque_readings(th, te, th_hat, te_hat, contact, seq) -> dict:
    """Other readings of (5.15b) over contact for a bilateral run (extra ``tracking`` keys).

    Args:
        th, te: (T, n) truth T_h (master) and T_e (slave), same time base.
        th_hat, te_hat: (T, n) the master's T_h_hat and the slave's T_e_hat.
        contact: (T,) or (T, n) the slave's truth contact (rows in contact).
        seq: (T,) the send sample index of the slave packet the master holds at each row (the
            master's ``remote_seq``; < 0 before the first packet).

    Returns:
        ``torque_rms_contact_delayed``: RMS of T_h(t) - T_e(t - t2) (truth; T_e when the packet
        the master holds was sent), ``torque_rms_contact_displayed``: RMS of T_h_hat(t) -
        T_e_hat(t - t2) (what the master side has to compare), both over the contact rows that
        have a packet; ``torque_ms_contact``: the mean square (no root) of T_h - T_e, the reading
        of Tables 5.6 / 5.8's "Index (MSE)" header (the printed (5.15) has the root).
    """
    th, te = np.asarray(th, dtype=float), np.asarray(te, dtype=float)
    c = np.asarray(contact, dtype=bool)
    c = c.any(axis=1) if c.ndim == 2 else c
    seq = np.asarray(seq)
    ok = c & (seq >= 0)
    err = th - te
    ms = np.mean(err[c] ** 2, axis=0) if c.any() else np.full(err.shape[1:], np.nan)
    return {
        "torque_rms_contact_delayed": finite_list(masked_rmse(np.nan_to_num(th - _rows_at(te, seq)), ok)),
        "torque_rms_contact_displayed": finite_list(masked_rmse(
            np.nan_to_num(np.asarray(th_hat, dtype=float) - _rows_at(te_hat, seq)), ok)),
        "torque_ms_contact": finite_list(ms),
    }


def pd_contact_error_terms(err, contact, *, K_m, K_s, P_m, P_s, qd_m, qd_s, q_m, q_s,
                           q_s_recv, q_m_recv) -> dict:
    """Split T_h - T_e over contact for a P+d law ``T = -K qd_hat - P (q_hat - q_remote) + ...``.

    Exactly, ``T_h - T_e = [M qdd + V qd + g + T_f](master + slave, truth) - T_m - T_s`` and
    ``-T_m - T_s = K_m qd_m + K_s qd_s + P_m (q_m - q_s(t - t2)) + P_s (q_s - q_m(t - t1))
    - (compensation terms)``, all estimates. Returned (RMS over the contact rows with packets):
    ``damping`` = K_m qd_m + K_s qd_s, ``coupling`` = the two P terms (zero in a static contact
    with P_m = P_s and constant positions; the delay and the slave's lag make it), ``rest`` =
    err - damping - coupling (inertia, the gravity / friction compensation errors, the law's
    other terms), and ``total`` (err itself).

    Args:
        err: (T, n) T_h - T_e (truth); contact (T,) bool.
        K_m, K_s, P_m, P_s: (n, n) gains. qd_m, qd_s, q_m, q_s: (T, n) estimates used by the
            laws; q_s_recv / q_m_recv: (T, n) the remote positions the master / slave used (NaN
            before the first packet).
    """
    c = np.asarray(contact, dtype=bool)
    c = c.any(axis=1) if c.ndim == 2 else c
    q_s_recv, q_m_recv = np.asarray(q_s_recv, dtype=float), np.asarray(q_m_recv, dtype=float)
    ok = c & np.isfinite(q_s_recv).all(axis=1) & np.isfinite(q_m_recv).all(axis=1)
    damp = np.asarray(qd_m) @ np.asarray(K_m).T + np.asarray(qd_s) @ np.asarray(K_s).T
    coup = (np.nan_to_num(np.asarray(q_m) - q_s_recv) @ np.asarray(P_m).T
            + np.nan_to_num(np.asarray(q_s) - q_m_recv) @ np.asarray(P_s).T)
    err = np.asarray(err, dtype=float)
    return {"total": finite_list(masked_rmse(err, ok)), "damping": finite_list(masked_rmse(damp, ok)),
            "coupling": finite_list(masked_rmse(coup, ok)),
            "rest": finite_list(masked_rmse(err - damp - coup, ok))}


def four_channel_contact_error_terms(err, contact, terms: Mapping[str, np.ndarray], intervals,
                                     t) -> dict:
    """Split T_h - T_e over contact for the four-channel law (4.23) without delay.

    The plants give ``T_h - T_e = sum_sides [M qdd + V qd + g + T_f](truth) - T_c,m - T_c,s``
    exactly, and (4.23)'s torque ``T_c = G a + h_hat + T_f_hat + te_hat`` (``G`` = M_hat at
    acceleration level, I at torque level) splits it into the ``terms`` (each (T, n), summed over
    both sides by the caller, see :func:`eaob_teleop.run.bilateral.four_channel_terms`):
    ``inertia`` = sum M qdd (truth), ``force`` = sum G K_f (te_hat + te_hat_remote) - sum te_hat
    (zero when 2 K_f G = I), ``anchoring`` = sum G D qd_hat, ``coupling`` = the C_p terms (zero
    when both sides see each other's current estimate), ``compensation`` = sum (V qd + g + T_f)
    (truth) - sum (h_hat + T_f_hat). ``rest`` = err minus all of them (round-off unless the law
    saturated).

    Returned: the RMS of each over the contact rows, ``total`` (err), and ``inertia_floor``: per
    contact interval the |mean| of the inertia term, a lower bound on its RMS there
    (Cauchy-Schwarz), i.e. on RMS(T_h - T_e) whenever the other terms vanish (exact estimates,
    D = 0); for a constant M it is ``M |delta(qd_m + qd_s)| / T_contact``.

    Args:
        err: (T, n) T_h - T_e (truth); contact (T,) or (T, n) bool.
        terms: name -> (T, n) array.
        intervals: [[t0, t1], ...] contact intervals; t: (T,) sample times.
    """
    c = np.asarray(contact, dtype=bool)
    c = c.any(axis=1) if c.ndim == 2 else c
    err = np.asarray(err, dtype=float)
    out = {"total": finite_list(masked_rmse(err, c))}
    rest = err.copy()
    for name, arr in terms.items():
        arr = np.asarray(arr, dtype=float)
        out[name] = finite_list(masked_rmse(arr, c))
        rest = rest - arr
    out["rest"] = finite_list(masked_rmse(rest, c))
    t = np.asarray(t, dtype=float)
    inertia = np.asarray(terms["inertia"], dtype=float)
    floor = []
    for t0, t1 in intervals:
        rows = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
        floor.append(finite_list(np.abs(np.mean(inertia[rows], axis=0))) if rows.any() else None)
    out["inertia_floor"] = floor
    return out


def json_safe(obj):
    """Recursively replace non-finite floats by None and numpy types by Python ones."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj
