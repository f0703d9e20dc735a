"""Port variables of the remote side, read from its packet: what the energy-based laws
(:mod:`.wave_variables`, :mod:`.tdpa`) need of the other side.

A packet (:class:`~._common.RemoteSample`) carries the sender's estimated q, qd, qdd and te, not
the torque its controller applied nor a wave or an energy. The sender's control torque beyond
its gravity and friction compensation follows from its own dynamics (3.9),
``M qdd + C qd + g + T_f = T_c - T_ext``::

    tau_r = T_c - g - T_f = M(q) qdd + C(q, qd) qd + te                                  (3.9)

evaluated on the packet with the model's nominal theta (the sender's theta_hat is not sent).
With the IEAOB, whose qdd is the model's acceleration under the torque of the previous sample
(3.17a), this is the sender's tau of one sample before the packet's stamp, exact up to theta.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["remote_control_torque", "WaveFilter"]


def remote_control_torque(model, remote, theta=None) -> np.ndarray:
    """``tau_r = M(q) qdd + C(q, qd) qd + te`` of the remote packet (3.9): the sender's control
    torque without its gravity and friction compensation, (n,)."""
    th = model.theta_nominal if theta is None else theta
    h = model.rnea(remote.q, remote.qd, remote.qdd, th) - model.gravity(remote.q, th)
    return h + remote.torque


class WaveFilter:
    """First-order low-pass of a received wave, exact ZOH ``w_f <- a w_f + (1 - a) w``,
    ``a = exp(-cutoff dt)``; one advance per new time ``t`` (a repeated ``t`` returns the last
    output); the first sample initializes it. |H(e^jw)| <= 1: it stores or dissipates wave
    energy, never creates it (Niemeyer & Slotine, wave filtering). ``cutoff`` None: identity."""

    def __init__(self, cutoff: float | None, dt: float) -> None:
        self.a = None if cutoff is None else math.exp(-float(cutoff) * float(dt))
        self.reset()

    def reset(self) -> None:
        self._y = None
        self._t = None

    def __call__(self, w: np.ndarray, t: float) -> np.ndarray:
        w = np.asarray(w, dtype=float)
        if self.a is None:
            return w
        if self._y is None:
            self._y = w.copy()
        elif self._t is None or t > self._t:
            self._y = self.a * self._y + (1.0 - self.a) * w
        self._t = t
        return self._y
