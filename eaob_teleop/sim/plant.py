"""The simulated arm: the true dynamics of thesis (3.9) integrated with fixed-step RK4.

    M(q, theta) qdd + C(q, qd, theta) qd + g(q, theta) + T_f = T_c - T_e            (3.9)
    T_f = vc sign(qd) + vv qd                                                       (3.10)

Contract: over one control period ``dt`` the control torque T_c is held (zero-order hold, as a
DAC does); the period is split into ``substeps`` RK4 steps and the environment torque T_e is
re-evaluated at every RK4 stage from the stage's (t, q, qd). Coulomb friction uses sign(qd) as
(3.10) writes it (sign(0) = 0), no stiction model. The plant holds the truth (q, qd, qdd, te,
tf) for metrics and recording; observers and controllers never read it. Why RK4 with T_e per
stage: a stiff wall is integrated with the state it actually sees, as the thesis simulated
("a fixed step 4th order Runge-Kutta algorithm with a sample period of Ts = 0.001 s", 3.7.2.5).

:meth:`Plant.reference_step` is the Python reference; with ``fast=True`` a plant the compiled
backend (:mod:`eaob_teleop.sim.plant_native`) accepts (the closed-form Phantom models, 3-DOF and
2-DOF) steps through it, held to the reference by a tolerance (it checks a few steps per plant;
bit-for-bit where numpy's BLAS rounds its small products as the kernel does). The environment's
parameters are read when the plant is built.
"""

from __future__ import annotations

import numpy as np

from . import plant_native
from .environment import Environment, NoEnvironment

__all__ = ["Plant", "fk_series"]


