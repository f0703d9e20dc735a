"""Generalized-momentum residual observer (De Luca & Mattone, "Actuator failure detection and
isolation using generalized momenta", ICRA 2003; Haddadin, De Luca & Albu-Schaeffer, "Robot
collisions: a survey on detection, isolation, and identification", IEEE T-RO 33(6), 2017, sec. V).

With p = M(q) qd and the plant (3.9), p' = T_c + C^T qd - g - T_f - T_e (Mdot = C + C^T). The
residual

    r = K0 (p - p0 - integral_0^t (T_c + C^T qd - g - T_f + r) ds)

obeys r' = K0 (-T_e - r): r is a first-order low-pass of -T_e (De Luca's r estimates the torque
the environment applies, tau_ext = -T_e). Under the sign of (3.9) this module reports

    T_e_hat = -r.

Discretization: the definition differenced over the step's dt,
r_k = r_{k-1} + K (Delta p - dt (T_c + s_bar + r_{k-1})), with T_c held over the interval (the
causal order), s = C^T qd - g - T_f averaged over the interval's ends (s_bar), and the discrete
gain K = (I - exp(-K0 dt)) / dt in place of K0, so that r_k = A r_{k-1} + (I - A)(Delta p / dt -
T_c - s_bar) with A = exp(-K0 dt): the exact ZOH pole of r' = -K0 r, stable for every positive
definite K0 and dt (the plain K0 dt Euler form needs K0 dt < 2). Written incrementally it is
valid for a varying dt. For a constant T_e the fixed point is r = -T_e without discretization bias.

Velocity by pseudo-differentiation (backward difference through a first-order low-pass at
``velocity_cutoff``, default the largest eigenvalue of K0); M, C, g, T_f at (y_k, qd_hat_k) with
the assumed theta, vv, vc. With ``matched_torque_filter`` (default) T_c passes through the same
low-pass as the velocity, so that T_c and Delta p carry the same lag (estimate = g_v/(s+g_v) of
the observer's; without it the estimate is biased by about (dT_c/dt) / g_v). ``qdd`` reported is the model's M^-1 (T_c - C qd - g - T_f - T_e_hat);
there is no predicted position, so ``innovation`` is zero. With constant K0 = L this observer and
the NDO (3.38) coincide in continuous time (see :mod:`.ndo`).

Findings: docs/findings/estimation.md#momentum
"""

from __future__ import annotations

import numpy as np

from ._common import BaselineObserver, Decay, PseudoDifferentiator, gain_matrix, velocity_cutoff_matrix
from .base import Estimate

__all__ = ["MomentumObserver"]


class MomentumObserver(BaselineObserver):
    """De Luca's generalized-momentum observer; reports T_e_hat = -r (sign of (3.9)).

    Args:
        model: the robot model.
        K0: residual gain (1/s): scalar, n per-joint values or an n x n SPD matrix.
        velocity_cutoff: pseudo-differentiator cut-off (rad/s); default max eig(K0).
        matched_torque_filter: low-pass T_c like the velocity (default True).
        theta, vv, vc: model values the observer assumes (default nominal theta, no friction).

    Raises:
        ValueError: wrong length, non-finite or non-positive gain, naming the argument.
    """

    name = "momentum"

    def __init__(
        self,
        model,
        *,
        K0,
        velocity_cutoff=None,
        matched_torque_filter: bool = True,
        theta=None,
        vv=None,
        vc=None,
    ) -> None:
        super().__init__(model, theta=theta, vv=vv, vc=vc)
        self.K0 = gain_matrix("K0", K0, self.n)
        self.velocity_cutoff = velocity_cutoff_matrix(self.K0, velocity_cutoff, self.n)
        self._decay = Decay(self.K0)
        self.matched_torque_filter = bool(matched_torque_filter)
        self._diff = PseudoDifferentiator(self.n, self.velocity_cutoff)
        self.reset()

    def reset(self) -> None:
        self._diff.reset()
        self._started = False
        self._r = np.zeros(self.n)

    @property
    def residual(self) -> np.ndarray:
        """De Luca's r (= -T_e_hat)."""
        return self._r.copy()

    def step(self, y, tau_applied, dt) -> Estimate:
        y, tau, dt = self._inputs(y, tau_applied, dt)
        m, th = self.model, self.theta
        qd, _ = self._diff.step(y, dt)
        M = m.inertia(y, th)
        C = m.coriolis(y, qd, th)
        g = m.gravity(y, th)
        tf = self._friction(qd)
        p = M @ qd
        s = C.T @ qd - g - tf
        if not self._started:  # first call: p0 = p, r = 0
            self._started = True
            self._r = np.zeros(self.n)
            qdd = np.zeros(self.n)
        else:
            if self.matched_torque_filter:
                tau = self._diff.torque(tau, dt)
            A = self._decay(dt)
            # r_k = r_{k-1} + K (dp - dt (T_c + s_bar + r_{k-1})), K dt = I - A
            w = (p - self._p) / dt - tau - 0.5 * (s + self._s) - self._r
            self._r = self._r + w - A @ w
            qdd = np.linalg.solve(M, tau - C @ qd - g - tf + self._r)
        self._p, self._s = p, s
        return self._estimate(y, qd, qdd, -self._r)
