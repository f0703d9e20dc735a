"""Test helpers for the baseline observers (Nicosia, RTOB, NDO, momentum, KFSO).

A small closed loop of our own: the true plant (3.9) integrated by RK4 at dt with the control
torque held over each interval (the causal order of the runner), a known external torque
T_e(t) = te0 + te_step * [t >= t_step] held per interval, a computed-torque PD controller on the
*true* state tracking a sinusoid (so the plant trajectory is the same with or without encoder
noise and only the observer sees the noise), and encoder noise N(0, noise_std^2) on y.

Not collected by pytest (no ``test_`` prefix); the test modules import it from their directory.
"""

from __future__ import annotations

import numpy as np

from eaob_teleop.models.base import friction_torque
from eaob_teleop.models.planar_2dof import Planar2Dof
from eaob_teleop.models.rotary_1dof import SIM_4_4_3, Rotary1Dof

#: plants: (model, vv, vc, te0, te_step); the rotary joint is the 4.4.3 plant (M = 1 kg m^2)
PLANTS = {
    "rotary_1dof": lambda: (
        Rotary1Dof(theta=np.array(SIM_4_4_3["theta"])),
        np.array(SIM_4_4_3["vv"]),
        np.array(SIM_4_4_3["vc"]),
        np.array([0.5]),
        np.array([0.5]),
    ),
    "planar_2dof": lambda: (
        Planar2Dof(),
        np.array([0.065, 0.065]),
        np.array([0.013, 0.013]),
        np.array([0.5, -0.3]),
        np.array([0.5, 0.6]),
    ),
}

T_STEP = 1.0


def run(
    plant: str,
    make_estimator,
    *,
    duration: float = 3.0,
    dt: float = 1e-3,
    noise_std: float = 0.0,
    seed: int = 0,
) -> dict:
    """Closed loop; ``make_estimator(model, vv, vc)`` builds the observer (given the true values).

    Returns a dict with t (N,), te_true, te_hat, qd_true, qd_hat, q_true, y, tau_applied (N, n)
    (``y`` and ``tau_applied`` are exactly what the estimator was given), estimates (list).
    """
    model, vv, vc, te0, te_step = PLANTS[plant]()
    est = make_estimator(model, vv, vc)
    rng = np.random.default_rng(seed)
    n = model.n
    th = model.theta_nominal
    amp = 0.5 * np.array([1.0, 0.7][:n])
    kp, kd = 25.0, 10.0
    N = int(round(duration / dt)) + 1
    q = np.zeros(n)
    qd = np.zeros(n)

    def te_at(t):
        return te0 + (te_step if t >= T_STEP - 1e-12 else 0.0)

    def f(q_, qd_, tc, te):
        tau = tc - te - friction_torque(qd_, vv, vc)
        return qd_, model.forward_dynamics(q_, qd_, tau, th)

    keys = ("te_true", "te_hat", "qd_true", "qd_hat", "q_true", "y", "tau_applied")
    out = {k: np.zeros((N, n)) for k in keys}
    out["t"] = np.arange(N) * dt
    out["estimates"] = []
    tc_prev = np.zeros(n)
    for k in range(N):
        t = k * dt
        y = q + (rng.normal(0.0, noise_std, n) if noise_std > 0 else 0.0)
        e = est.step(y, tc_prev, dt)
        out["y"][k] = y
        out["tau_applied"][k] = tc_prev
        out["estimates"].append(e)
        out["te_hat"][k] = e.te
        out["qd_hat"][k] = e.qd
        te = te_at(t)
        out["te_true"][k] = te
        out["qd_true"][k] = qd
        out["q_true"][k] = q
        # computed torque on the true state, tracking amp * sin(t)
        qr, qdr, qddr = amp * np.sin(t), amp * np.cos(t), -amp * np.sin(t)
        a = qddr + kd * (qdr - qd) + kp * (qr - q)
        tc = (
            model.inertia(q, th) @ a
            + model.coriolis(q, qd, th) @ qd
            + model.gravity(q, th)
        )
        # RK4 over [t, t + dt] with tc and te held
        k1q, k1v = f(q, qd, tc, te)
        k2q, k2v = f(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tc, te)
        k3q, k3v = f(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tc, te)
        k4q, k4v = f(q + dt * k3q, qd + dt * k3v, tc, te)
        q = q + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        tc_prev = tc
    return out


