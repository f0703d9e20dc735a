"""The simulated arm: the true dynamics of thesis (3.9) integrated with fixed-step RK4.

    M(q, theta) qdd + C(q, qd, theta) qd + g(q, theta) + T_f = T_c - T_e            (3.9)
    T_f = vc sign(qd) + vv qd                                                       (3.10)

Over one control period ``dt`` the control torque T_c is held (zero-order hold, as a DAC
does); the period is split into ``substeps`` RK4 steps and the environment torque T_e is
re-evaluated at every RK4 stage from the stage's (t, q, qd), so a stiff wall is integrated with
the state it actually sees (the thesis simulated with "a fixed step 4th order Runge-Kutta
algorithm with a sample period of Ts = 0.001 s", 3.7.2.5). Coulomb friction uses sign(qd) as
(3.10) writes it (sign(0) = 0), no stiction model.

The plant holds the truth (q, qd, qdd, te, tf) for metrics and recording; observers and
controllers never read it.

Fast path. For the closed-form phantom_omni_3dof with an environment of a known kind (none,
impedance hand, task-space wall, joint spring / Hunt-Crossley wall; see :func:`_env_spec`),
``step`` runs the RK4 substeps in the compiled ``native/_plant_kernel.c`` (the package build),
which repeats the Python arithmetic operation by operation, so the state is bit-for-bit the
reference's. Used only when the library loads, its numpy-product patterns match this numpy at
import, and one step of each new plant matches the Python step exactly; otherwise (and with
``fast=False``) the Python reference path runs. The environment's parameters are read when the
plant is built.
"""

from __future__ import annotations

import numpy as np

from .. import native

