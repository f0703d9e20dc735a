"""Nicosia observer, thesis 3.7.2.2 (3.35)-(3.36) (Nicosia & Tomei, ref. [10] of the thesis).

Continuous law, with X1 = q, X2 = qd, e = X1 - X1_hat:

    X1_hat' = X2_hat + K1 e                                              (3.35a)
    X2_hat' = M^-1 (-V X2_hat - g_hat + T_c - T_f_hat + K2 e)            (3.35b)

(3.35b) as printed is for the horizontal 2-DOF arm (3.28); ``- g_hat`` (the assumed model's
gravity at X1_hat) is added so the law holds for models with gravity, and is zero for the planar
arm. M, V, g, T_f_hat (3.18) are evaluated at (X1_hat, X2_hat) with the assumed theta, vv, vc.

Sign of T_e. Subtracting (3.35b) from the plant (3.9), M X2' = -V X2 - g + T_c - T_f - T_e, gives
for the error, at equilibrium, K2 e = -T_e (to first order in the velocity error). The printed
(3.36) ``T_e_hat = K2 (X1 - X1_hat)`` therefore estimates the torque the environment *applies*
(the opposite sign of (3.9)). With the thesis' own convention (T_e taken away), this module reports

    T_e_hat = -K2 e                                                       (3.36), sign of (3.9)

so a constant external load T_e = +0.5 N m is estimated as +0.5.

Discretization (at the step's dt, "current estimator" form of Franklin, Powell & Workman,
Digital Control of Dynamic Systems, 3rd ed., sec. 8.2): the prediction integrates (3.35) without
the output injection over the last interval with the acceleration frozen at its start (the exact
ZOH of the double integrator, a second-order Taylor step),

    a     = M^-1 (T_c - V X2_hat - g_hat - T_f_hat)
    X2^-  = X2_hat + dt a,          X1^- = X1_hat + dt X2_hat + dt^2 / 2 a,

then the injection is applied with the new measurement y_k, e_k = y_k - X1^- (the innovation):

    X1_hat = X1^- + dt K1 e_k,      X2_hat = X2^- + dt M^-1 K2 e_k,       T_e_hat = -K2 e_k.

For a constant T_e the discrete fixed point satisfies K2 e_k = -T_e exactly (velocity equation),
so the discretization adds no steady-state bias. The law itself has one: at equilibrium the
velocity estimate is off by K1 e and the position estimate by e, so T_e_hat is biased by the
model's velocity and position sensitivities times those errors, e.g. vv K1 K2^-1 T_e for viscous
friction (3.2e-3 N m for T_e = 1, K1 = 20, K2 = 500, vv = 0.08) and dg/dq K2^-1 T_e for gravity. The error dynamics of the 1-DOF case have the
characteristic polynomial z^2 - (2 - K1 dt - k2 dt^2) z + (1 - K1 dt), k2 = K2 / M: stable for
K1 dt < 2 and k2 dt^2 < 4 - 2 K1 dt (e.g. thesis 3.8.2: K1 = 10, K2 = 50, M = 5e-3, dt = 1 ms
gives k2 dt^2 = 0.01).
"""

from __future__ import annotations

import numpy as np

from ._common import BaselineObserver, gain_matrix
from .base import Estimate

__all__ = ["NicosiaObserver"]


class NicosiaObserver(BaselineObserver):
    """Nicosia observer (3.35)-(3.36) with the T_e sign of (3.9).

    Args:
        model: the robot model (:class:`~eaob_teleop.models.base.RobotModel`).
        K1: position-error gain (1/s): scalar, n per-joint values or an n x n SPD matrix.
        K2: torque gain (N m / rad), same forms.
        theta, vv, vc: model values the observer assumes (default ``model.theta_nominal``,
            zero friction).

    Raises:
        ValueError: a gain or model value of the wrong length, non-finite or not positive
            (definite); the message names the argument.
    """

    name = "nicosia"

    def __init__(self, model, *, K1, K2, theta=None, vv=None, vc=None) -> None:
        super().__init__(model, theta=theta, vv=vv, vc=vc)
        self.K1 = gain_matrix("K1", K1, self.n)
        self.K2 = gain_matrix("K2", K2, self.n)
        self.reset()

    def reset(self) -> None:
        self._x1 = None
        self._x2 = np.zeros(self.n)

    def step(self, y, tau_applied, dt) -> Estimate:
        y, tau, dt = self._inputs(y, tau_applied, dt)
        n = self.n
        if self._x1 is None:  # first call: initialize from the measurement
            self._x1 = y.copy()
            self._x2 = np.zeros(n)
            return self._estimate(self._x1, self._x2, np.zeros(n), np.zeros(n))
        m, th = self.model, self.theta
        x1, x2 = self._x1, self._x2
        M = m.inertia(x1, th)
        Minv = np.linalg.inv(M)
        h = m.coriolis(x1, x2, th) @ x2 + m.gravity(x1, th) + self._friction(x2)
        # prediction over [k-1, k] with the torque applied during it, (3.35) without injection
        a = Minv @ (tau - h)
        x2p = x2 + dt * a
        x1p = x1 + dt * x2 + (0.5 * dt * dt) * a
        # correction with y_k
        e = y - x1p
        K2e = self.K2 @ e
        self._x1 = x1p + dt * (self.K1 @ e)
        self._x2 = x2p + dt * (Minv @ K2e)
        te = -K2e  # (3.36) with the sign of (3.9)
        qdd = a + Minv @ K2e  # X2_hat' of (3.35b) = M^-1 (T_c - h - T_e_hat)
        return self._estimate(self._x1, self._x2, qdd, te, innovation=e)