def settling_time(out: dict, tol: float) -> float:
    """Time after the step at T_STEP until |te_hat - te_true| <= tol on every joint for good."""
    t = out["t"]
    err = np.abs(out["te_hat"] - out["te_true"]).max(axis=1)
    after = t >= T_STEP
    bad = np.nonzero(after & (err > tol))[0]
    if bad.size == 0:
        return 0.0
    if bad[-1] == len(t) - 1:
        return np.inf
    return float(t[bad[-1] + 1] - T_STEP)


def check_converges(plant: str, make, settle_tol: float, settle_bound: float, final_bound,
                    min_first: float) -> None:
    """The shared convergence claim of every baseline: settles to ``settle_tol`` within
    ``settle_bound`` s, stays within ``final_bound`` over the last 0.5 s, and its late mean equals
    the true T_e with the sign of (3.9) (a positive load is estimated positive, > ``min_first``)."""
    out = run(plant, make)
    assert settling_time(out, settle_tol) < settle_bound
    np.testing.assert_array_less(final_error(out), final_bound)
    last = out["te_hat"][-500:].mean(axis=0)
    np.testing.assert_allclose(last, out["te_true"][-1], atol=final_bound[0])
    assert last[0] > min_first


def final_error(out: dict, window: float = 0.5) -> np.ndarray:
    """max |te_hat - te_true| per joint over the last ``window`` seconds."""
    sel = out["t"] >= out["t"][-1] - window
    return np.abs(out["te_hat"][sel] - out["te_true"][sel]).max(axis=0)


def rmse(out: dict, t0: float = 0.5) -> np.ndarray:
    """RMS of te_hat - te_true per joint from t0 on."""
    sel = out["t"] >= t0
    return np.sqrt(np.mean((out["te_hat"][sel] - out["te_true"][sel]) ** 2, axis=0))


def check_estimate_shapes(est, n: int, n_theta: int, p_len: int, has_innovation: bool) -> None:
    """Field shapes of every Estimate over a short run (asserts)."""
    y = np.zeros(n)
    for k in range(5):
        e = est.step(y + 1e-3 * k, np.full(n, 0.1), 1e-3)
        for name in ("q", "qd", "qdd", "te", "tf", "vv", "vc", "innovation"):
            v = getattr(e, name)
            assert isinstance(v, np.ndarray) and v.shape == (n,), (name, np.shape(v))
            assert np.all(np.isfinite(v)), name
        assert e.theta.shape == (n_theta,)
        assert e.te_derivs.shape == (0, n)
        assert e.p_diag.shape == (p_len,)
        assert isinstance(e.nis, float) and isinstance(e.healthy, bool)
        assert e.healthy and e.contact is False
        if not has_innovation:
            assert np.all(e.innovation == 0.0)


def check_reset(make, model) -> None:
    """Two runs separated by reset() give identical outputs (asserts)."""
    rng = np.random.default_rng(7)
    n = model.n
    ys = np.cumsum(rng.normal(0, 1e-3, (200, n)), axis=0)
    taus = rng.normal(0, 0.5, (200, n))
    est = make(model)

    def trace():
        rows = []
        for y, tau in zip(ys, taus):
            e = est.step(y, tau, 1e-3)
            rows.append(np.concatenate([e.q, e.qd, e.qdd, e.te, e.tf, e.innovation, e.p_diag]))
        return np.array(rows)

    a = trace()
    est.reset()
    b = trace()
    np.testing.assert_array_equal(a, b)
    assert np.any(a[-1] != a[0])  # it did move
