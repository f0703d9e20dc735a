"""Kalman-filter state observer (KFSO) with a disturbance observer (DOB), seed 001 chapter 8.

Per joint i a linear Kalman filter with state x_i = [q_i, qd_i, tau_ext_i] (8.1): a double
integrator with inertia J_i and a random-walk external torque (8.8). Seed 001 writes the
discretization as (8.4)-(8.7): q(k+1) = q + qd T + 1/2 qdd T^2, qd(k+1) = qd + qdd T + T/J
tau_input, tau_ext(k+1) = tau_ext. Here the exact ZOH discretization of the double integrator is
used (input and external torque enter position with T^2/2 and velocity with T):

    x(k+1) = A x(k) + B u(k) + w,   y(k) = H x(k) + v,      H = [1, 0, 0]          (8.1)
    A = [[1, T, -T^2/(2 J)], [0, 1, -T/J], [0, 0, 1]],   B = [T^2/(2 J), T/J, 0]    (8.4)-(8.8)
    E[w w^T] = diag(Q_i) per step (8.2),   E[v^2] = R_i (8.3).

Sign: tau_ext is T_e of (3.9) (taken away: J qdd = u - T_e), so a constant load T_e = +0.5 N m is
estimated as +0.5 (seed 001's printed (8.5) adds tau_ext / J; its sign convention is not stated).

Model coupling (documented choice; the seed is a per-motor model): J_i = M_ii(q_hat) of the
assumed model at the current estimate, and the input is the control torque minus the assumed
model's Coriolis, gravity and friction at the estimate,

    u = T_c - C(q_hat, qd_hat) qd_hat - g(q_hat) - T_f(qd_hat).

So the filter's third state is the lumped torque the per-joint motor model does not explain,
l = T_e + (M - diag(M)) qdd, and qdd_i = (u_i - l_i) / J_i is the arm's acceleration estimate
(exactly: diag(M) qdd = u - T_e - (M - diag(M)) qdd).

Disturbance observer. Seed 001 pairs the filter with "a disturbance observer for estimating the
disturbances due to errors in the motor's model" but gives no equations (the text is cut off).
Implemented here (our design): a first-order DOB on the inertia mismatch between the per-joint
motor model (scalar J_i = M_ii) and the coupled arm, d = (M - diag(M)) qdd, with qdd the backward
difference of the filter's posterior velocity, low-passed at ``dob_cutoff`` (exact ZOH,
a = exp(-g_dob dt)), and subtracted from the lumped torque: T_e_hat = l_hat - d_hat. It is not fed
back into the filter's input (fed back, the loop diverged; see Findings). Without the DOB
(``dob_cutoff`` None, the default) T_e_hat = l_hat also contains the coupling torque; for one joint d is
identically zero. The random-walk l must be given enough process noise (Q[2]) to follow the
coupling torque on a multi-joint arm. A torque-constant error is a gain on T_c that position-only
data cannot separate from T_e; it is not estimated.

Each step: predict P^- = A P A^T + Q, correct with the innovation e = y - q^- (S = P^-_qq + R),
Joseph-form covariance update (keeps P symmetric positive semi-definite under round-off; the
reason filterpy uses it). ``p_diag`` is ordered [q (n), qd (n), tau_ext (n)] (the lumped state
l); ``nis`` is the sum over joints of e_i^2 / S_i.

Findings: docs/findings/estimation.md#kfso
"""

from __future__ import annotations

import numpy as np

from ._common import BaselineObserver, Decay, gain_matrix, per_joint
from .base import Estimate

__all__ = ["KFSO"]


