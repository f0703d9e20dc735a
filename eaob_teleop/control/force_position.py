"""EAOB force-position teleoperation without delay, thesis 4.3.2, (4.8)-(4.10).

Thesis dynamics (4.5)/(4.13): master ``M qdd + V qd + g = T_m + J_m^T f_h``, slave
``M qdd + V qd + g = T_s - J_s^T f_e``. In this package's sign (see :mod:`eaob_teleop.control`)
each side's observer estimates ``te`` with ``M qdd + ... = T_c - te``, so on the master
``J_m^T f_h_hat = -te_master`` and on the slave ``J_s^T f_e_hat = te_slave``.

Master (force controller with integral action and an inner position loop)::

    T_m = M(q_hat) a_m + V(q_hat, qd_hat) qd_hat + g(q_hat) - J_m^T f_h_hat        (4.8a)
    a_m = -K_v qd_hat + K_p (q_f - q_hat)                                           (4.9a)
    q_f = K_f J_m^T (f_h_hat - f_e_hat) + K_fi int_0^t J_m^T (f_h_hat - f_e_hat) dt   (4.9b)

Slave (PD position controller on the master's estimated motion)::

    T_s = M(q_hat) a_s + V qd_hat + g + J_s^T f_e_hat                                (4.8b)
    a_s = qdd_m_hat + K_v (qd_m_hat - qd_s_hat) + K_p (q_m_hat - q_s_hat)             (4.10)

``-J_m^T f_h_hat`` in (4.8a) cancels the operator's force in the master's dynamics, so the master
moves as ``qdd = a_m``: the operator acts only through the force error in ``q_f``. Likewise
``+J_s^T f_e_hat`` makes the slave a pure position servo, ``e'' + K_v e' + K_p e = 0``.

Gain names (the thesis' subscripts are garbled; mapped by position, see Findings): master
``Kf = 0.5`` (K_mf), ``Kfi = 1.4`` (K_mfi), ``Kv = 200`` (K_mv), ``Kp = 5000`` (K_mp); slave
``Kv = 40``, ``Kp = 400`` (thesis_4_3_4).

Task space. The thesis' EAOB estimates f_h, f_e in task space directly; the observers here
estimate joint torques, so ``J_m^T f_e_hat`` is formed from the slave's packet torque
``T_e_hat = J_s^T(q_s) f_e``: ``f_e_hat = (J_s J_s^T + lambda^2 I)^-1 J_s T_e_hat`` (damped least
squares at the packet's q_s, with the slave's model) and then ``J_m^T(q_m_hat) f_e_hat``
(``reflection="task"``, default). With identical kinematics and q_m = q_s this is T_e_hat
itself wherever J is not singular; at the planar arm's start pose (q = 0, J singular) the
component along the singular direction, which J^T f cannot produce anyway, is dropped.
``reflection="joint"`` uses T_e_hat as is (joint-space force reflection).

The integral in (4.9b) is a backward-Euler sum over the call times (the first call adds
nothing). Friction: (4.8) has none (EAOB estimates none); ``compensate_friction`` adds the
estimate's T_f_hat, which is zero for an observer without friction.

Findings: docs/findings/control.md#force_position
"""

from __future__ import annotations

import numpy as np

from ._common import BilateralLaw, RemoteSample, _choice, _number, fmt

__all__ = ["EaobForcePosition"]


