"""IEAOB-N with the exact zero-order-hold position prediction (kind ``ieaob_zoh``).

The discrete filter of :class:`~eaob_teleop.estimation.ieaob.IEAOB` predicts with (3.27a),
``X_k+1/k = X_k + f(X_k, T_c) Ts``, so ``q_k+1/k = q_k + qd_k Ts``: it leaves out the
``Ts^2 / 2 qdd`` that the torque held over the period adds to the true position. Why: inside a
disturbance-observer loop (``T_c = ... + T_e_hat``) the left-out term returns as position
innovation booked on T_e, a loop of gain ~ K_Te Ts^2 / (2 M) that can exceed one.

This class predicts the position with the exact ZOH of the double integrator,

    q_k+1/k = q_k + qd_k Ts + Ts^2 / 2 qdd(X_k, T_c),   qd_k+1/k = qd_k + qdd Ts (as (3.27a)),

which is what the continuous EAOB (4.16a) gives over one period of a held torque. Everything
else (Phi, Gamma, P, the update) is the parent's (3.26)-(3.27); the qdd is the model's at the
previous posterior with the applied torque, the one (3.27a) integrates. Implemented as a shift of
the posterior position by ``Ts^2 / 2 qdd`` before the parent's step (the parent's linearization
point moves by that amount too, ~1e-7 rad at 1 kHz).

Same constructor and outputs as :class:`IEAOB`; the default name is the parent's (``eaob`` for
the EAOB), so metrics keys do not change with the discretization.

Findings: docs/findings/estimation.md#ieaob_zoh
"""

from __future__ import annotations

import numpy as np

from .base import Estimate
from .ieaob import IEAOB

__all__ = ["IEAOBZoh"]


class IEAOBZoh(IEAOB):
    """:class:`IEAOB` with the ``Ts^2 / 2 qdd`` term in the position prediction (see module)."""

    def step(self, y: np.ndarray, tau_applied: np.ndarray, dt: float) -> Estimate:
        if self._initialized:
            x = self.x
            q, qd, theta, vv, vc, te = self._parts(x)
            tau = np.asarray(tau_applied, dtype=float)
            qdd = self.model.forward_dynamics(q, qd, tau - vc * np.sign(qd) - vv * qd - te, theta)
            x[self._s_q] += (0.5 * dt * dt) * qdd
        return super().step(y, tau_applied, dt)