class Plant:
    """True arm dynamics with RK4 substeps and zero-order-hold control torque.

    Args:
        model: :class:`~eaob_teleop.models.base.RobotModel` (its ``forward_dynamics`` is used).
        theta: true dynamic parameters (n_theta,).
        vv, vc: true viscous / Coulomb friction coefficients (n,).
        q0, qd0: initial state (n,); qd0 defaults to rest.
        substeps: RK4 steps per control period (>= 1).
        environment: the :class:`~eaob_teleop.sim.environment.Environment` producing T_e.
        t0: initial time (s).

    Attributes (the truth after the last step, at time ``t``):
        q, qd: state (n,); qdd: acceleration at (q, qd) with the held T_c; te: T_e(t, q, qd);
        tf: friction torque at qd; tau_c: the held control torque.
    """

    def __init__(self, model, theta, vv, vc, q0, qd0=None, substeps: int = 2,
                 environment: Environment | None = None, t0: float = 0.0,
                 fast: bool = True) -> None:
        self.model = model
        n = self.n = model.n
        self.theta = _vec("theta", theta, model.n_theta)
        self.vv = _vec("vv", vv, n)
        self.vc = _vec("vc", vc, n)
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.environment = environment if environment is not None else NoEnvironment(n)
        if self.environment.n != n:
            raise ValueError(f"environment: has n={self.environment.n}, model has n={n}")
        self._fd = model.forward_dynamics
        self._fd_lists = _accepts_lists(model, self.theta)
        self._vv = self.vv.tolist()
        self._vc = self.vc.tolist()
        self._env_te = self.environment._te
        self.reset(q0, qd0, t0)
        # the compiled backend (plant_native), when it applies and reproduces reference_step
        self._kernel = plant_native.attach(self) if fast and self._fd_lists else None
        if self._kernel is not None:
            self._env_te = self._kernel.env_te
        self._shape = (n,)

    @property
    def fast(self) -> bool:
        """True when ``step`` runs the compiled kernel (bit-identical to the Python path)."""
        return self._kernel is not None

    def reset(self, q0, qd0=None, t0: float = 0.0) -> None:
        """Put the arm at (q0, qd0) at time t0 with zero held torque."""
        self.q = _vec("q0", q0, self.n)
        self.qd = _vec("qd0", np.zeros(self.n) if qd0 is None else qd0, self.n)
        self.t = float(t0)
        self.tau_c = np.zeros(self.n)
        self._qdd = None

    # --- dynamics ---------------------------------------------------------------------
    def friction(self, qd: np.ndarray) -> np.ndarray:
        """T_f = vc sign(qd) + vv qd (3.10)."""
        return self.vc * np.sign(qd) + self.vv * qd

    def acceleration(self, t: float, q: np.ndarray, qd: np.ndarray, tau_c: np.ndarray) -> np.ndarray:
        """qdd from (3.9) with T_e from the environment at (t, q, qd)."""
        return np.array(self._acc(float(t), _floats(q), _floats(qd), _floats(tau_c)))

    def _acc(self, t: float, q: list, qd: list, tau_c: list) -> list:
        # M qdd = T_c - T_e - T_f - C qd - g   (3.9), T_f of (3.10); hot path on float lists
        te = self._env_te(t, q, qd)
        tau = [tc - e - (c * _sign(v) + b * v)
               for tc, e, c, b, v in zip(tau_c, te, self._vc, self._vv, qd)]
        if self._fd_lists:
            return self._fd(q, qd, tau, self.theta).tolist()
        return self._fd(np.array(q), np.array(qd), np.array(tau), self.theta).tolist()

    def step(self, tau_c, dt: float, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Integrate over [t, t + dt] with ``tau_c`` held; returns the new (q, qd) (the truth).

        Args:
            tau_c: control torque T_c applied over the period (n,).
            dt: control period (s).
            t: start time of the period; defaults to the plant's own clock.
        """
        k = self._kernel
        if k is None or type(tau_c) is not np.ndarray or tau_c.shape != self._shape:
            tau_c = np.array(tau_c, dtype=float)  # held copy (ZOH)
            if tau_c.shape != (self.n,):
                raise ValueError(f"tau_c: expected {self.n} values, got shape {tau_c.shape}")
        t = self.t if t is None else float(t)
        if k is not None:      # the same arithmetic, compiled; the held tau_c as float64
            self.q, self.qd, self.tau_c = k.step(self.q, self.qd, tau_c, t, float(dt))
        else:
            self.q, self.qd = self.reference_step(self.q, self.qd, tau_c, dt, t)
            self.tau_c = tau_c
        self.t = t + dt
        self._qdd = None
        return self.q, self.qd

    def reference_step(self, q: np.ndarray, qd: np.ndarray, tau_c: np.ndarray, dt: float,
                       t: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference RK4 of :meth:`step` from (q, qd) at t, ``tau_c`` (n,) held: the new
        (q, qd); the plant's own state is not touched."""
        h = dt / self.substeps
        h2 = 0.5 * h
        h6 = h / 6.0
        acc = self._acc
        tc = tau_c.tolist()
        q, qd = q.tolist(), qd.tolist()
        for i in range(self.substeps):
            ts = t + i * h
            # classical RK4 on x = [q, qd], x' = [qd, qdd(t, q, qd)], T_c held, T_e per stage
            a1 = acc(ts, q, qd, tc)
            q2 = [x + h2 * v for x, v in zip(q, qd)]
            v2 = [v + h2 * a for v, a in zip(qd, a1)]
            a2 = acc(ts + h2, q2, v2, tc)
            q3 = [x + h2 * v for x, v in zip(q, v2)]
            v3 = [v + h2 * a for v, a in zip(qd, a2)]
            a3 = acc(ts + h2, q3, v3, tc)
            q4 = [x + h * v for x, v in zip(q, v3)]
            v4 = [v + h * a for v, a in zip(qd, a3)]
            a4 = acc(ts + h, q4, v4, tc)
            q = [x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4) for x, k1, k2, k3, k4 in zip(q, qd, v2, v3, v4)]
            qd = [x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4) for x, k1, k2, k3, k4 in zip(qd, a1, a2, a3, a4)]
        return np.array(q), np.array(qd)

    def env_series(self, t, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """T_e and the truth contact flags at every sample (t_k, q_k, qd_k), each (N, n):
        ``environment._te`` and ``environment._contact`` row by row (the environments are
        functions of (t, q, qd)), so a runner can record the truth once after the run instead of
        per step. Kernel plants evaluate the rows in C (bit-identical, checked in plant_native.attach)."""
        t = np.ascontiguousarray(t, dtype=float)
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        N = t.shape[0]
        te = np.zeros((N, self.n))
        contact = np.zeros((N, self.n), dtype=bool)
        if self._kernel is not None:
            self._kernel.env_series(t, q, qd, te, contact)
            return te, contact
        env_te, env_contact = self.environment._te, self.environment._contact
        for k, (tk, qk, qdk) in enumerate(zip(t.tolist(), q.tolist(), qd.tolist())):
            te[k] = env_te(tk, qk, qdk)
            contact[k] = env_contact(tk, qk, qdk)
        return te, contact

    # --- truth at the current state ------------------------------------------------------
    @property
    def te(self) -> np.ndarray:
        """T_e from the environment at the current (t, q, qd)."""
        return np.array(self._env_te(self.t, self.q.tolist(), self.qd.tolist()))

    @property
    def tf(self) -> np.ndarray:
        return self.friction(self.qd)

    @property
    def qdd(self) -> np.ndarray:
        """Acceleration at the current state with the held T_c (computed on demand)."""
        if self._qdd is None:
            self._qdd = self.acceleration(self.t, self.q, self.qd, self.tau_c)
        return self._qdd

    def in_contact(self) -> np.ndarray:
        return self.environment.in_contact(self.t, self.q, self.qd)

    def energy(self) -> float:
        """Mechanical energy 0.5 qd^T M qd + U(q) of the current state (true theta)."""
        return self.model.energy(self.q, self.qd, self.theta)


def fk_series(model, q) -> np.ndarray | None:
    """``model.fk`` of every row of ``q`` (N, n) as (N, 3), from the kernel for the closed-form
    Phantom models (checked at import); None where the kernel does not apply
    (the caller then evaluates ``model.fk`` row by row)."""
    return plant_native.fk_series(model, q)


def _accepts_lists(model, theta: np.ndarray) -> bool:
    """True if ``model.forward_dynamics`` gives the same result for float lists as for arrays.

    The closed-form models convert their inputs to floats first, so passing lists skips six
    array conversions per RK4 stage; any other model (e.g. pinocchio-based) gets arrays.
    """
    rng = np.random.default_rng(1)
    q, qd, tau = (rng.uniform(-0.5, 0.5, model.n) for _ in range(3))
    try:
        ref = model.forward_dynamics(q, qd, tau, theta)
        got = model.forward_dynamics(q.tolist(), qd.tolist(), tau.tolist(), theta)
    except Exception:  # noqa: BLE001 - any failure means "use arrays"
        return False
    return isinstance(got, np.ndarray) and got.shape == ref.shape and bool(np.array_equal(got, ref))


def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _floats(x) -> list[float]:
    if type(x) is np.ndarray:
        return x.tolist()
    return [float(v) for v in x]


def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected {n} values, got {arr.tolist()!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite entry in {arr.tolist()!r}")
    return arr
