"""Seed 001 chapter 8: acceleration-based bilateral control on KFSO + DOB estimates.

What the seed states (chapter 8's introduction; its equations end at the KFSO, (8.1)-(8.8)):
a force-position bilateral acceleration control "decomposed into the common and differential
modes [21]: the force servoing is attained in the common mode and the position error is
regulated in the differential mode", sensorless, with the action/reaction torques estimated per
joint by a Kalman-filter state observer (:class:`~eaob_teleop.estimation.kfso.KFSO`, (8.1)-(8.8))
and a disturbance observer for the motor-model errors, and "a viscous term added for anchoring
the robots to the ground". Its ref. [21] is the Ohnishi/Katsura modal form, used here per joint
(each joint pair is one 1-DOF bilateral system):

    common mode:        x_c = q_m + q_s,   F_c = te_m + te_s          ->  F_c -> 0 (force servo)
    differential mode:  x_d = q_m - q_s                              ->  x_d -> 0 (position)
    a_c = -K_f F_c,    a_d = -(K_p x_d + K_v x_d')
    qdd_m^ref = (a_c + a_d) / 2 - D qd_m,    qdd_s^ref = (a_c - a_d) / 2 - D qd_s

F_c is the sum of the two reaction torques as the observers estimate them (sign of (3.9), see
:mod:`eaob_teleop.control`): te_m = -T_h, te_s = T_e, so F_c -> 0 is T_h = T_e. Remote values
(q, qd, te of the other side) come from the latest packet, so each side computes
``a = (-K_f (te + te_r) - K_p (q - q_r) - K_v (qd - qd_r)) / 2 - D qd``.

Acceleration to torque, the disturbance-observer form (the KFSO's external-torque state is the
disturbance the motor model does not explain)::

    T_c = J a + C(q_hat, qd_hat) qd_hat + g(q_hat) + T_f_hat + te_hat

``inertia="full"`` (default): J = M(q_hat, theta_hat), exact decoupling when te_hat = T_e (the
KFSO with its DOB on). ``inertia="diagonal"``: J = diag M(q_hat), the seed's per-motor inertia
J_m, exact when te_hat is the KFSO's lumped state without DOB (l = T_e + (M - diag M) qdd). For
one joint the two are the same.

This is (4.23) (:mod:`.four_channel`) with the modal factor 1/2 and the anchoring damping D.

Stability check: K_p, K_v > 0 (differential mode ``e'' + (K_v + D) e' + K_p e = 0``); D = 0 is
warned about (in contact with a spring k_e the common mode obeys
``x_c'' + D x_c' + (K_f k_e / 2) x_c = K_f T_h``: undamped without the anchoring term); with
delays, the delay margin of the coupling (:func:`~._common.delay_margin`, a = 1/2, d = D) against
the mean one-way delay (t1max + t2max) / 2.
"""

from __future__ import annotations

import numpy as np

from ._common import BilateralLaw, RemoteSample, _choice, delay_margin, fmt

__all__ = ["AccelerationBilateral"]


class AccelerationBilateral(BilateralLaw):
    """Seed 001 modal acceleration control for one side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        Kp, Kv: differential-mode PD (1/s^2, 1/s).
        Kf: common-mode force gain (1/(kg m^2): rad/s^2 per N m).
        D: viscous anchoring (1/s, default 0).
        inertia: ``"full"`` (default) or ``"diagonal"``.
        compensate_friction: add T_f_hat (default True).
        delay_bounds, max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`.

    Raises:
        ConfigError: an invalid gain or option, naming its key.
    """

    name = "acceleration_bilateral"

    def __init__(self, model, side: str, Kp, Kv, Kf, D=0.0, *, inertia: str = "full",
                 compensate_friction: bool = True, delay_bounds=None, max_age_s=None,
                 safe_damping=None, tau_max=None, prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        self.Kp = self._gain("Kp", Kp)
        self.Kv = self._gain("Kv", Kv)
        self.Kf = self._gain("Kf", Kf)
        self.D = self._gain("D", D)
        self.inertia = _choice("inertia", inertia, ("full", "diagonal"), prefix=prefix)
        self.compensate_friction = bool(compensate_friction)
        self._finish()

    def default_safe_damping(self) -> np.ndarray:
        M0 = self.model.inertia(np.zeros(self.n), self.model.theta_nominal)
        return M0 @ (0.5 * self.Kv + self.D)

    def stability_conditions(self) -> list[str]:
        out = []
        for k, G in (("Kp", self.Kp), ("Kv", self.Kv)):
            lam = float(np.linalg.eigvalsh(G)[0])
            if lam <= 0.0:
                out.append(f"differential mode needs {k} positive definite; smallest eigenvalue "
                           f"{lam:.6g}")
        d = np.diag(self.D)
        if np.any(d <= 0.0) and np.any(np.diag(self.Kf) > 0.0):
            out.append(f"D = {fmt(d)}: without the anchoring damping the common mode in contact "
                       f"with a spring k_e, x_c'' + (Kf k_e / 2) x_c = Kf T_h, is undamped "
                       f"(joints {(np.flatnonzero(d <= 0.0) + 1).tolist()})")
        T = 0.5 * (self.t1max + self.t2max)
        if T > 0.0 and not any(m.startswith("differential") for m in out):
            margins = np.array([delay_margin(p, v, dd, 0.5) for p, v, dd in
                                zip(np.diag(self.Kp), np.diag(self.Kv), d)])
            bad = margins <= T
            if np.any(bad):
                out.append(f"delay margin per joint {fmt(margins)} s on the mean one-way delay; "
                           f"(t1max + t2max) / 2 = {T:.6g} s reaches it on joints "
                           f"{(np.flatnonzero(bad) + 1).tolist()}")
        return out

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        a_c = -self.Kf @ (est.te + remote.torque)                           # common: force servo
        a_d = -(self.Kp @ (est.q - remote.q) + self.Kv @ (est.qd - remote.qd))  # differential
        a = 0.5 * (a_c + a_d) - self.D @ est.qd
        h = self.model.rnea(est.q, est.qd, np.zeros(self.n), est.theta)     # C qd + g
        M = self.model.inertia(est.q, est.theta)
        J = M if self.inertia == "full" else np.diag(np.diag(M))
        tau = J @ a + h + est.te
        if self.compensate_friction:
            tau = tau + est.tf
        return tau