class KFSO(BaselineObserver):
    """Seed-001 per-joint Kalman filter state observer [q, qd, tau_ext] plus an optional DOB.

    Args:
        model: the robot model.
        Q: per-step process noise variances (q, qd, tau_ext): 3 values shared by all joints or
            n rows of 3; entries >= 0.
        R: encoder noise variance (rad^2): scalar or n values; > 0.
        P0: initial covariance diagonal (q, qd, tau_ext): 3 values or n rows of 3; >= 0.
        dob_cutoff: DOB cut-off (rad/s; scalar, n values or n x n SPD) or None (no DOB).
        theta, vv, vc: model values the observer assumes (default nominal theta, no friction).

    Raises:
        ValueError: wrong length, non-finite or negative entries, naming the argument.
    """

    name = "kfso"

    def __init__(
        self, model, *, Q, R, P0, dob_cutoff=None, theta=None, vv=None, vc=None
    ) -> None:
        super().__init__(model, theta=theta, vv=vv, vc=vc)
        n = self.n
        self.Q = per_joint("Q", Q, n, 3, minimum=0.0)
        self.R = per_joint("R", R, n, minimum=0.0, strict=True)
        self.P0 = per_joint("P0", P0, n, 3, minimum=0.0)
        self.dob_cutoff = None if dob_cutoff is None else gain_matrix("dob_cutoff", dob_cutoff, n)
        self._dob = None if self.dob_cutoff is None else Decay(self.dob_cutoff)
        self.reset()

    def reset(self) -> None:
        n = self.n
        self._x = None  # (3, n): rows q, qd, tau_ext (the lumped l)
        # covariance per joint as its 6 distinct entries, rows P00 P01 P02 P11 P12 P22, (6, n)
        self._P = np.zeros((6, n))
        self._P[0], self._P[3], self._P[5] = self.P0[:, 0], self.P0[:, 1], self.P0[:, 2]
        self._d = np.zeros(n)

    @property
    def dob(self) -> np.ndarray:
        """The DOB's motor-model error estimate d_hat = LPF[(M - diag M) qdd] (zeros if off)."""
        return self._d.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Per-joint covariance of [q, qd, tau_ext], (n, 3, 3)."""
        p00, p01, p02, p11, p12, p22 = self._P
        return np.stack(
            [np.stack([p00, p01, p02], -1), np.stack([p01, p11, p12], -1), np.stack([p02, p12, p22], -1)],
            axis=1,
        )

    def _out(self, qdd, e, nis) -> Estimate:
        x, P = self._x, self._P
        p_diag = np.concatenate((P[0], P[3], P[5]))
        return self._estimate(
            x[0], x[1], qdd, x[2] - self._d, innovation=e, p_diag=p_diag, nis=nis,
            healthy=bool(np.all(p_diag >= 0.0)),
        )

    def step(self, y, tau_applied, dt) -> Estimate:
        y, tau, dt = self._inputs(y, tau_applied, dt)
        n = self.n
        if self._x is None:  # first call: q = y, qd = 0, tau_ext = 0, P = diag(P0)
            self._x = np.zeros((3, n))
            self._x[0] = y
            return self._out(np.zeros(n), np.zeros(n), 0.0)
        m, th = self.model, self.theta
        q, qd, l = self._x
        M = m.inertia(q, th)
        J = M.diagonal().copy()
        u = tau - m.coriolis(q, qd, th) @ qd - m.gravity(q, th) - self._friction(qd)
        # One 3-state filter per joint (the seed's structure), in scalar arithmetic: for n <= 3
        # this is several times faster than numpy on arrays of n entries.
        x_new = np.empty((3, n))
        P_new = np.empty((6, n))
        e = np.empty(n)
        S = np.empty(n)
        Pk = self._P
        for i in range(n):
            qi, qdi, li = float(q[i]), float(qd[i]), float(l[i])
            Ji = float(J[i])
            Q0, Q1, Q2 = (float(v) for v in self.Q[i])
            # prediction (8.4)-(8.8), exact ZOH of the double integrator:
            # A = [[1, dt, -a], [0, 1, -b], [0, 0, 1]], B = [a, b, 0], a = dt^2 / (2 J), b = dt / J
            a = 0.5 * dt * dt / Ji
            b = dt / Ji
            acc = float(u[i]) - li
            qp = qi + dt * qdi + a * acc
            qdp = qdi + b * acc
            # P^- = A P A^T + Q on the 6 distinct entries
            p00, p01, p02, p11, p12, p22 = (float(v) for v in Pk[:, i])
            r00 = p00 + dt * p01 - a * p02  # (A P) row 0
            r01 = p01 + dt * p11 - a * p12
            r02 = p02 + dt * p12 - a * p22
            r11 = p11 - b * p12  # (A P) row 1
            r12 = p12 - b * p22
            P00 = r00 + dt * r01 - a * r02 + Q0
            P01 = r01 - b * r02
            P02 = r02
            P11 = r11 - b * r12 + Q1
            P12 = r12
            P22 = p22 + Q2
            # correction with y_k: H = [1, 0, 0], S = P00^- + R, K = P^- H^T / S
            ei = float(y[i]) - qp
            Si = P00 + float(self.R[i])
            k0, k1, k2 = P00 / Si, P01 / Si, P02 / Si
            x_new[0, i] = qp + k0 * ei
            x_new[1, i] = qdp + k1 * ei
            x_new[2, i] = li + k2 * ei
            # Joseph form (I - K H) P^- (I - K H)^T + K R K^T = P^- - K p^T - p K^T + S K K^T,
            # p = P^- H^T: keeps P symmetric PSD under round-off (the reason filterpy uses it)
            P_new[0, i] = P00 - 2.0 * k0 * P00 + Si * k0 * k0
            P_new[1, i] = P01 - k0 * P01 - P00 * k1 + Si * k0 * k1
            P_new[2, i] = P02 - k0 * P02 - P00 * k2 + Si * k0 * k2
            P_new[3, i] = P11 - 2.0 * k1 * P01 + Si * k1 * k1
            P_new[4, i] = P12 - k1 * P02 - P01 * k2 + Si * k1 * k2
            P_new[5, i] = P22 - 2.0 * k2 * P02 + Si * k2 * k2
            e[i] = ei
            S[i] = Si
        self._x, self._P = x_new, P_new
        qdd = (u - self._x[2]) / J  # posterior acceleration estimate (motor model)
        if self._dob is not None:  # DOB on the inertia mismatch (M - diag M) qdd, exact ZOH
            w = (M - np.diag(J)) @ ((self._x[1] - qd) / dt)  # qdd: posterior qd difference
            Ad = self._dob(dt)
            self._d = Ad @ self._d + w - Ad @ w
        nis = float(np.sum(e * e / S))
        return self._out(qdd, e, nis)
