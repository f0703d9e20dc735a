"""Improved Extended Active Observer of order N (IEAOB-N), thesis 3.4 and 3.6.

State (3.15), in this order (sizes in brackets; blocks drop out with the variant switches):

    X = [q (n), qd (n), theta (m), vv (n), vc (n), T_e (n), T_e' (n), ..., T_e^(N-1) (n)]

Continuous model (3.15a) / observer (3.16)-(3.17):

    qdd     = M^-1 (T_c - C qd - g - T_f - T_e),   T_f = vc sign(qd) + vv qd  (3.10)
    theta'  = 0, vv' = 0, vc' = 0                  (random walks through Q)
    T_e^(j)' = T_e^(j+1),  T_e^(N-1)' = 0          (N-th order Gauss-Markov chain, (3.14))
    Y = H X + eta,  H = [I 0 ... 0]                (3.15b)

Jacobian F (3.17b): d qdd / d[q, qd, theta, vv, vc, T_e] = [F1, F2, F3, F4, F5, F6] with
F1 = -M^-1 (dM/dq qdd + d(Cqd)/dq + dg/dq), F2 = -M^-1 (d(Cqd)/dqd + dT_f/dqd),
F3 = -M^-1 (dM/dtheta qdd + d(Cqd)/dtheta + dg/dtheta) = -M^-1 Y(q, qd, qdd),
F4 = -M^-1 diag(qd), F5 = -M^-1 diag(sign qd), F6 = -M^-1.

Discrete filter (3.25)-(3.27), which this class implements step by step:

    X_k+1/k  = X_k + f(X_k, T_c(k)) Ts                    (3.27a)
    Phi      = I + F Ts,   Gamma = (I + F Ts / 2) Ts       (3.26a), (3.26b)
    P_k+1/k  = Phi P_k Phi^T + Gamma Q Gamma^T             (3.27f)
    e_k+1    = Y_k+1 - H X_k+1/k                           (3.27d)
    K_k+1    = P_k+1/k H^T (H P_k+1/k H^T + R)^-1           (= P_k+1 H^T R^-1 of (3.27e))
    X_k+1    = X_k+1/k + K_k+1 e_k+1                       (3.27b), (3.27c)
    P_k+1    = P_k+1/k - K_k+1 H P_k+1/k                   (3.27g)

Variants (switches): ``estimate_friction=False`` is the EAOB of 3.3 (no friction states; the
fixed vv, vc given are used, zero by default); ``estimate_theta=False, estimate_friction=False``
is the "external force only" observer of 3.7 simulation 2. ``form="ud"`` runs the UD-IEAOB of
5.2 (modified weighted Gram-Schmidt time update (5.2)-(5.7), Bierman measurement update
(5.8)-(5.11)), mathematically equal to the standard form. ``contact`` enables contact-aware
process noise for the T_e states (:mod:`eaob_teleop.estimation.contact`).

This module is the numpy reference of (3.25)-(3.27); with ``kernel="c"`` the class delegates the
same step to its compiled backend (:mod:`eaob_teleop.estimation.ieaob_native`), held to this
reference by the tests. Why both: the reference is the one to read; the backend meets the 1 kHz
budget (docs/findings/estimation_kernels.md). Phi and Gamma are buffers whose constant rows are
written once (F differs from its constant part only in the n rows of qd).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import ieaob_native
from . import ud as _ud
from .base import Estimate, Estimator
from .contact import ContactAwareQ
from .covariance import as_covariance, as_vector

__all__ = ["IEAOB", "StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """Index slices of the IEAOB state vector (3.15)."""

    n: int
    n_theta: int
    order: int
    estimate_theta: bool
    estimate_friction: bool

    @property
    def q(self) -> slice:
        return slice(0, self.n)

    @property
    def qd(self) -> slice:
        return slice(self.n, 2 * self.n)

    @property
    def theta(self) -> slice:
        s = 2 * self.n
        return slice(s, s + (self.n_theta if self.estimate_theta else 0))

    @property
    def vv(self) -> slice:
        s = self.theta.stop
        return slice(s, s + (self.n if self.estimate_friction else 0))

    @property
    def vc(self) -> slice:
        s = self.vv.stop
        return slice(s, s + (self.n if self.estimate_friction else 0))

    @property
    def params(self) -> slice:
        """theta, vv and vc together (the constant-parameter states)."""
        return slice(self.theta.start, self.vc.stop)

    def te(self, j: int = 0) -> slice:
        """The j-th derivative of T_e (j = 0 .. order-1)."""
        s = self.vc.stop + j * self.n
        return slice(s, s + self.n)

    @property
    def te_chain(self) -> slice:
        return slice(self.vc.stop, self.vc.stop + self.order * self.n)

    @property
    def size(self) -> int:
        return self.te_chain.stop

    def names(self, theta_names: list[str] | None = None, joints: list[str] | None = None) -> list[str]:
        """Human-readable state names, e.g. for parameter descriptions and plots; ``joints`` are
        the joints' labels (default 1..n; the 2-DOF Phantom's are 1, 3: q1, q3)."""
        idx = list(joints) if joints is not None else [f"{i + 1}" for i in range(self.n)]
        out = [f"q{i}" for i in idx] + [f"qd{i}" for i in idx]
        if self.estimate_theta:
            out += theta_names or [f"theta{i + 1}" for i in range(self.n_theta)]
        if self.estimate_friction:
            out += [f"vv{i}" for i in idx] + [f"vc{i}" for i in idx]
        for j in range(self.order):
            out += [f"Te{i}" + ("'" * j) for i in idx]
        return out


class IEAOB(Estimator):
    """IEAOB-N of thesis (3.15)-(3.17), discretized per (3.25)-(3.27); standard or UD form.

    Args:
        model: the robot model the observer assumes (:class:`~eaob_teleop.models.base.RobotModel`).
        order: N >= 1, the order of the T_e Gauss-Markov chain (3.14).
        estimate_theta: include theta in the state (False: use ``theta`` fixed).
        estimate_friction: include vv, vc in the state (False: the EAOB; use ``vv``, ``vc`` fixed).
        form: ``"standard"`` (3.27) or ``"ud"`` (5.2).
        x0: initial state (size of the layout); default q, qd, T_e zero and the parameters from
            ``theta``/``vv``/``vc``.
        P0: initial covariance, diagonal or full. Default 1e-4 on every state.
        Q: process noise, diagonal or full (3.16b). Default 1e-10 and 0.5 on the last T_e state.
        R: measurement noise, diagonal (n,) or full.
        theta, vv, vc: assumed/initial parameter values (default model.theta_nominal, zeros).
        init_from_measurement: on the first step set q_hat to the measurement (5.3: "q0 is set
            to be the first measurement"), else start from x0's q.
        contact: contact-aware T_e process noise config (dict) or None.
        name: metrics name; default ``ieaob<N>`` / ``ud_ieaob<N>`` / ``eaob``.
        kernel: ``"c"`` (the compiled backend, :mod:`.ieaob_native`), ``"numpy"`` (the reference
            implementation) or None (the kernel when it is built). A full (non-diagonal) Q, and
            in the UD form a full R, always take the numpy path.

    Raises:
        ValueError: bad order, form, vector length, non-finite or negative covariance.
    """

    def __init__(
        self,
        model,
        *,
        order: int = 1,
        estimate_theta: bool = True,
        estimate_friction: bool = True,
        form: str = "standard",
        x0=None,
        P0=None,
        Q=None,
        R=None,
        theta=None,
        vv=None,
        vc=None,
        init_from_measurement: bool = True,
        contact: dict | None = None,
        name: str | None = None,
        kernel: str | None = None,
    ) -> None:
        super().__init__(model)
        self._backend: ieaob_native.CompiledSteps | None = None
        if int(order) != order or order < 1:
            raise ValueError(f"order: must be an integer >= 1, got {order!r}")
        if form not in ("standard", "ud"):
            raise ValueError(f"form: must be 'standard' or 'ud', got {form!r}")
        n = model.n
        self.order = int(order)
        self.form = form
        self.layout = L = StateLayout(n, model.n_theta, self.order, bool(estimate_theta),
                                      bool(estimate_friction))
        nx = self.nx = L.size
        if name is None:
            base = "eaob" if (estimate_theta and not estimate_friction and order == 1) else f"ieaob{order}"
            name = ("ud_" + base) if form == "ud" else base
        self.name = name

        self.theta_fixed = as_vector("theta", model.theta_nominal if theta is None else theta,
                                     model.n_theta)
        self.vv_fixed = as_vector("vv", np.zeros(n) if vv is None else vv, n)
        self.vc_fixed = as_vector("vc", np.zeros(n) if vc is None else vc, n)
        if x0 is None:
            x0 = np.zeros(nx)
            x0[L.theta] = self.theta_fixed if L.estimate_theta else x0[L.theta]
            if L.estimate_friction:
                x0[L.vv] = self.vv_fixed
                x0[L.vc] = self.vc_fixed
        self.x0 = as_vector("x0", x0, nx)
        if P0 is None:
            P0 = np.full(nx, 1e-4)
        if Q is None:
            Q = np.full(nx, 1e-10)
            Q[L.te(self.order - 1)] = 0.5
        self.P0 = as_covariance("P0", P0, nx)
        self.set_noise(Q=Q, R=R if R is not None else np.full(n, 1e-4))
        self.init_from_measurement = bool(init_from_measurement)
        self.contact = ContactAwareQ.from_config(n, self.order, contact) if contact is not None else None

        # constant parts of F, Phi, Gamma: only the qd rows (n:2n) change per step
        self._F_const = np.zeros((nx, nx))
        self._F_const[L.q, L.qd] = np.eye(n)
        for j in range(self.order - 1):
            self._F_const[L.te(j), L.te(j + 1)] = np.eye(n)
        self._I = np.eye(nx)
        self._In = np.eye(n)
        self._A = np.zeros((n, nx))  # the qd rows of F before -M^-1: [F1 F2 F3 F4 F5 F6 0 ...]
        self._Phi = np.empty((nx, nx))
        self._Gamma = np.empty((nx, nx))
        self._dt_cached = None
        self._diag_n = np.arange(n)
        # slices cached once (StateLayout's properties build new slice objects per access)
        self._s_q, self._s_qd, self._s_theta = L.q, L.qd, L.theta
        self._s_vv, self._s_vc, self._s_te = L.vv, L.vc, L.te(0)
        self._s_derivs = slice(L.te(0).stop, L.te_chain.stop)
        self._no_derivs = np.zeros((0, n))     # te_derivs of an IEAOB-1 (empty: nothing to share)
        # persistent state buffers (the compiled kernel updates them in place)
        self.x = np.zeros(nx)
        self.P = np.zeros((nx, nx))
        if kernel is None:
            kernel = "c" if ieaob_native.LIB is not None else "numpy"
        if kernel not in ("c", "numpy"):
            raise ValueError(f"kernel: must be 'c' or 'numpy', got {kernel!r}")
        if kernel == "c" and ieaob_native.LIB is None:
            raise ValueError(f"kernel: the compiled IEAOB kernel is not available ({ieaob_native.REASON})")
        self.kernel = kernel
        if form == "ud":
            H = np.zeros((n, nx))
            H[:, L.q] = np.eye(n)
            self._ud = _ud.UDStep(nx, n, H, kernel=kernel)
        if kernel == "c":
            self._backend = ieaob_native.CompiledSteps(self)
        self.reset()

    # --- configuration at run time ----------------------------------------------------
    def set_noise(self, Q=None, R=None) -> None:
        """Replace Q and/or R; takes effect on the next step. Validates first, then applies."""
        Qm = as_covariance("Q", Q, self.nx) if Q is not None else None
        Rm = as_covariance("R", R, self.n, positive=True) if R is not None else None
        if Qm is not None:
            self.Q = Qm
            diag = np.diag(Qm).copy()
            self._Q_diag = diag if not np.any(Qm - np.diag(diag)) else None
        if Rm is not None:
            self.R = Rm
            self._R_diagonal = not np.any(Rm - np.diag(np.diag(Rm)))
            if self._backend is not None:
                self._backend.set_R(Rm)

    def set_initial(self, x0=None, P0=None) -> None:
        """Replace x0 and/or P0; takes effect on :meth:`reset`."""
        x = as_vector("x0", x0, self.nx) if x0 is not None else None
        P = as_covariance("P0", P0, self.nx) if P0 is not None else None
        if x is not None:
            self.x0 = x
        if P is not None:
            self.P0 = P

    def reset(self) -> None:
        self.x[:] = self.x0
        self.P[:] = self.P0
        if self.form == "ud":
            self._ud.set_P(self.P)
        if self._backend is not None:
            self._backend.set_R(self.R)
        self._initialized = False
        self.k = 0
        self._last_qdd = np.zeros(self.n)
        self._last_innov = np.zeros(self.n)
        self._last_nis = 0.0
        self.healthy = True
        if self.contact is not None:
            self.contact.reset()

    # --- model pieces -------------------------------------------------------------------
    def _parts(self, x: np.ndarray):
        L = self.layout
        theta = x[self._s_theta] if L.estimate_theta else self.theta_fixed
        if L.estimate_friction:
            vv, vc = x[self._s_vv], x[self._s_vc]
        else:
            vv, vc = self.vv_fixed, self.vc_fixed
        return x[self._s_q], x[self._s_qd], theta, vv, vc, x[self._s_te]

    def _linearize(self, x: np.ndarray, tau_c: np.ndarray):
        """The model's linearization at x with the net torque T_c - T_f - T_e of (3.9)."""
        q, qd, theta, vv, vc, te = self._parts(x)
        return self.model.linearization(q, qd, tau_c - vc * np.sign(qd) - vv * qd - te, theta)

    def _fqd(self, lin, x: np.ndarray) -> np.ndarray:
        """The qd rows of F (3.17b): -M^-1 [F1' F2' F3' F4' F5' F6'] (numpy reference)."""
        L = self.layout
        q, qd, theta, vv, vc, te = self._parts(x)
        A = self._A
        i = self._diag_n
        A[:, L.q] = lin.dtau_dq                               # F1 (dT_f/dq = 0)
        A[:, L.qd] = lin.dtau_dqd
        A[i, L.qd.start + i] += vv                            # F2: + dT_f/dqd
        if L.estimate_theta:
            A[:, L.theta] = lin.Y                             # F3
        if L.estimate_friction:
            A[i, L.vv.start + i] = qd                         # F4
            A[i, L.vc.start + i] = np.sign(qd)                # F5
        A[i, L.te(0).start + i] = 1.0                         # F6
        return -(lin.Minv @ A)

    def jacobian(self, x: np.ndarray, tau_c: np.ndarray):
        """The model's linearization at x and the qd rows of F = df/dx (3.17b)."""
        lin = self._linearize(x, tau_c)
        return lin, self._fqd(lin, x)

    def f(self, x: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The drift f(X, T_c) of (3.17a) given the model's qdd at x."""
        L = self.layout
        out = np.zeros(self.nx)
        out[L.q] = x[L.qd]
        out[L.qd] = qdd
        for j in range(self.order - 1):
            out[L.te(j)] = x[L.te(j + 1)]
        return out

    def transition(self, Fqd: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Phi = I + F dt and Gamma = (I + F dt / 2) dt of (3.26), as internal buffers."""
        L = self.layout
        if self._dt_cached != dt:
            self._Phi[:] = self._I + self._F_const * dt
            self._Gamma[:] = (self._I + self._F_const * (0.5 * dt)) * dt
            self._dt_cached = dt
        Phi, Gamma = self._Phi, self._Gamma
        Phi[L.qd] = Fqd * dt
        Gamma[L.qd] = Fqd * (0.5 * dt * dt)
        Phi[L.qd, L.qd] += self._In
        Gamma[L.qd, L.qd] += dt * self._In
        return Phi, Gamma

    def _noise_diag(self) -> np.ndarray | None:
        """This step's diagonal Q (contact-aware Q switches the T_e block), None if Q is full."""
        if self._Q_diag is None:
            return None
        if self.contact is None:
            return self._Q_diag
        L = self.layout
        q = self._Q_diag.copy()
        q[L.te_chain] = self.contact.te_q()
        scale = self.contact.param_scale()
        if scale != 1.0:
            q[L.params] *= scale
        return q

    def current_Q(self) -> np.ndarray:
        """The process noise matrix of this step."""
        q = self._noise_diag()
        if q is not None:
            return np.diag(q)
        Q = self.Q.copy()
        if self.contact is not None:
            L = self.layout
            idx = np.arange(L.te_chain.start, L.te_chain.stop)
            Q[idx, idx] = self.contact.te_q()
            scale = self.contact.param_scale()
            if scale != 1.0:
                Q[L.params, L.params] *= scale
        return Q

    # --- the step -----------------------------------------------------------------------
    def step(self, y: np.ndarray, tau_applied: np.ndarray, dt: float) -> Estimate:
        b = self._backend
        if b is not None and b.fused and self._initialized and self._Q_diag is not None:
            if self.form == "standard" or self._R_diagonal:
                return self._step_fused(y, tau_applied, dt)
        y = np.asarray(y, dtype=float)
        tau = np.asarray(tau_applied, dtype=float)
        if not self._initialized:
            if self.init_from_measurement:
                self.x[self._s_q] = y
            self._initialized = True
            self._last_qdd = self._linearize(self.x, np.zeros(self.n)).qdd
            return self._estimate()
        x = self.x
        lin = self._linearize(x, tau)
        qvec = self._noise_diag()
        frozen = self.contact is not None and self.contact.frozen()
        if b is not None and qvec is not None and (self.form == "standard" or self._R_diagonal):
            S_diag, e, ok, self._last_nis = b.step(lin, qvec, y, dt, frozen)   # the same, compiled
        else:
            S_diag, e = self._step_numpy(lin, y, dt, frozen)
            ok = math.isfinite(float(self.x.sum())) and S_diag.min() > 0
        self.k += 1
        self._last_qdd = lin.qdd
        self._last_innov = e
        if self.contact is not None:
            self.contact.update(e, S_diag, self.x[self._s_te], dt)
        if not ok:
            self.healthy = False
        return self._estimate()

    def _step_numpy(self, lin, y: np.ndarray, dt: float, frozen: bool = False):
        """The reference implementation of (3.26)-(3.27) in numpy.

        ``frozen``: Schmidt (consider) update of the parameter states: K_c = K with the rows of
        theta, vv, vc zeroed, and P+ = P~ - K_c H P~ - (K_c H P~)^T + K_c S K_c^T, which equals
        (3.27g) in every block except that the parameters' own covariance is not reduced.
        """
        L = self.layout
        x = self.x
        Fqd = self._fqd(lin, x)
        x_pred = x + self.f(x, lin.qdd) * dt                     # (3.27a)
        Phi, Gamma = self.transition(Fqd, dt)                    # (3.26)
        Q = self.current_Q()
        e = y - x_pred[L.q]                                      # (3.27d)
        if self.form == "standard":
            P_pred = Phi @ self.P @ Phi.T + Gamma @ Q @ Gamma.T  # (3.27f)
            P_pred = 0.5 * (P_pred + P_pred.T)
            S = P_pred[L.q, L.q] + self.R                        # H P H^T + R
            PHt = P_pred[:, L.q]
            K = np.linalg.solve(S, PHt.T).T                      # (3.27e)
            if frozen:
                K[L.params] = 0.0
                KHP = K @ PHt.T
                self.x[:] = x_pred + K @ e
                self.P[:] = P_pred - KHP - KHP.T + K @ S @ K.T
            else:
                self.x[:] = x_pred + K @ e                       # (3.27b), (3.27c)
                self.P[:] = P_pred - K @ PHt.T                   # (3.27g)
            S_diag = np.diag(S).copy()
            self._last_nis = float(e @ np.linalg.solve(S, e))
        else:
            xs, S_diag, self._last_nis = self._ud.step(                          # (5.2)-(5.11)
                x_pred, Phi, Gamma, Q, self.R, y, frozen=L.params if frozen else None)
            self.x[:] = xs
        return S_diag, e

    def _step_fused(self, y, tau, dt: float) -> Estimate:
        """:meth:`step` through the backend's fused step (the model's linearization in C too,
        bit-for-bit the Python one): its output vector into this observer's Estimate."""
        b = self._backend
        rc, o = b.step_fused(y, tau, dt)
        c = self.contact
        inis, sq, sqd, sth, svv, svc, ste, sder, sqdd, stf, sp, se, ss = b.slices
        e = o[se]
        nis = self._last_nis = float(o[inis])
        self.k += 1
        qdd = self._last_qdd = o[sqdd]
        self._last_innov = e
        te = o[ste]
        if c is not None:
            c.update(e, o[ss], te, dt)
        if rc != 1:
            self.healthy = False
        return Estimate(
            q=o[sq], qd=o[sqd], qdd=qdd, te=te, tf=o[stf],
            theta=o[sth] if sth is not None else self.theta_fixed,
            vv=o[svv] if svv is not None else self.vv_fixed,
            vc=o[svc] if svc is not None else self.vc_fixed,
            te_derivs=o[sder].reshape(self.order - 1, self.n) if self.order > 1 else self._no_derivs,
            p_diag=o[sp], innovation=e, nis=nis,
            contact=bool(c is not None and c.in_contact), healthy=self.healthy,
        )

    # --- outputs ------------------------------------------------------------------------
    @property
    def covariance(self) -> np.ndarray:
        """The posterior covariance P (reconstructed from U D U^T in the UD form)."""
        if self.form == "ud":
            return self._ud.P
        return self.P

    def _estimate(self) -> Estimate:
        x = self.x.copy()
        q, qd, theta, vv, vc, te = self._parts(x)
        if self.form == "ud":
            U, D = self._ud.U, self._ud.D
            p_diag = np.einsum("ij,j,ij->i", U, D, U)
        else:
            p_diag = self.P.diagonal().copy()
        return Estimate(
            q=q, qd=qd, qdd=self._last_qdd, te=te,
            tf=vc * np.sign(qd) + vv * qd,                        # (3.18)
            theta=theta, vv=vv, vc=vc,
            te_derivs=(x[self._s_derivs].reshape(self.order - 1, self.n) if self.order > 1
                       else self._no_derivs),            # IEAOB-1: the empty (0, n), as the fused step
            p_diag=p_diag, innovation=self._last_innov, nis=self._last_nis,
            contact=bool(self.contact is not None and self.contact.in_contact),
            healthy=self.healthy,
        )
