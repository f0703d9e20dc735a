"""Computed-torque (acceleration) control of a single arm, fed only by an observer's estimate.

    T_c = M(q_hat, theta_hat) (qdd_d + Kd (qd_d - qd_hat) + Kp (q_d - q_hat))
          + C(q_hat, qd_hat, theta_hat) qd_hat + g(q_hat, theta_hat) + T_f_hat      (3.39), (3.46), (5.12)

(3.39) is the planar arm's law (g = 0); (3.46) and (5.12) add g. T_f_hat is the estimate's
friction torque (3.18), vc_hat sign(qd_hat) + vv_hat qd_hat. T_e is not compensated (the thesis'
laws do not). Everything on the right-hand side comes from the
:class:`~eaob_teleop.estimation.base.Estimate` (theta_hat is the estimated theta, or the fixed
model values of an observer that does not estimate it): never the simulator's truth.

With the true model and exact estimates the closed loop is ``M (qdd - a) = -T_e``, i.e. in free
motion the tracking error obeys e'' + Kd e' + Kp e = 0 (e = q_d - q), which the tests check.
"""

from __future__ import annotations

import numpy as np

from ._common import torque_limit

__all__ = ["ComputedTorque", "gain"]


def gain(name: str, value, n: int) -> np.ndarray:
    """A controller gain as an (n, n) matrix: scalar -> s I, (n,) -> diag, (n, n) as given.

    Raises:
        ValueError: wrong shape, non-finite or negative diagonal; names ``name`` and the value.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise ValueError(f"{name}: expected a scalar, {n} values or an {n}x{n} matrix, got {np.asarray(value).tolist()!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite entry in {arr.tolist()!r}")
    if np.any(np.diag(arr) < 0):
        raise ValueError(f"{name}: negative gain in {np.asarray(value).tolist()!r}")
    return arr.copy()


class ComputedTorque:
    """The computed-torque law (3.39)/(3.46)/(5.12) with optional torque saturation.

    Args:
        model: the robot model the controller assumes (the observer's model).
        Kp, Kd: position and velocity gains (1/s^2, 1/s): scalar, (n,) diagonal or (n, n).
        tau_max: symmetric torque limit |T_c,i| <= tau_max_i (N m), scalar or (n,); None: none.
        compensate_friction: add T_f_hat (True, as the thesis).
    """

    def __init__(self, model, Kp, Kd, tau_max=None, compensate_friction: bool = True) -> None:
        self.model = model
        n = self.n = model.n
        self.Kp = gain("Kp", Kp, n)
        self.Kd = gain("Kd", Kd, n)
        self._diag = bool(np.count_nonzero(self.Kp - np.diag(np.diag(self.Kp))) == 0
                          and np.count_nonzero(self.Kd - np.diag(np.diag(self.Kd))) == 0)
        self._kp = np.diag(self.Kp).copy()
        self._kd = np.diag(self.Kd).copy()
        self.tau_max = torque_limit(tau_max, n)
        self.compensate_friction = bool(compensate_friction)
        self.saturated = np.zeros(n, dtype=bool)

    def command_acceleration(self, q_hat, qd_hat, q_d, qd_d, qdd_d) -> np.ndarray:
        """a = qdd_d + Kd (qd_d - qd_hat) + Kp (q_d - q_hat)."""
        if self._diag:
            return qdd_d + self._kd * (qd_d - qd_hat) + self._kp * (q_d - q_hat)
        return qdd_d + self.Kd @ (qd_d - qd_hat) + self.Kp @ (q_d - q_hat)

    def torque(self, est, q_d, qd_d, qdd_d) -> np.ndarray:
        """T_c from an :class:`~eaob_teleop.estimation.base.Estimate` and the desired (q, qd, qdd)."""
        a = self.command_acceleration(est.q, est.qd, q_d, qd_d, qdd_d)
        # M a + C qd + g in one call (the model's inverse dynamics at the estimate)
        tau = self.model.rnea(est.q, est.qd, a, est.theta)
        if self.compensate_friction:
            tau = tau + est.tf                                         # T_f_hat (3.18)
        if self.tau_max is not None:
            self.saturated = np.abs(tau) > self.tau_max
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        return tau

    __call__ = torque