class EaobForcePosition(BilateralLaw):
    """(4.8)-(4.10): master force controller (master) or PD position controller (slave).

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        Kv, Kp: (4.9a) K_mv, K_mp on the master, (4.10) K_sv, K_sp on the slave (1/s, 1/s^2).
        Kf, Kfi: (4.9b) K_mf (rad / N m) and K_mfi (rad / (N m s)); master only (required).
        remote_model: the other side's model, for J_s in the task-space reflection (default
            ``model``).
        reflection: ``"task"`` (default) or ``"joint"`` (see the module text).
        dls_damping: lambda of the damped least-squares force recovery (default 1e-3).
        compensate_friction: add T_f_hat (default True).
        delay_bounds, max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`;
            safe damping defaults to ``M(0) Kv``.

    Raises:
        ConfigError: a missing or invalid gain or option, naming its key.
    """

    name = "force_position"

    def __init__(self, model, side: str, Kv, Kp, Kf=None, Kfi=None, *, remote_model=None,
                 reflection: str = "task", dls_damping: float = 1e-3,
                 compensate_friction: bool = True, delay_bounds=None, max_age_s=None,
                 safe_damping=None, tau_max=None, prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        self.Kv = self._gain("Kv", Kv)
        self.Kp = self._gain("Kp", Kp)
        if self.is_master:
            self.Kf = self._gain("Kf", Kf)
            self.Kfi = self._gain("Kfi", Kfi)
        else:
            self.Kf = self.Kfi = None
        self.remote_model = model if remote_model is None else remote_model
        if self.remote_model.n != self.n:
            raise ValueError(f"remote_model: has n={self.remote_model.n}, model has n={self.n}")
        self.reflection = _choice("reflection", reflection, ("task", "joint"), prefix=prefix)
        self.dls_damping = _number("dls_damping", dls_damping, prefix=prefix, minimum=0.0)
        self.compensate_friction = bool(compensate_friction)
        self._finish()

    def default_safe_damping(self) -> np.ndarray:
        return self.model.inertia(np.zeros(self.n), self.model.theta_nominal) @ self.Kv

    def reset(self) -> None:
        self.integral = np.zeros(self.n)   # int_0^t J_m^T (f_h_hat - f_e_hat) dt of (4.9b)
        self._t_last = None

    def _no_remote(self, est, t: float) -> None:
        self._t_last = t  # no f_e_hat: the integral of (4.9b) holds still

    def stability_conditions(self) -> list[str]:
        # Theorem 4.1, condition 3: every gain bounded and positive definite
        out = []
        gains = {"Kv": self.Kv, "Kp": self.Kp}
        if self.is_master:
            gains.update(Kf=self.Kf, Kfi=self.Kfi)
        for k, G in gains.items():
            lam = float(np.linalg.eigvalsh(G)[0])
            if lam <= 0.0:
                out.append(f"Theorem 4.1 needs {k} positive definite; smallest eigenvalue "
                           f"{lam:.6g} (diag {fmt(np.diag(G))})")
        if self.t1max + self.t2max > 0.0:
            out.append(f"(4.8)-(4.10) are proven for an ideal channel (Theorem 4.1); delay bounds "
                       f"t1max={self.t1max:.6g} s, t2max={self.t2max:.6g} s give no guarantee")
        return out

    # --- helpers --------------------------------------------------------------------------
    def reflected_torque(self, q_local: np.ndarray, remote: RemoteSample) -> np.ndarray:
        """J_m^T(q_m) f_e_hat from the slave's packet (master side)."""
        if self.reflection == "joint":
            return np.asarray(remote.torque, dtype=float)
        Js = self.remote_model.jacobian(remote.q)
        lam2 = self.dls_damping ** 2
        A = Js @ Js.T + lam2 * np.eye(Js.shape[0])
        f_e = np.linalg.solve(A, Js @ remote.torque)          # damped least squares J_s^T f = T_e
        return self.model.jacobian(q_local).T @ f_e

    def _inverse_dynamics(self, est, a: np.ndarray) -> np.ndarray:
        # M(q_hat, theta_hat) a + V(q_hat, qd_hat) qd_hat + g(q_hat)
        tau = self.model.rnea(est.q, est.qd, a, est.theta)
        if self.compensate_friction:
            tau = tau + est.tf
        return tau

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        if self.is_master:
            Th = -est.te                                        # J_m^T f_h_hat (4.6a)
            err = Th - self.reflected_torque(est.q, remote)     # J_m^T (f_h_hat - f_e_hat)
            if self._t_last is not None and t > self._t_last:
                self.integral = self.integral + err * (t - self._t_last)
            self._t_last = t
            q_f = self.Kf @ err + self.Kfi @ self.integral                   # (4.9b)
            a = -self.Kv @ est.qd + self.Kp @ (q_f - est.q)                  # (4.9a)
            return self._inverse_dynamics(est, a) - Th                       # (4.8a)
        a = remote.qdd + self.Kv @ (remote.qd - est.qd) + self.Kp @ (remote.q - est.q)  # (4.10)
        return self._inverse_dynamics(est, a) + est.te                       # (4.8b)
