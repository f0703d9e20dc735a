"""Contact-aware process noise for the IEAOB's T_e states.

Why: with a fixed large Q on T_e the T_e state absorbs every model error in free motion and theta
never becomes identifiable (thesis 3.8.2.1: "a low value of Q ... increase it momentarily when an
object is contacted"). This module decides *when*, from the observer's own signals only (never
the simulator's truth), once for the whole arm:

- the per-joint normalized innovation e_i^2 / S_ii, smoothed by an exponential moving average
  (time constant ``nis_tau_s``); a sustained value above ``nis_threshold`` means the model in
  free motion no longer explains the measurements: something is pushing;
- the T_e estimate itself: a contact is *confirmed* once |T_e_i| exceeded ``te_threshold_i``
  (T_e alone never starts a contact: before theta and friction converge, model error shows up
  in T_e in free motion, and freezing the parameters then would keep them wrong); a confirmed
  contact ends after |T_e_i| stayed below it for ``hold_s``; an unconfirmed one (a false alarm
  of the innovation test) ends after ``confirm_timeout_s``. Every contact lasts at least
  ``min_contact_s``.

While the arm is in contact every T_e chain uses ``q_te_contact`` and the parameter states'
process noise is multiplied by ``param_q_scale_contact``; with ``freeze_params`` the parameter
states (theta, vv, vc) also receive no correction while in contact (a Schmidt "consider" update:
their gain rows are zero and their covariance is propagated, not reduced), so the contact force
cannot be mistaken for model error. In free motion the T_e chain uses ``q_te_free``.

Findings: docs/findings/estimation.md#contact
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .covariance import as_vector

__all__ = ["ContactAwareQ", "CONTACT_KEYS"]

CONTACT_KEYS = {
    "enabled", "q_te_free", "q_te_contact", "param_q_scale_contact", "nis_threshold",
    "nis_tau_s", "te_threshold", "hold_s", "min_contact_s", "freeze_params", "confirm_timeout_s",
}


@dataclass
class ContactAwareQ:
    """Switch the T_e process noise between free motion and contact, for the whole arm.

    The decision is per arm, not per joint: a contact anywhere loads every joint (through J^T
    in task space, and through the inertia coupling in the estimator), and a per-joint switch
    lets a joint in free-motion mode keep a wrong T_e that the other joints' T_e compensates.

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
        freeze_params: no correction of theta / friction while any joint is in contact.
        confirm_timeout_s: an innovation alarm that T_e never confirms ends after this (s).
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
    freeze_params: bool = True
    confirm_timeout_s: float = 0.3

    def __post_init__(self) -> None:
        size = self.n * self.order
        self.q_te_free = as_vector("contact.q_te_free", self.q_te_free, size)
        self.q_te_contact = as_vector("contact.q_te_contact", self.q_te_contact, size)
        self.te_threshold = as_vector("contact.te_threshold", self.te_threshold, self.n)
        for key in ("q_te_free", "q_te_contact", "te_threshold"):
            if np.any(getattr(self, key) < 0):
                raise ValueError(f"contact.{key}: negative entry in {getattr(self, key).tolist()}")
        for key in ("param_q_scale_contact", "nis_threshold", "nis_tau_s", "hold_s", "min_contact_s",
                    "confirm_timeout_s"):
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
        unknown = set(cfg) - CONTACT_KEYS
        if unknown:
            raise ValueError(f"contact: unknown key(s) {sorted(unknown)}; known: {sorted(CONTACT_KEYS)}")
        cfg = dict(cfg)
        if not cfg.pop("enabled", True):
            return None
        missing = {"q_te_free", "q_te_contact", "te_threshold"} - set(cfg)
        if missing:
            raise ValueError(f"contact: missing key(s) {sorted(missing)}")
        return cls(n=n, order=order, **cfg)

    def reset(self) -> None:
        self.in_contact = False
        self._confirmed = False
        self._nis_avg = [0.0] * self.n
        self._thr = self.te_threshold.tolist()
        self._below_s = 0.0
        self._since_s = 0.0

    def update(self, innovation: np.ndarray, S_diag: np.ndarray, te: np.ndarray, dt: float) -> None:
        """Feed one step's innovation, its predicted variance and the T_e estimate."""
        # per-joint floats (n <= 6): the same IEEE arithmetic as the array form, a fraction of the cost
        alpha = 1.0 - math.exp(-dt / self.nis_tau_s) if self.nis_tau_s > 0 else 1.0
        avg = self._nis_avg
        alarm = False
        limit = self.nis_threshold
        for i, (e, s) in enumerate(zip(innovation.tolist(), S_diag.tolist())):
            a = avg[i] + alpha * (e * e / s - avg[i])
            avg[i] = a
            alarm = alarm or a > limit
        above = False                        # any |T_e_i| above its threshold (a loop: no generator)
        for v, th in zip(te.tolist(), self._thr):
            if abs(v) > th:
                above = True
                break
        if not self.in_contact:
            if alarm:
                self.in_contact = True
                self._confirmed = above
                self._below_s = 0.0
                self._since_s = 0.0
            return
        self._since_s += dt
        if above:
            self._confirmed = True
            self._below_s = 0.0
        else:
            self._below_s += dt
        if self._since_s < self.min_contact_s:
            return
        if self._confirmed:
            if self._below_s >= self.hold_s:
                self.in_contact = False
        elif self._since_s >= self.confirm_timeout_s:
            self.in_contact = False

    def te_q(self) -> np.ndarray:
        """Current process noise of the T_e chain (N*n,), in state order."""
        return self.q_te_contact if self.in_contact else self.q_te_free

    def frozen(self) -> bool:
        """True while the parameter states must not be corrected."""
        return bool(self.freeze_params and self.in_contact)

    def param_scale(self) -> float:
        return self.param_q_scale_contact if self.in_contact else 1.0
