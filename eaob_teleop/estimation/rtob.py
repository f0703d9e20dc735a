"""Reaction torque observer (RTOB), thesis 3.7.2.3 (3.37) (Murakami, Yu & Ohnishi, ref. [153]).

    T_e_hat = g_r / (s + g_r) [T_c + g_r J_n qd_hat - T_int_hat - T_f_hat] - g_r J_n qd_hat
    T_int_hat = (M - diag(M)) qdd_hat + V qd_hat (+ g_hat for models with gravity)     (3.37)

Sign: the plant (3.9) gives diag(M) qdd = T_c - T_int - T_f - T_e, and (3.37) equals
g_r/(s+g_r) [T_c - T_int - T_f - J_n s qd] = g_r/(s+g_r) T_e: the printed (3.37) already has the
sign of (3.9) (T_e taken away), so T_e = +0.5 N m is estimated as +0.5.

J_n is the diagonal of the assumed model's inertia at the current position, J_n = diag(M(q))
(constant for the 1-DOF joint; for a multi-joint arm the natural "nominal inertia" of each joint,
so that J_n + (M - diag(M)) = M exactly). The g_r J_n qd_hat trick of (3.37) avoids
differentiating qd in continuous time. In discrete time we use its equivalent
g_r/(s+g_r) [T_c - T_int_hat - T_f_hat - J_n qdd_hat] with qdd_hat the backward difference of the
filtered velocity over the interval, discretized exactly for an input held over the interval
(ZOH, a = exp(-g_r dt)):

    T_e_hat_k = a T_e_hat_{k-1} + (1 - a) [T_c,k-1 - T_int_hat_k - T_f_hat_k - J_n qdd_hat_k].

This is (3.37) for constant J_n; it differs from the literal continuous form only by the term
g_r/(s+g_r) [dJ_n/dt qd] that a configuration-dependent J_n would add there (and which the plant
does not contain). Applying the ZOH filter literally to [T_c + g_r J_n qd] would bias the steady
state by about (g_r dt / 2) (T_c - T_e) because qd is not constant over the interval; the
acceleration form above is exact for a constant T_e.

Velocity and acceleration come from the encoder by pseudo-differentiation
(:class:`~eaob_teleop.estimation._common.PseudoDifferentiator`): backward difference through a
first-order low-pass at ``velocity_cutoff`` (default: ``cutoff``), exact ZOH; qdd_hat is the
backward difference of that filtered velocity. With ``matched_torque_filter`` (default) T_c
passes through the same low-pass before it enters the bracket, so that T_c and J_n qdd_hat carry
the same lag: the estimate is then g_r/(s+g_r) g_v/(s+g_v) T_e; without it, it is biased by about
(dT_c/dt) / g_v. M, V, g, T_f
(3.18) are evaluated at (y_k, qd_hat_k) with the assumed theta, vv, vc. There is no predicted
position: ``innovation`` is zero.

Findings: docs/findings/estimation.md#rtob
"""

from __future__ import annotations

import numpy as np

from ._common import BaselineObserver, Decay, PseudoDifferentiator, gain_matrix
from .base import Estimate

__all__ = ["RTOB"]


class RTOB(BaselineObserver):
    """Reaction torque observer (3.37).

    Args:
        model: the robot model.
        cutoff: RTOB cut-off g_r (rad/s): scalar, n per-joint values or an n x n SPD matrix.
        velocity_cutoff: pseudo-differentiator cut-off (rad/s), same forms; default ``cutoff``.
        matched_torque_filter: low-pass T_c like the velocity (default True).
        theta, vv, vc: model values the observer assumes (default nominal theta, no friction).

    Raises:
        ValueError: wrong length, non-finite or non-positive gain, naming the argument.
    """

    name = "rtob"

    def __init__(
        self,
        model,
        *,
        cutoff,
        velocity_cutoff=None,
        matched_torque_filter: bool = True,
        theta=None,
        vv=None,
        vc=None,
    ) -> None:
        super().__init__(model, theta=theta, vv=vv, vc=vc)
        self.cutoff = gain_matrix("cutoff", cutoff, self.n)
        self.velocity_cutoff = (
            self.cutoff.copy()
            if velocity_cutoff is None
            else gain_matrix("velocity_cutoff", velocity_cutoff, self.n)
        )
        self.matched_torque_filter = bool(matched_torque_filter)
        self._decay = Decay(self.cutoff)
        self._diff = PseudoDifferentiator(self.n, self.velocity_cutoff)
        self.reset()

    def reset(self) -> None:
        self._diff.reset()
        self._started = False
        self._te = np.zeros(self.n)

    def step(self, y, tau_applied, dt) -> Estimate:
        y, tau, dt = self._inputs(y, tau_applied, dt)
        n = self.n
        qd, qdd = self._diff.step(y, dt)
        if not self._started:  # first call: initialize from the measurement
            self._started = True
            self._te = np.zeros(n)
            return self._estimate(y, qd, qdd, self._te)
        if self.matched_torque_filter:
            tau = self._diff.torque(tau, dt)
        m, th = self.model, self.theta
        M = m.inertia(y, th)
        Jn = np.diag(M)
        T_int = (M - np.diag(Jn)) @ qdd + m.coriolis(y, qd, th) @ qd + m.gravity(y, th)  # (3.37)
        u = tau - T_int - self._friction(qd) - Jn * qdd
        A = self._decay(dt)
        self._te = A @ self._te + u - A @ u  # exact ZOH of g_r / (s + g_r)
        return self._estimate(y, qd, qdd, self._te)
