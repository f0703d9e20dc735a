"""Contact-aware process noise for the IEAOB's T_e states.

Why (see README "Identifiability"): with the thesis' fixed Q (0.5 on a random-walk T_e), the
T_e state absorbs every model error in free motion, so theta and the friction coefficients
never become identifiable. The thesis itself (3.8.2.1) suggests "a low value of Q ... increase
it momentarily when an object is contacted". This module decides *when*, from the observer's
own signals only (never the simulator's truth):

- the per-joint normalized innovation e_i^2 / S_ii, smoothed by an exponential moving average
  (time constant ``nis_tau_s``); a sustained value above ``nis_threshold`` means the model in
  free motion no longer explains the measurements: something is pushing;
- the T_e estimate itself: once in contact, the joint stays in contact while |T_e_i| exceeds
  ``te_threshold_i``; it returns to free motion after |T_e_i| stayed below it for ``hold_s``.

While a joint is in contact its T_e chain uses ``q_te_contact`` and the parameter states'
process noise is multiplied by ``param_q_scale_contact`` (0 freezes learning of theta and
friction while the contact force would otherwise be mistaken for model error). In free motion
its T_e chain uses ``q_te_free``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .covariance import as_vector

__all__ = ["ContactAwareQ"]

_KEYS = {
    "enabled", "q_te_free", "q_te_contact", "param_q_scale_contact", "nis_threshold",
    "nis_tau_s", "te_threshold", "hold_s", "min_contact_s",
}


@dataclass
class ContactAwareQ:
    """Switch the T_e process noise between free motion and contact, per joint.

    Attributes:
        n: joints; order: IEAOB order N (length of each joint's T_e chain).
        q_te_free, q_te_contact: process noise of the T_e chain, (N*n,) in state order
            (T_e for all joints, then T_e' for all joints, ...); scalars broadcast.
        param_q_scale_contact: factor on the theta/friction Q while any joint is in contact.
        nis_threshold: threshold on the smoothed per-joint normalized innovation.
        nis_tau_s: time constant of that smoothing (s).
        te_threshold: |T_e_i| above which a joint in contact stays in contact, (n,).
        hold_s: time |T_e_i| must stay below threshold before leaving contact (s).
        min_contact_s: a contact, once declared, lasts at least this long (s).
    """

    n: int
    order: int
    q_te_free: np.ndarray
    q_te_contact: np.ndarray
    param_q_scale_contact: float = 0.0
    nis_threshold: float = 9.0
    nis_tau_s: float = 0.02
    te_threshold: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hold_s: float = 0.05
    min_contact_s: float = 0.05

    def __post_init__(self) -> None:
        size = self.n * self.order
        self.q_te_free = as_vector("contact.q_te_free", self.q_te_free, size)
        self.q_te_contact = as_vector("contact.q_te_contact", self.q_te_contact, size)
        self.te_threshold = as_vector("contact.te_threshold", self.te_threshold, self.n)
        for key in ("q_te_free", "q_te_contact", "te_threshold"):
            if np.any(getattr(self, key) < 0):
                raise ValueError(f"contact.{key}: negative entry in {getattr(self, key).tolist()}")
        for key in ("param_q_scale_contact", "nis_threshold", "nis_tau_s", "hold_s", "min_contact_s"):
            v = float(getattr(self, key))
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"contact.{key}: must be finite and >= 0, got {v!r}")
            setattr(self, key, v)
        self.reset()

    @classmethod
    def from_config(cls, n: int, order: int, cfg: dict) -> "ContactAwareQ | None":
        """Build from a scenario/parameter dict; ``None`` or ``enabled: false`` -> None."""
        if cfg is None:
            return None
        unknown = set(cfg) - _KEYS
        if unknown:
            raise ValueError(f"contact: unknown key(s) {sorted(unknown)}; known: {sorted(_KEYS)}")
        cfg = dict(cfg)
        if not cfg.pop("enabled", True):
            return None
        missing = {"q_te_free", "q_te_contact", "te_threshold"} - set(cfg)
        if missing:
            raise ValueError(f"contact: missing key(s) {sorted(missing)}")
        return cls(n=n, order=order, **cfg)

    def reset(self) -> None:
        self.in_contact = np.zeros(self.n, dtype=bool)
        self._nis_avg = np.zeros(self.n)
        self._below_s = np.zeros(self.n)
        self._since_s = np.zeros(self.n)

    def update(self, innovation: np.ndarray, S_diag: np.ndarray, te: np.ndarray, dt: float) -> None:
        """Feed one step's innovation, its predicted variance and the T_e estimate."""
        alpha = 1.0 - math.exp(-dt / self.nis_tau_s) if self.nis_tau_s > 0 else 1.0
        nis = innovation * innovation / S_diag
        self._nis_avg += alpha * (nis - self._nis_avg)
        above = np.abs(te) > self.te_threshold
        for i in range(self.n):
            if not self.in_contact[i]:
                if self._nis_avg[i] > self.nis_threshold:
                    self.in_contact[i] = True
                    self._below_s[i] = 0.0
                    self._since_s[i] = 0.0
            else:
                self._since_s[i] += dt
                self._below_s[i] = 0.0 if above[i] else self._below_s[i] + dt
                if self._below_s[i] >= self.hold_s and self._since_s[i] >= self.min_contact_s:
                    self.in_contact[i] = False

    def te_q(self) -> np.ndarray:
        """Current process noise of the T_e chain (N*n,), in state order."""
        mask = np.tile(self.in_contact, self.order)
        return np.where(mask, self.q_te_contact, self.q_te_free)

    def param_scale(self) -> float:
        return self.param_q_scale_contact if self.in_contact.any() else 1.0
