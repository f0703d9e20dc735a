"""A small self-contained bilateral closed loop for the control-law tests.

Two true plants (:class:`~eaob_teleop.sim.plant.Plant`, RK4 with the torque held over each
period), the operator as the master's environment (its T_ext = -T_h) and an environment on the
slave, a constant delay in both directions (a packet sent at step k is the latest one from step
k + D on, D = round(delay / dt)), and no observers: each law gets its own plant's true state as
the "estimate" (te = the plant's true T_ext, tf its true friction). The laws see the other side
only through the delayed :class:`~eaob_teleop.control.RemoteSample`.
"""

from __future__ import annotations

import math

import numpy as np

from eaob_teleop.control import RemoteSample
from eaob_teleop.estimation.base import Estimate
from eaob_teleop.sim.plant import Plant


def true_estimate(plant: Plant, theta, vv, vc, qd_lagged=None) -> Estimate:
    n = plant.n
    qd = plant.qd if qd_lagged is None else qd_lagged
    return Estimate(q=plant.q.copy(), qd=np.array(qd, dtype=float), qdd=plant.qdd.copy(),
                    te=plant.te, tf=plant.tf, theta=np.asarray(theta, dtype=float),
                    vv=np.asarray(vv, dtype=float), vc=np.asarray(vc, dtype=float),
                    te_derivs=np.zeros((0, n)))


def run_bilateral(model, law_m, law_s, operator, environment, *, vv, vc, delay: float,
                  duration: float, dt: float = 1e-3, theta=None, qd_lag: int = 0,
                  q0_m=None, q0_s=None, observers=None, stop_abs: float = 1e3) -> dict:
    """Run the loop; returns arrays t, qm, qs, th (true T_h), te (true T_e), tau_m, tau_s and
    te_hat_m, te_hat_s (the estimates the laws got).

    ``qd_lag`` > 0 gives each law a velocity that many samples old (an observer's lag).
    ``observers=(obs_m, obs_s)``: estimators fed with the exact encoder positions and the torque
    applied over the last period (the DESIGN causal order) instead of the true states.
    """
    theta = model.theta_nominal if theta is None else np.asarray(theta, dtype=float)
    # the laws' engagement ramp (BilateralLaw.torque, tested in test_engagement.py) is a safety
    # layer above the equations these closed loops check: the thesis' loops start coupled, so
    # here the coupling engages at once, whatever the first packet's torque step
    for law in (law_m, law_s):
        law.engage_max_step = math.inf
    n = model.n
    z = np.zeros(n)
    pm = Plant(model, theta, vv, vc, z if q0_m is None else q0_m, substeps=1, environment=operator)
    ps = Plant(model, theta, vv, vc, z if q0_s is None else q0_s, substeps=1,
               environment=environment)
    D = int(round(delay / dt))
    sent_m: list[RemoteSample] = []
    sent_s: list[RemoteSample] = []
    hist_m = [np.zeros(n)] * (qd_lag + 1)
    hist_s = [np.zeros(n)] * (qd_lag + 1)
    N = int(round(duration / dt))
    rec = {k: [] for k in ("t", "qm", "qs", "th", "te", "tau_m", "tau_s", "te_hat_m", "te_hat_s")}
    tau_m = np.zeros(n)
    tau_s = np.zeros(n)
    for k in range(N):
        t = k * dt
        if observers is None:
            em = true_estimate(pm, theta, vv, vc, hist_m[0] if qd_lag else None)
            es = true_estimate(ps, theta, vv, vc, hist_s[0] if qd_lag else None)
        else:
            em = observers[0].step(pm.q.copy(), tau_m, dt)
            es = observers[1].step(ps.q.copy(), tau_s, dt)
        sent_m.append(RemoteSample(em.q, em.qd, em.qdd, em.te))
        sent_s.append(RemoteSample(es.q, es.qd, es.qdd, es.te))
        rm = None
        rs = None
        if k >= D:
            p = sent_s[k - D]
            rm = RemoteSample(p.q, p.qd, p.qdd, p.torque, D * dt)   # what the master receives
            p = sent_m[k - D]
            rs = RemoteSample(p.q, p.qd, p.qdd, p.torque, D * dt)   # what the slave receives
        tau_m = law_m.torque(em, rm, t)
        tau_s = law_s.torque(es, rs, t)
        rec["t"].append(t)
        rec["qm"].append(pm.q.copy())
        rec["qs"].append(ps.q.copy())
        rec["th"].append(-pm.te)
        rec["te"].append(ps.te)
        rec["te_hat_m"].append(em.te)
        rec["te_hat_s"].append(es.te)
        rec["tau_m"].append(tau_m)
        rec["tau_s"].append(tau_s)
        pm.step(tau_m, dt)
        ps.step(tau_s, dt)
        hist_m = hist_m[1:] + [pm.qd.copy()]
        hist_s = hist_s[1:] + [ps.qd.copy()]
        if not (np.all(np.isfinite(pm.q)) and np.all(np.isfinite(ps.q))) or \
                max(np.abs(pm.q).max(), np.abs(ps.q).max()) > stop_abs:
            break
    return {k: np.array(v) for k, v in rec.items()}


def make_estimate(model, q, qd, qdd=None, te=None, tf=None, theta=None) -> Estimate:
    """An Estimate at a chosen state (zeros where not given; theta the model's nominal)."""
    n = model.n
    z = np.zeros(n)
    arr = lambda v: z.copy() if v is None else np.asarray(v, dtype=float)  # noqa: E731
    return Estimate(q=arr(q), qd=arr(qd), qdd=arr(qdd), te=arr(te), tf=arr(tf),
                    theta=model.theta_nominal.copy() if theta is None else np.asarray(theta, float),
                    vv=z.copy(), vc=z.copy(), te_derivs=np.zeros((0, n)))
