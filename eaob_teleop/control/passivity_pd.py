"""Seed 001 chapter 7: delayed PD + passivity dissipation, with the FIR pre-filter (7.9) and the
cascade PD of 6.2.

Both sides run the same law on their own state and the other side's delivered data (gravity is
pre-compensated, (7.1)); for side 1 with the remote side 2::

    tau_1 = -K_d (qd_1 - qd_2(t - dt_2)) - K_p (q_1 - q_2(t - dt_2)) - (K_diss + P) qd_1    (7.6)

    K_diss >= [sin(w (dt_1 + dt_2)) / (2 w)]^2 K_p K_diss^-1 K_p   for all w              (7.7)
    K_diss = tau_rt / 2 K_p,   tau_rt >= dt_1 + dt_2                                       (7.8)

Since sup_w [sin(w tau) / (2 w)]^2 = (tau / 2)^2 (w -> 0), (7.7) is the matrix inequality
``K_diss - (tau/2)^2 K_p K_diss^-1 K_p >= 0`` with ``tau = t1max + t2max``; (7.8) meets it with
equality for scalars. The seed assumes a constant delay; the check uses the bounds given.

Pre-filter of the target (the remote position), one call = one sample::

    x_f(t) = (1 - k) (x_d(t-1) + x_d(t-2) + x_d(t-3)) / 3 + k x_d(t),   k = 0.9            (7.9)

(the first sample fills the history; a repeated call at the same ``t`` does not advance it).

Forms:

- ``form="direct"``: (7.6) at torque level, ``T_c = g(q_hat) + tau_1`` with x_f in place of
  q_2(t - dt_2); K_p in N m/rad, K_d and K_diss in N m s/rad.
- ``form="cascade"`` (default, the seed's implementation, 6.2): an outer P position loop with
  velocity feed-forward and an inner velocity loop, each output saturable, converted to torque
  through the inertia and plus gravity::

      v_ref = sat_v(K~_p (x_f - q_hat) + qd_2(t - dt_2))        (velocity feed-forward)
      a     = sat_a(K~_v (v_ref - qd_hat)) - (K_diss + P) qd_hat
      T_c   = sat_tau(M(q_hat) a + g(q_hat))

  with K~_v = K_d = 2 D w0 and K~_p = K_p / K_d = w0 / (2 D) (6.2), so unsaturated
  ``a = K_p (x_f - q) + K_d (qd_2 - qd) - (K_diss + P) qd``: (7.6) at acceleration level, gains
  in 1/s^2 and 1/s. The seed's "K_diss = tau_rt / 2 (K_p K_d)" for the cascade is read as
  tau_rt / 2 times the cascade's position gain K~_p K~_v = K_p, i.e. (7.8) again.

The seed ran this in the Delta robots' Cartesian space (fk and the Jacobian around the law);
here it runs in joint space. ``from_bandwidth(w0, D)`` builds K_p = w0^2, K_d = 2 D w0.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ._common import BilateralLaw, RemoteSample, _choice, _number, fmt

__all__ = ["PassivityPD", "FirPrefilter"]


class FirPrefilter:
    """(7.9): ``x_f = (1 - k) mean(x(t-1), x(t-2), x(t-3)) + k x(t)`` per sample."""

    def __init__(self, k: float = 0.9) -> None:
        self.k = float(k)
        self.reset()

    def reset(self) -> None:
        self._hist = None      # the last three raw samples, newest first
        self._t = None
        self._out = None

    def __call__(self, x: np.ndarray, t: float | None = None) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if t is not None and self._t is not None and t <= self._t and self._out is not None:
            return self._out                     # same sample again: no advance
        if self._hist is None:
            self._hist = [x.copy(), x.copy(), x.copy()]
        mean = (self._hist[0] + self._hist[1] + self._hist[2]) / 3.0
        out = (1.0 - self.k) * mean + self.k * x                          # (7.9)
        self._hist = [x.copy(), self._hist[0], self._hist[1]]
        self._t = t
        self._out = out
        return out


def _limit(name, value, n, prefix):
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"{prefix}.{name}" if prefix else name,
                          f"expected a scalar or {n} finite values > 0", value)
    return arr


class PassivityPD(BilateralLaw):
    """Seed 001 (7.6)-(7.9) with the cascade PD of 6.2, for either side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"`` (the law is symmetric).
        Kp, Kd: (7.6) gains (torque level for ``direct``, acceleration level for ``cascade``).
        Kdiss: dissipation gain; None: (7.8) with ``tau_rt``.
        P: additional damping of (7.6) (the seed uses 0).
        form: ``"cascade"`` (default) or ``"direct"``.
        prefilter: apply (7.9) to the remote position (default True); ``prefilter_k`` its k (0.9).
        tau_rt: round-trip bound of (7.8); None: t1max + t2max if delay bounds are given, else the
            seed's 0.006 s.
        v_max, a_max: saturation of the cascade's velocity reference and acceleration (None: off);
            ``tau_max`` limits the torque (base class).
        delay_bounds, max_age_s, safe_damping, prefix: see :class:`BilateralLaw`.

    Raises:
        ConfigError: an invalid gain or option, naming its key.
    """

    name = "passivity_pd"

    def __init__(self, model, side: str, Kp, Kd, Kdiss=None, P=0.0, *, form: str = "cascade",
                 prefilter: bool = True, prefilter_k: float = 0.9, tau_rt=None, v_max=None,
                 a_max=None, delay_bounds=None, max_age_s=None, safe_damping=None, tau_max=None,
                 prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        n = self.n
        self.Kp = self._gain("Kp", Kp)
        self.Kd = self._gain("Kd", Kd)
        self.P = self._gain("P", P)
        self.form = _choice("form", form, ("cascade", "direct"), prefix=prefix)
        if tau_rt is None:
            tsum = self.t1max + self.t2max
            tau_rt = tsum if tsum > 0.0 else 0.006
        self.tau_rt = _number("tau_rt", tau_rt, prefix=prefix, minimum=0.0)
        self.Kdiss = (0.5 * self.tau_rt * self.Kp if Kdiss is None          # (7.8)
                      else self._gain("Kdiss", Kdiss))
        k = _number("prefilter_k", prefilter_k, prefix=prefix, minimum=0.0)
        if k > 1.0:
            raise ConfigError(f"{prefix}.prefilter_k" if prefix else "prefilter_k",
                              "must be in [0, 1]", prefilter_k)
        self.prefilter = FirPrefilter(k) if prefilter else None
        self.v_max = _limit("v_max", v_max, n, prefix)
        self.a_max = _limit("a_max", a_max, n, prefix)
        if self.form == "cascade":
            kd = np.diag(self.Kd)
            if np.any(kd <= 0.0):
                raise ConfigError(f"{prefix}.Kd" if prefix else "Kd",
                                  "the cascade form needs Kd > 0 (K~p = Kp / Kd)", Kd)
            self.Kv_c = self.Kd.copy()                                 # K~_v = K_d      (6.2)
            self.Kp_c = np.linalg.solve(self.Kd, self.Kp)              # K~_p = K_p / K_d (6.2)
        self._finish()

    @classmethod
    def from_bandwidth(cls, model, side: str, w0, D, **kwargs) -> "PassivityPD":
        """(6.2): K_p = w0^2, K_d = 2 D w0 (so K~_v = 2 D w0, K~_p = w0 / (2 D))."""
        w0 = np.asarray(w0, dtype=float)
        D = np.asarray(D, dtype=float)
        return cls(model, side, Kp=w0 ** 2, Kd=2.0 * D * w0, **kwargs)

    def default_safe_damping(self) -> np.ndarray:
        B = self.Kd + self.Kdiss + self.P
        if self.form == "cascade":
            return self.model.inertia(np.zeros(self.n), self.model.theta_nominal) @ B
        return B

    def reset(self) -> None:
        if getattr(self, "prefilter", None) is not None:
            self.prefilter.reset()

    def stability_conditions(self) -> list[str]:
        tau = self.t1max + self.t2max
        src = "t1max + t2max"
        if tau <= 0.0:
            tau, src = self.tau_rt, "tau_rt"
        lam_d = float(np.linalg.eigvalsh(self.Kdiss)[0])
        if lam_d <= 0.0:
            if np.any(np.diag(self.Kp) > 0) and tau > 0:
                return [f"(7.7) needs Kdiss > 0 with Kp = {fmt(np.diag(self.Kp))} and "
                        f"{src} = {tau:.6g} s; Kdiss = {fmt(np.diag(self.Kdiss))}"]
            return []
        S = self.Kdiss - (0.5 * tau) ** 2 * self.Kp @ np.linalg.solve(self.Kdiss, self.Kp)  # (7.7)
        lam = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])
        if lam < -1e-12 * max(1.0, float(np.abs(self.Kdiss).max())):
            need = 0.5 * tau * np.diag(self.Kp)
            return [f"(7.7) violated: Kdiss - ({src}/2)^2 Kp Kdiss^-1 Kp has eigenvalue {lam:.6g} "
                    f"< 0 (Kdiss = {fmt(np.diag(self.Kdiss))}, Kp = {fmt(np.diag(self.Kp))}, "
                    f"{src} = {tau:.6g} s; (7.8) gives Kdiss = {fmt(need)})"]
        return []

    def target(self, remote: RemoteSample, t: float) -> np.ndarray:
        """The (pre-filtered) remote position x_f."""
        return remote.q if self.prefilter is None else self.prefilter(remote.q, t)

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        x_f = self.target(remote, t)
        g = self.model.gravity(est.q, est.theta)
        damp = (self.Kdiss + self.P) @ est.qd
        if self.form == "direct":                                               # (7.6)
            return g - self.Kd @ (est.qd - remote.qd) - self.Kp @ (est.q - x_f) - damp
        v_ref = self.Kp_c @ (x_f - est.q) + remote.qd             # position loop + velocity ff
        if self.v_max is not None:
            v_ref = np.clip(v_ref, -self.v_max, self.v_max)
        a = self.Kv_c @ (v_ref - est.qd)                          # velocity loop (6.2)
        if self.a_max is not None:
            a = np.clip(a, -self.a_max, self.a_max)
        a = a - damp                                              # dissipation (7.6)
        return self.model.inertia(est.q, est.theta) @ a + g
