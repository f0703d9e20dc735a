"""Nonlinear disturbance observer (NDO), thesis 3.7.2.4 (3.38) (Chen, Ballance, Gawthrop &
O'Reilly, "A nonlinear disturbance observer for robotic manipulators", IEEE TIE 47(4), 2000;
ref. [7] of the thesis).

    T_e_hat' = -L T_e_hat + L (M qdd + V qd + T_f - T_c)                             (3.38)

Sign: with the plant (3.9), M qdd + V qd + g + T_f - T_c = -T_e, so the printed (3.38) drives
T_e_hat to -T_e (the torque the environment applies). With the sign of (3.9) (and g for models
with gravity) the law implemented is

    T_e_hat' = L (T_c - M qdd - V qd - g - T_f - T_e_hat) = L (T_e - T_e_hat).

Acceleration-free form (Chen et al. 2000, auxiliary variable z = d_hat + p(q, qd); the "+" is
the sign of (3.9)): with constant joint-space L choose p = L M(q) qd, dp/dt = L M qdd + L Mdot qd,
and with Mdot = C + C^T (Christoffel C = V):

    z'      = L (T_c + C^T qd - g - T_f - T_e_hat),
    T_e_hat = z - L M(q) qd,

which is (3.38) exactly, without qdd. (With constant L this is the generalized-momentum observer
with K0 = L; :mod:`.momentum` implements De Luca's form of it, discretized differently.)

Discretization: trapezoidal (Tustin) over the step's dt, z' = L (u + p - z), u = T_c + s,
s = C^T qd - g - T_f. T_c is held over the interval (the causal order), s is taken at both ends:

    (I + L dt/2) z_k = (I - L dt/2) z_{k-1} + (dt/2) L (2 T_c + s_k + s_{k-1} + p_k + p_{k-1}).

Because the trapezoid integrates p's ramp exactly, the fixed point for a constant T_e is
T_e_hat = T_e without discretization bias, and the map is stable for every positive definite L
and dt. Velocity by pseudo-differentiation (backward difference through a first-order low-pass at
``velocity_cutoff``, default the largest eigenvalue of L), M, C, g, T_f at (y_k, qd_hat_k) with the
assumed theta, vv, vc. With ``matched_torque_filter`` (default) T_c passes through the same
low-pass as the velocity, so both carry the same lag (estimate = g_v/(s+g_v) of the NDO's; without
it the estimate is biased by about (dT_c/dt) / g_v). ``qdd`` reported is the model's M^-1 (T_c - C qd - g - T_f - T_e_hat); there
is no predicted position, so ``innovation`` is zero.
"""

from __future__ import annotations

import numpy as np

from ._common import BaselineObserver, PseudoDifferentiator, gain_matrix, velocity_cutoff_matrix
from .base import Estimate

__all__ = ["NDO"]


class NDO(BaselineObserver):
    """Nonlinear disturbance observer (3.38), acceleration-free (Chen et al. 2000).

    Args:
        model: the robot model.
        L: observer gain (1/s): scalar, n per-joint values (the thesis' diagonal L) or an
            n x n SPD matrix.
        velocity_cutoff: pseudo-differentiator cut-off (rad/s); default max eig(L).
        matched_torque_filter: low-pass T_c like the velocity (default True).
        theta, vv, vc: model values the observer assumes (default nominal theta, no friction).

    Raises:
        ValueError: wrong length, non-finite or non-positive gain, naming the argument.
    """

    name = "ndo"

    def __init__(
        self,
        model,
        *,
        L,
        velocity_cutoff=None,
        matched_torque_filter: bool = True,
        theta=None,
        vv=None,
        vc=None,
    ) -> None:
        super().__init__(model, theta=theta, vv=vv, vc=vc)
        self.L = gain_matrix("L", L, self.n)
        self.velocity_cutoff = velocity_cutoff_matrix(self.L, velocity_cutoff, self.n)
        self.matched_torque_filter = bool(matched_torque_filter)
        self._diff = PseudoDifferentiator(self.n, self.velocity_cutoff)
        self._I = np.eye(self.n)
        self._dt = None
        self.reset()

    def _tustin(self, dt: float) -> None:
        if dt != self._dt:
            half = 0.5 * dt * self.L
            inv = np.linalg.inv(self._I + half)
            self._Az = inv @ (self._I - half)
            self._Bz = inv @ half
            self._dt = dt

    def reset(self) -> None:
        self._diff.reset()
        self._started = False
        self._z = np.zeros(self.n)
        self._te = np.zeros(self.n)

    def step(self, y, tau_applied, dt) -> Estimate:
        y, tau, dt = self._inputs(y, tau_applied, dt)
        m, th = self.model, self.theta
        qd, _ = self._diff.step(y, dt)
        M = m.inertia(y, th)
        C = m.coriolis(y, qd, th)
        g = m.gravity(y, th)
        tf = self._friction(qd)
        s = C.T @ qd - g - tf
        p = self.L @ (M @ qd)
        if not self._started:  # first call: initialize, T_e_hat = 0
            self._started = True
            self._te = np.zeros(self.n)
            self._z = p + self._te
            qdd = np.zeros(self.n)
        else:
            if self.matched_torque_filter:
                tau = self._diff.torque(tau, dt)
            self._tustin(dt)
            self._z = self._Az @ self._z + self._Bz @ (2.0 * tau + s + self._s + p + self._p)
            self._te = self._z - p
            qdd = np.linalg.solve(M, tau - C @ qd - g - tf - self._te)
        self._s, self._p = s, p
        return self._estimate(y, qd, qdd, self._te)
