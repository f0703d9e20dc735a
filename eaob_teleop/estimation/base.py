"""One interface for every estimator (IEAOB-N standard and UD, EAOB, Nicosia, RTOB, NDO,
momentum observer, seed-001 KFSO + DOB).

Causal order (DESIGN): measurement k -> estimate k -> torque k applied over [k, k+1]. So
``step(y_k, tau_{k-1}, dt)`` first propagates the previous estimate over the last sample
interval with the torque that was applied during it, then corrects with the new measurement.
The first call only initializes from the measurement (there is no previous interval).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Estimate", "Estimator"]


@dataclass
class Estimate:
    """One estimator step. Joint order as in the robot model; SI units.

    Attributes:
        q, qd, qdd: position, velocity, acceleration estimates (n,).
        te: external torque estimate T_e (n,), the torque the environment exerts with the
            sign convention of (3.9): M qdd + ... = T_c - T_e.
        te_derivs: T_e^(1..N-1) of an IEAOB-N, (N-1, n); empty (0, n) otherwise.
        tf: friction torque estimate (3.18) (n,).
        theta: inertial parameter estimate, or the model's fixed values.
        vv, vc: viscous and Coulomb friction coefficients (estimated or fixed).
        p_diag: covariance diagonal of the state (empty for non-stochastic observers).
        innovation: y - H x_prior (n,); for deterministic observers the output error.
        nis: normalized innovation squared e^T S^-1 e (0 where undefined).
        contact: the estimator's own contact decision (contact-aware IEAOB), else False.
        healthy: False once the estimate is non-finite or the covariance lost definiteness.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    te: np.ndarray
    tf: np.ndarray
    theta: np.ndarray
    vv: np.ndarray
    vc: np.ndarray
    te_derivs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    p_diag: np.ndarray = field(default_factory=lambda: np.zeros(0))
    innovation: np.ndarray = field(default_factory=lambda: np.zeros(0))
    nis: float = 0.0
    contact: bool = False
    healthy: bool = True


class Estimator(abc.ABC):
    """Base of all estimators: ``step(y, tau_applied, dt) -> Estimate``.

    ``y`` is the encoder position (n,), ``tau_applied`` the control torque T_c that was applied
    over the interval that ends at this measurement, ``dt`` that interval (s).
    """

    #: DESIGN metrics name: ieaob1, ud_ieaob2, eaob, nicosia, rtob, ndo, momentum, kfso
    name: str = ""

    def __init__(self, model) -> None:
        self.model = model
        self.n = model.n

    @abc.abstractmethod
    def reset(self) -> None:
        """Return to the configured initial state; the next step re-initializes."""

    @abc.abstractmethod
    def step(self, y: np.ndarray, tau_applied: np.ndarray, dt: float) -> Estimate:
        """Advance one sample: propagate with ``tau_applied`` over ``dt``, correct with ``y``."""
