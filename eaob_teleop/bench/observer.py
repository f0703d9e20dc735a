"""``eaob-bench observer``: median microseconds per step of IEAOB-1 on phantom_omni_3dof (25
states), standard and UD forms, against filterpy's ExtendedKalmanFilter driven by the same model
functions (the same ``IEAOB.jacobian`` / ``f`` / ``transition`` for Phi and Gamma) on the same
data; a step includes evaluating the model and its Jacobian for all three. ``kernel`` says which
path ran (estimation.ud.KERNEL). Medians of per-step wall times in one process, the three
interleaved, so the ratios compare like with like on the same machine and load.

Why: the observer runs once per control period; its step time bounds the rate.
"""

from __future__ import annotations

import time

import numpy as np

from .. import native
from ..estimation import ud
from ..models import make_model

__all__ = ["bench_observer", "observer_data"]


def observer_data(steps: int, seed: int = 0, noise_std: float = 1e-2) -> tuple[np.ndarray, np.ndarray]:
    """Encoder samples and applied torques of the simulated Phantom (thesis 5.3 setting).

    The true phantom_omni_3dof (converged parameters, 5.3) tracks 0.5 sin t on all joints
    under PD control with gravity compensation, integrated by RK4 at 1 kHz; the encoder adds
    Gaussian noise. So the observer sees physically consistent data, as in the scenario.
    """
    model = make_model("phantom_omni_3dof")
    theta = model.theta_nominal
    rng = np.random.default_rng(seed)
    dt = 1e-3
    q = np.zeros(3)
    qd = np.zeros(3)
    ys = np.empty((steps, 3))
    taus = np.empty((steps, 3))
    Kp, Kd = np.array([1.6, 6.4, 6.4]) * 0.05, np.array([0.08, 0.16, 0.16]) * 0.05

    def acc(q_, qd_, tau_):
        return model.forward_dynamics(q_, qd_, tau_, theta)

    for k in range(steps):
        t = k * dt
        ys[k] = q + rng.normal(0.0, noise_std, 3)
        qref, qdref = 0.5 * np.sin(t) * np.ones(3), 0.5 * np.cos(t) * np.ones(3)
        tau = Kp * (qref - q) + Kd * (qdref - qd) + model.gravity(q, theta)
        taus[k] = tau
        k1q, k1v = qd, acc(q, qd, tau)
        k2q, k2v = qd + 0.5 * dt * k1v, acc(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tau)
        k3q, k3v = qd + 0.5 * dt * k2v, acc(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tau)
        k4q, k4v = qd + dt * k3v, acc(q + dt * k3q, qd + dt * k3v, tau)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    # causal order: y_k pairs with the torque applied over [k-1, k]
    tau_prev = np.vstack([np.zeros((1, 3)), taus[:-1]])
    return ys, tau_prev


def _thesis_5_3_ieaob(form: str, kernel: str | None = None):
    """IEAOB-1 of thesis_5_3 (its ``ieaob1`` entry: Table 5.1 x0, Q, R; P0 relative to the
    parameter magnitudes), built by the scenario builder, in the given form and without the
    contact-aware Q (the plain step of (3.25)-(3.27) is what is timed)."""
    from dataclasses import replace

    from ..scenario import assemble, load_scenario

    cfg = load_scenario("thesis_5_3")
    entry = next(e for e in cfg.spec.estimators if e.name == "ieaob1")
    params = {k: v for k, v in entry.params.items() if k != "contact"}
    return assemble.build_estimator(replace(entry, params={**params, "form": form}), cfg.build_model(),
                                    kernel)


class _FilterpyIEAOB:
    """filterpy's EKF with the IEAOB's model functions: same Phi, Gamma Q Gamma^T, H, R."""

    def __init__(self, template) -> None:
        from filterpy.kalman import ExtendedKalmanFilter

        self.t = template
        self.ekf = ExtendedKalmanFilter(dim_x=template.nx, dim_z=template.n)
        self.ekf.x = template.x0.copy()
        self.ekf.P = template.P0.copy()
        self.ekf.R = template.R.copy()
        self.H = np.zeros((template.n, template.nx))
        self.H[:, : template.n] = np.eye(template.n)
        self._x_pred = None
        self.ekf.predict_x = self._predict_x
        self._hj = lambda x: self.H
        self._hx = lambda x: self.H @ x

    def _predict_x(self, u=0):
        self.ekf.x = self._x_pred

    def step(self, y, tau, dt):
        t, ekf = self.t, self.ekf
        lin, Fqd = t.jacobian(ekf.x, tau)
        self._x_pred = ekf.x + t.f(ekf.x, lin.qdd) * dt
        Phi, Gamma = t.transition(Fqd, dt)
        ekf.F = Phi
        ekf.Q = Gamma @ t.Q @ Gamma.T
        ekf.predict()
        ekf.update(y, HJacobian=self._hj, Hx=self._hx)
        return ekf.x


def _time_steps(step, y, tau, dt: float) -> np.ndarray:
    out = np.empty(len(y))
    clock = time.perf_counter_ns
    for k in range(len(y)):
        t0 = clock()
        step(y[k], tau[k], dt)
        out[k] = clock() - t0
    return out * 1e-3


def bench_observer(steps: int = 4000, rounds: int = 3, seed: int = 0) -> dict:
    """Median microseconds per step for IEAOB-1 standard, UD, and filterpy (DESIGN keys)."""
    y, tau = observer_data(steps, seed)
    dt = 1e-3
    samples = {"ieaob1_us": [], "ud_ieaob1_us": [], "filterpy_us": []}
    for _ in range(rounds):  # interleave so drifts in machine load hit all three alike
        std = _thesis_5_3_ieaob("standard")
        udf = _thesis_5_3_ieaob("ud")
        fp = _FilterpyIEAOB(_thesis_5_3_ieaob("standard"))
        std.step(y[0], tau[0], dt)
        udf.step(y[0], tau[0], dt)
        fp.ekf.x[:3] = y[0]
        samples["ieaob1_us"].append(_time_steps(std.step, y[1:], tau[1:], dt))
        samples["ud_ieaob1_us"].append(_time_steps(udf.step, y[1:], tau[1:], dt))
        samples["filterpy_us"].append(_time_steps(fp.step, y[1:], tau[1:], dt))
    med = {k: float(np.median(np.concatenate(v))) for k, v in samples.items()}
    return {
        "model": "phantom_omni_3dof",
        "states": 25,
        **med,
        "speedup_vs_filterpy": med["filterpy_us"] / med["ieaob1_us"],
        "ud_over_standard": med["ud_ieaob1_us"] / med["ieaob1_us"],
        "kernel": ud.KERNEL,
        "native": native.status(),
        "steps": steps * rounds,
    }
