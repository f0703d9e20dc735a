"""IEAOB four-channel bilateral control without delay, thesis 4.4.2, (4.21)-(4.23).

Controllers chosen for perfect reproducibility [161]::

    C_1 = -C_4 = C_m = C_s = C_p(s),   C_2 = C_3 = C_5 = C_6 = C_f                 (4.21)
    C_p(s) = K_v s + K_p,   C_f = K_f                                            (4.22)

giving the acceleration references::

    qdd_m = -C_p(s) (q_m - q_s) - C_f (T_h_hat + T_e_hat)                          (4.23a)
    qdd_s =  C_p(s) (q_m - q_s) - C_f (T_h_hat + T_e_hat)                          (4.23b)

Sign. (4.23) adds the two forces: it is the action-reaction form of acceleration-based bilateral
control [161], where both forces are reaction torques taken away from their device. That is the
sign every observer here estimates (``M qdd + ... = T_c - te``, see :mod:`eaob_teleop.control`),
so "T_h_hat + T_e_hat" is ``te_master + te_slave`` = T_e - T_h in the thesis' (4.20) symbols
(T_h pushing along +q). The force servo drives it to zero, T_h = T_e; the master accelerates
along the operator's push (``-K_f (-T_h + T_e)``). Read with (4.20)'s +T_h literally the master
would accelerate against the operator.

Remote data come from the latest packet: q, qd of the other side and its ``te`` (``torque``).
Both sides then run the same formula, ``a = -K_v (qd - qd_r) - K_p (q - q_r) - K_f (te + te_r)``
(for the slave ``C_p (q_m - q_s) = -C_p (q_s - q_m)``).

Acceleration to torque ("the estimated disturbances are sent to the master and slave controllers
and are rejected perfectly"): the disturbance-observer form of acceleration control,

    T_c = M(q_hat, theta_hat) a + C(q_hat, qd_hat) qd_hat + g(q_hat) + T_f_hat + te_hat,

so that with exact estimates qdd = a on each device (``compensate_external=False`` leaves te_hat
out, letting the external torques act directly as well). ``gains="torque"`` reads K_p, K_v, K_f
as torque gains: ``T_c = a + C qd + g + T_f + te`` (M replaced by I), for gains published at
torque level.

Stability check. (4.23) is derived without delay: the differential mode obeys
``e'' + 2 K_v e' + 2 K_p e = 0`` (stable iff K_p, K_v > 0). With delays the check computes the
exact delay margin of the delayed PD coupling per joint (:func:`~._common.delay_margin`, a = 1,
d = D) and warns when the mean round-trip half ``(t1max + t2max) / 2`` reaches it.

The common mode x_c = q_m + q_s of (4.23) is undamped in contact (no term of (4.23) damps it),
so the check warns when ``D = 0``. ``D`` (default 0, i.e. the thesis) adds seed 001's viscous
"anchoring" ``-D qd`` to each side's acceleration; it is not part of (4.23).

Findings: docs/findings/control.md#four_channel
"""

from __future__ import annotations

import numpy as np

from ._common import BilateralLaw, RemoteSample, _choice, delay_margin, fmt

__all__ = ["IeaobFourChannel"]


class IeaobFourChannel(BilateralLaw):
    """(4.21)-(4.23) for one side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        Kp, Kv, Kf: (4.22) gains (1/s^2, 1/s, 1/(kg m^2) at acceleration level), shared by both
            sides as (4.21) makes them.
        gains: ``"acceleration"`` (default) or ``"torque"``.
        compensate_external: add te_hat to the torque (default True, DOB-style).
        compensate_friction: add T_f_hat (default True).
        D: viscous anchoring (1/s at acceleration level), not in (4.23); default 0.
        delay_bounds, max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`.

    Raises:
        ConfigError: an invalid gain or option, naming its key.
    """

    name = "four_channel"

    def __init__(self, model, side: str, Kp, Kv, Kf, *, gains: str = "acceleration",
                 compensate_external: bool = True, compensate_friction: bool = True,
                 D=0.0, delay_bounds=None, max_age_s=None, safe_damping=None, tau_max=None,
                 prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        self.Kp = self._gain("Kp", Kp)
        self.Kv = self._gain("Kv", Kv)
        self.Kf = self._gain("Kf", Kf)
        self.D = self._gain("D", D)
        self.gains = _choice("gains", gains, ("acceleration", "torque"), prefix=prefix)
        self.compensate_external = bool(compensate_external)
        self.compensate_friction = bool(compensate_friction)
        self._finish()

    def _M0(self) -> np.ndarray:
        return self.model.inertia(np.zeros(self.n), self.model.theta_nominal)

    def default_safe_damping(self) -> np.ndarray:
        return self._M0() @ self.Kv if self.gains == "acceleration" else self.Kv.copy()

    def stability_conditions(self) -> list[str]:
        out = []
        for k, G in (("Kp", self.Kp), ("Kv", self.Kv)):
            lam = float(np.linalg.eigvalsh(G)[0])
            if lam <= 0.0:
                out.append(f"(4.22)-(4.23): C_p = Kv s + Kp needs {k} positive definite (the "
                           f"differential mode e'' + 2 Kv e' + 2 Kp e = 0); smallest eigenvalue "
                           f"{lam:.6g}")
        d = np.diag(self.D).copy()
        if np.any(d <= 0.0) and np.any(np.diag(self.Kf) > 0.0):
            out.append(f"D = {fmt(d)}: in contact with a spring k_e the common mode of (4.23), "
                       f"x_c'' + D x_c' + Kf k_e x_c = 2 Kf T_h, is undamped (joints "
                       f"{(np.flatnonzero(d <= 0.0) + 1).tolist()}; marginal, any estimation lag "
                       f"can make the slave bounce)")
        T = 0.5 * (self.t1max + self.t2max)
        if T > 0.0 and not any(m.startswith("(4.22)") for m in out):
            kp, kv = np.diag(self.Kp).copy(), np.diag(self.Kv).copy()
            if self.gains == "torque":                        # acceleration-equivalent per joint
                m = np.diag(self._M0())
                kp, kv, d = kp / m, kv / m, d / m
            margins = np.array([delay_margin(p, v, dd, 1.0) for p, v, dd in zip(kp, kv, d)])
            bad = margins <= T
            if np.any(bad):
                out.append(f"(4.23) is derived without delay; the delayed PD coupling's delay "
                           f"margin per joint is {fmt(margins)} s on the mean one-way delay, and "
                           f"(t1max + t2max) / 2 = {T:.6g} s reaches it on joints "
                           f"{(np.flatnonzero(bad) + 1).tolist()}")
        return out

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        # (4.23a) on the master, (4.23b) on the slave: the same formula from each side's view
        a = (-self.Kv @ (est.qd - remote.qd) - self.Kp @ (est.q - remote.q)
             - self.Kf @ (est.te + remote.torque) - self.D @ est.qd)
        if self.gains == "acceleration":
            tau = self.model.rnea(est.q, est.qd, a, est.theta)        # M a + C qd + g
        else:
            tau = a + self.model.rnea(est.q, est.qd, np.zeros(self.n), est.theta)
        if self.compensate_friction:
            tau = tau + est.tf
        if self.compensate_external:
            tau = tau + est.te
        return tau
