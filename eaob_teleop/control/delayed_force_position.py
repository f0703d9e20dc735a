"""IEAOB teleoperation under time-varying delay, thesis 4.5.2, (4.27), and the variants that run.

Thesis dynamics (4.24): master ``M qdd + V qd + g + T_f = T_m + T_h``, slave
``M qdd + V qd + g + T_f = T_s - T_e``. The printed law, all signals estimates::

    T_m(t) = -K_m qd_m(t) - P_m (q_m(t) - q_s(t - t2(t))) + g_m(q_m(t))
             - [sgn(qd_m(t)) + eps] ||T_h(t) - T_e(t - t2(t))||^2 - T_h(t)           (4.27a)
    T_s(t) = -K_s qd_s(t) - P_s (q_s(t) - q_m(t - t1(t))) + g_s(q_s(t)) + T_e(t)       (4.27b)

with ``K_m - (t1max + t2max) I`` and ``K_s - (t1max + t2max) I`` positive definite (Theorem 4.2).
In this package's sign (see :mod:`eaob_teleop.control`) T_h_hat = -te on the master, T_e_hat =
te on the slave, and the packet's ``torque`` is the sender's te, so T_e_hat(t - t2) is the
master's ``remote.torque``. "Delayed" values are the latest packet's (``remote.q`` is
q_s(t - t2(t)) with t2(t) the packet's age), never the true remote state.

Variants (the delayed P+d law of [162] is the common core)::

    T_m = -K_m qd_m - P_m (q_m - q_s(t - t2)) + g_m + [T_f,m] [- T_e(t - t2)]
    T_s = -K_s qd_s - P_s (q_s - q_m(t - t1)) + g_s + [T_f,s] [+ T_e(t)]

- ``"pd"`` (default): [162]'s P+d with the thesis' estimated gravity and friction compensation
  (4.5: "the friction ... is estimated by the IEAOB, and then used into master or slave
  controller design"); no T_e terms. Force feedback is the P coupling itself: in a static
  contact P_s (q_m - q_s) = T_e on the slave and P_m (q_m - q_s) = T_h on the master, so
  T_h = T_e for P_m = P_s.
- ``"pd_reflection"``: explicit force reflection, the master adds ``-T_e_hat(t - t2)`` from the
  packet and the slave adds its own ``+T_e_hat(t)`` as (4.27b) does (a force-position
  architecture: the slave becomes a position servo through the wall, the master gets the force).
- ``"printed"``: (4.27) as printed (no friction compensation, brake term, -T_h_hat).

Why ``"pd"`` is the default: the printed brake term ``[sgn(qd_m) + eps] ||T_h - T_e||^2`` holds a
force-source master still, so the slave never moves.

Before the first packet every variant outputs the safe ``g(q_hat) - K qd_hat``.

Stability checks (warnings). (a) Theorem 4.2: ``K - (t1max + t2max) I`` positive definite (as
printed; in the thesis' units). (b) A sampled-data bound that is not in the thesis: with the
velocity estimate one sample old, the damping loop of the lightest inertia mode is
``qd_{k+1} = qd_k - a qd_{k-1}``, ``a = K dt / lambda_min(M)``, stable only for ``a < 1`` (two
samples old: a < 0.618). ``velocity_delay_steps = 1`` puts that one-sample lag into the law (the
computational delay of a discrete controller).

Findings: docs/findings/control.md#delayed_force_position
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from ..errors import ConfigError
from ._common import BilateralLaw, RemoteSample, _choice, _number, fmt, min_inertia_eigenvalue

__all__ = ["DelayedForcePosition", "VARIANTS"]

#: the variants, default first
VARIANTS = ("pd", "pd_reflection", "printed")


class DelayedForcePosition(BilateralLaw):
    """(4.27) and its P+d readings for one side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        K: velocity gain K_m (master) / K_s (slave), N m s / rad.
        P: position gain P_m / P_s, N m / rad.
        variant: ``"pd"`` (default), ``"pd_reflection"`` or ``"printed"``.
        eps: the printed law's small positive eps (value not given in the thesis; 1e-3).
        compensate_friction: add T_f_hat in the P+d variants (default True; the printed law has
            none).
        reflection_gain: scale of the master's ``-T_e_hat(t - t2)`` in ``"pd_reflection"`` (1).
        dt: the control period for the sampled-data check (default 1e-3 s).
        velocity_delay_steps: samples of computational delay on the velocity estimate that the
            damping ``-K qd_hat`` (and the friction compensation, the brake's sgn) reads: 0
            (default, DESIGN's causal order) or d >= 1, the estimate of d samples earlier (zero
            before there is one). Models a controller that computes torque k from the
            observer output of sample k - d; the sampled-data check below uses it.
        delay_bounds: (t1max, t2max) etc., see :func:`~._common.parse_delay_bounds`.
        max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`; the safe damping
            defaults to K.

    Raises:
        ConfigError: an invalid gain or option; keys ``Km``/``Pm`` on the master, ``Ks``/``Ps``
            on the slave.
    """

    name = "delayed_force_position"

    def __init__(self, model, side: str, K, P, *, variant: str = "pd", eps: float = 1e-3,
                 compensate_friction: bool = True, reflection_gain: float = 1.0,
                 dt: float = 1e-3, velocity_delay_steps: int = 0, delay_bounds=None,
                 max_age_s=None, safe_damping=None,
                 tau_max=None, prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        s = "m" if self.is_master else "s"
        self.K = self._gain(f"K{s}", K)
        self.P = self._gain(f"P{s}", P)
        self._neg_K = -self.K                 # -K of (4.27)'s -K qd (negation is exact)
        self.variant = _choice("variant", variant, VARIANTS, prefix=prefix)
        self.eps = _number("eps", eps, prefix=prefix, minimum=0.0)
        self.compensate_friction = bool(compensate_friction)
        self.reflection_gain = _number("reflection_gain", reflection_gain, prefix=prefix)
        self.dt = _number("dt", dt, prefix=prefix, minimum=0.0, strict=True)
        d = _number("velocity_delay_steps", velocity_delay_steps, prefix=prefix, minimum=0.0)
        if d != int(d):
            raise ConfigError(f"{prefix}velocity_delay_steps", "expected an integer >= 0", d)
        self.velocity_delay_steps = int(d)
        self._finish()

    def reset(self) -> None:
        d = getattr(self, "velocity_delay_steps", 0)
        self._qd_hist = deque([np.zeros(self.n)] * d, maxlen=d) if d else None

    def default_safe_damping(self) -> np.ndarray:
        return self.K.copy()

    def stability_conditions(self) -> list[str]:
        out = []
        tsum = self.t1max + self.t2max
        name = "Km" if self.is_master else "Ks"
        lam = float(np.linalg.eigvalsh(self.K - tsum * np.eye(self.n))[0])
        if lam <= 0.0:
            out.append(f"Theorem 4.2 needs {name} - (t1max + t2max) I positive definite: {name} = "
                       f"{fmt(np.diag(self.K))}, t1max + t2max = {self.t1max:.6g} + "
                       f"{self.t2max:.6g} = {tsum:.6g} s, smallest eigenvalue {lam:.6g}")
        m_min, q_at = min_inertia_eigenvalue(self.model)
        k_max = float(np.linalg.eigvalsh(self.K)[-1])
        a = k_max * self.dt / m_min
        if a >= 1.0:
            out.append(f"sampled-data damping bound (not in the thesis): {name} dt / lambda_min(M) "
                       f"= {k_max:.6g} * {self.dt:.6g} / {m_min:.6g} = {a:.4g} >= 1 (lambda_min at "
                       f"q = {fmt(q_at)}); with a velocity estimate one sample old the damping "
                       f"loop qd_k+1 = qd_k - a qd_k-1 is unstable (velocity_delay_steps = "
                       f"{self.velocity_delay_steps})")
        return out

    def torque(self, est, remote: RemoteSample | None, t: float) -> np.ndarray:
        if self._qd_hist is not None:                 # computational delay on qd_hat
            old = self._qd_hist[0]
            self._qd_hist.append(np.array(est.qd, dtype=float))
            est = replace(est, qd=old, tf=est.vc * np.sign(old) + est.vv * old)
        return BilateralLaw.torque(self, est, remote, t)

    __call__ = torque

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        # (4.27a/b) P+d: -K qd - P (q - q_r) + g. ndarray.dot is matmul's cblas_dgemv call for a
        # C-contiguous (n, n) gain and an (n,) vector (the same bits, less dispatch), and the
        # in-place -= / += are the same IEEE operations on the new array as (a - b) + c
        tau = self._neg_K.dot(est.qd)
        tau -= self.P.dot(est.q - remote.q)
        tau += self.model.gravity(est.q, est.theta)
        if self.variant == "printed":
            if self.is_master:
                Th = -est.te                                                  # T_h_hat(t)
                F = Th - remote.torque                                        # T_h - T_e(t - t2)
                tau = tau - (np.sign(est.qd) + self.eps) * float(F @ F) - Th   # (4.27a)
            else:
                tau = tau + est.te                                            # (4.27b)
            return tau
        if self.compensate_friction:
            tau += est.tf
        if self.variant == "pd_reflection":
            if self.is_master:
                tau = tau - self.reflection_gain * remote.torque              # -T_e_hat(t - t2)
            else:
                tau = tau + est.te                                            # +T_e_hat(t), (4.27b)
        return tau