from .environment import (Environment, HuntCrossleyWall, NoEnvironment, SpringWall,
                          TaskSpaceWall)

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
        self._kernel = None
        self._step_tbl = None
        if fast:
            self._kernel = _fast_path(self)
            if self._kernel is not None:
                self._env_te = self._te_kernel
                if hasattr(_LIB, "phantom3_step_tbl"):
                    # phantom3_step's arguments in one table: buf = q qd tau_c t dt
                    self._sbuf = np.zeros(11)
                    k = self._kernel
                    self._tbl = np.array([self._sbuf.ctypes.data, k[3], k[5], k[4], self.substeps],
                                         dtype=np.int64)
                    self._step_tbl = (_LIB.phantom3_step_tbl, self._tbl.ctypes.data)
        self._shape = (n,)

    def _te_kernel(self, t: float, q: list, qd: list) -> list:
        """``environment._te`` through the kernel (bit-identical, checked in _fast_path)."""
        buf, ep = self._te_buf, self._kernel[5]
        buf[0:3] = q
        buf[3:6] = qd
        _LIB.phantom3_env_te(self._te_addr, t, self._kernel[4], ep, self._te_addr + 48)
        return buf[6:9].tolist()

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
        st = self._step_tbl
        if st is not None and type(tau_c) is np.ndarray and tau_c.shape == self._shape:
            # the kernel path with one buffer in, one copy out (q, qd and the held tau_c are
            # disjoint views of that copy); the same arithmetic as below
            t = self.t if t is None else float(t)
            buf = self._sbuf
            buf[0:3] = self.q
            buf[3:6] = self.qd
            buf[6:9] = tau_c                  # float64 whatever tau_c's dtype, as np.array(.., float)
            buf[9] = t
            buf[10] = dt
            st[0](st[1])
            out = buf[0:9].copy()
            self.q, self.qd, self.tau_c = out[0:3], out[3:6], out[6:9]
            self.t = t + dt
            self._qdd = None
            return self.q, self.qd
        tau_c = np.array(tau_c, dtype=float)  # held copy (ZOH)
        if tau_c.shape != (self.n,):
            raise ValueError(f"tau_c: expected {self.n} values, got shape {tau_c.shape}")
        t = self.t if t is None else float(t)
        if self._kernel is not None:
            fn, buf, addr, par, et, ep, _ = self._kernel
            buf[0:3] = self.q
            buf[3:6] = self.qd
            buf[6:9] = tau_c
            fn(addr, par, t, float(dt), self.substeps, et, ep)
            self.q, self.qd = buf[0:3].copy(), buf[3:6].copy()
            self.t = t + dt
            self.tau_c = tau_c
            self._qdd = None
            return self.q, self.qd
        return self._step_python(tau_c, dt, t)

    def _step_python(self, tau_c: np.ndarray, dt: float, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference RK4 of :meth:`step` (``tau_c`` already a held float copy)."""
        h = dt / self.substeps
        h2 = 0.5 * h
        h6 = h / 6.0
        acc = self._acc
        tc = tau_c.tolist()
        q, qd = self.q.tolist(), self.qd.tolist()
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
        self.q, self.qd = np.array(q), np.array(qd)
        self.t = t + dt
        self.tau_c = tau_c
        self._qdd = None
        return self.q, self.qd

    def env_series(self, t, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """T_e and the truth contact flags at every sample (t_k, q_k, qd_k), each (N, n):
        ``environment._te`` and ``environment._contact`` row by row (the environments are
        functions of (t, q, qd)), so a runner can record the truth once after the run instead of
        per step. Kernel plants evaluate the rows in C (bit-identical, checked in _fast_path)."""
        t = np.ascontiguousarray(t, dtype=float)
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        N = t.shape[0]
        te = np.zeros((N, self.n))
        contact = np.zeros((N, self.n), dtype=bool)
        if self._kernel is not None and hasattr(_LIB, "phantom3_env_series"):
            if N:
                _LIB.phantom3_env_series(N, t.ctypes.data, q.ctypes.data, qd.ctypes.data,
                                         self._kernel[4], self._kernel[5], te.ctypes.data,
                                         contact.ctypes.data)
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


_ENV_NONE, _ENV_HAND_JOINT, _ENV_HAND_TASK, _ENV_TASK_WALL, _ENV_SPRING, _ENV_HUNT = range(6)

# the library, or None (not built, or refused by its BLAS-rounding check: native.status())
_LIB = native.load("plant")[0]


def _fk_kernel_ok() -> bool:
    """The kernel's fk equals PhantomOmni3Dof.fk bit for bit at a few hundred joint vectors."""
    if _LIB is None or not hasattr(_LIB, "phantom3_fk_series"):
        return False
    from ..models.phantom_omni_3dof import PhantomOmni3Dof

    rng = np.random.default_rng(99)
    q = np.ascontiguousarray(np.vstack([rng.uniform(-3.5, 3.5, (300, 3)), np.zeros((1, 3))]))
    x = np.empty_like(q)
    _LIB.phantom3_fk_series(q.shape[0], q.ctypes.data, x.ctypes.data)
    m = PhantomOmni3Dof()
    return x.tolist() == [m.fk(row).tolist() for row in q]


_FK_OK = _fk_kernel_ok()


def fk_series(model, q) -> np.ndarray | None:
    """``model.fk`` of every row of ``q`` (N, n) as (N, 3), from the kernel for the closed-form
    phantom_omni_3dof (bit-identical, checked at import); None where the kernel does not apply
    (the caller then evaluates ``model.fk`` row by row)."""
    from ..models.phantom_omni_3dof import PhantomOmni3Dof

    if not _FK_OK or _LIB is None or type(model) is not PhantomOmni3Dof \
            or type(model).fk is not PhantomOmni3Dof.fk:
        return None
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 3:
        return None
    x = np.empty((q.shape[0], 3))
    if q.shape[0]:
        _LIB.phantom3_fk_series(q.shape[0], q.ctypes.data, x.ctypes.data)
    return x


def _env_spec(env: Environment, n: int) -> tuple[int, list[float]] | None:
    """(kernel environment type, parameters) for the environments the kernel implements."""
    from ..models.phantom_omni_3dof import PhantomOmni3Dof
    from .operator import ImpedanceHand
    from .trajectory import SumOfSines

    kind = type(env)
    if kind in (Environment, NoEnvironment):
        return _ENV_NONE, [0.0]
    if kind is ImpedanceHand:
        traj = env.intended
        if type(traj) is not SumOfSines or traj.amp.shape[0] != 3 or traj.amp.shape[1] > 7:
            return None
        if env.space == "task" and type(env.model) is not PhantomOmni3Dof:
            return None
        m = traj.amp.shape[1]
        lim = env.force_limit
        p = [float(m), *traj.offset.tolist(), *traj.amp.ravel().tolist(),
             *traj.freq.ravel().tolist(), *traj.phase.ravel().tolist(),
             *env.stiffness.tolist(), *env.damping.tolist(),
             0.0 if lim is None else 1.0, *([0.0] * 3 if lim is None else lim.tolist())]
        return (_ENV_HAND_JOINT if env.space == "joint" else _ENV_HAND_TASK), p
    if kind is TaskSpaceWall:
        if type(env.model) is not PhantomOmni3Dof:
            return None
        return _ENV_TASK_WALL, [*env.normal.tolist(), *env.point.tolist(), env.stiffness,
                                env.damping, 0.0 if env.contact_model == "linear" else 1.0,
                                env.exponent]
    if kind is SpringWall:
        return _ENV_SPRING, [float(v) for row in env._rows for v in row]
    if kind is HuntCrossleyWall:
        return _ENV_HUNT, [float(v) for row in env._rows for v in row]
    return None


def _fast_path(plant: "Plant"):
    """The kernel call of ``plant`` (function, buffer, ...) or None for the Python path."""
    from ..models.phantom_omni_3dof import PhantomOmni3Dof

    if _LIB is None or type(plant.model) is not PhantomOmni3Dof or not plant._fd_lists:
        return None
    spec = _env_spec(plant.environment, plant.n)
    if spec is None:
        return None
    et, params = spec
    par = np.array([*plant.theta.tolist(), *plant._vv, *plant._vc])
    ep = np.array(params, dtype=float)
    buf = np.zeros(9)
    plant._te_buf = np.zeros(9)
    plant._te_addr = plant._te_buf.ctypes.data
    kernel = (_LIB.phantom3_step, buf, buf.ctypes.data, par.ctypes.data, et, ep.ctypes.data,
              par, ep)  # the last two keep the parameter buffers alive
    # one step from a few states against the reference; any difference: Python path
    rng = np.random.default_rng(4321)
    for q, qd in ((plant.q, plant.qd), *((rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 3))
                                         for _ in range(3))):
        tau = rng.uniform(-0.05, 0.05, 3)
        buf[0:3], buf[3:6], buf[6:9] = q, qd, tau
        _LIB.phantom3_step(buf.ctypes.data, par.ctypes.data, 0.37, 1e-3, plant.substeps, et,
                           ep.ctypes.data)
        saved = plant.q, plant.qd, plant.t, plant.tau_c, plant._qdd
        plant.q, plant.qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        ref_q, ref_qd = plant._step_python(tau, 1e-3, 0.37)
        plant.q, plant.qd, plant.t, plant.tau_c, plant._qdd = saved
        if buf[0:3].tolist() != ref_q.tolist() or buf[3:6].tolist() != ref_qd.tolist():
            return None
        te = plant._te_buf
        te[0:3], te[3:6] = q, qd
        _LIB.phantom3_env_te(plant._te_addr, 0.37, et, ep.ctypes.data, plant._te_addr + 48)
        if te[6:9].tolist() != plant.environment._te(0.37, te[0:3].tolist(), te[3:6].tolist()):
            return None
        if hasattr(_LIB, "phantom3_env_series"):
            c = np.zeros(3, dtype=bool)
            t1 = np.array([0.37])
            _LIB.phantom3_env_series(1, t1.ctypes.data, plant._te_addr,
                                     plant._te_addr + 24, et, ep.ctypes.data, te[6:9].ctypes.data,
                                     c.ctypes.data)
            if te[6:9].tolist() != plant.environment._te(0.37, te[0:3].tolist(), te[3:6].tolist()) \
                    or c.tolist() != list(plant.environment._contact(0.37, te[0:3].tolist(),
                                                                     te[3:6].tolist())):
                return None
    return kernel[:6] + (kernel[6:],)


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
