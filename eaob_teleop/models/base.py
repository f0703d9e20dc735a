"""The one dynamics interface consumed by the simulator, every estimator and every control law.

A robot model is immutable: it holds the structure (joint count, link lengths, which
parameters are estimated) and evaluates, for given ``theta``, the joint-space dynamics of
thesis (3.9)

    M(q, theta) qdd + C(q, qd, theta) qd + g(q, theta) + T_f = T_c - T_e,
    T_f = vc * sign(qd) + vv * qd                                            (3.10)

All models here are linear in ``theta`` (thesis (3.29), (3.40), (5.13); pinocchio's inertial
parameters), so the rigid-body torque has a regressor form

    tau_rb(q, qd, qdd, theta) = M qdd + C qd + g = Y(q, qd, qdd) theta,

which gives the observer's d/dtheta block of F (3.17b) exactly: d tau_rb / d theta = Y.

Shapes: q, qd, qdd, tau are (n,); theta is (n_theta,); matrices are (n, n); Y is (n, n_theta).
``C`` is always the Christoffel-consistent Coriolis matrix, so M_dot - 2 C is skew-symmetric.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

__all__ = ["RobotModel", "Linearization", "friction_torque"]


def friction_torque(qd: np.ndarray, vv: np.ndarray, vc: np.ndarray) -> np.ndarray:
    """Simplified LuGre friction of thesis (3.10): ``vc * sign(qd) + vv * qd``."""
    return vc * np.sign(qd) + vv * qd


@dataclass
class Linearization:
    """Everything the IEAOB needs from the model at one estimate, from one call.

    Attributes:
        qdd: forward-dynamics acceleration M^-1 (tau - C qd - g), (n,).
        Minv: inverse inertia matrix, (n, n).
        dtau_dq: d(M a + C qd + g)/dq at a = qdd held fixed, (n, n).
        dtau_dqd: d(C qd)/dqd, (n, n).
        Y: regressor at (q, qd, qdd): d(M a + C qd + g)/dtheta, (n, n_theta).
        flat: optional, all of the above in one contiguous float64 vector
            ``[qdd, Minv, dtau_dq, dtau_dqd (row-major), Y^T (Y column by column)]``; models
            that build their result that way expose it so the observer's compiled kernel can
            take it with one copy. None otherwise.
    """

    qdd: np.ndarray
    Minv: np.ndarray
    dtau_dq: np.ndarray
    dtau_dqd: np.ndarray
    Y: np.ndarray
    flat: np.ndarray | None = None


class RobotModel(abc.ABC):
    """Joint-space rigid-body dynamics, kinematics and the derivatives the observer needs.

    Subclasses implement the abstract methods; the defaults compose them (correct, not fast).
    Hot paths (``linearization``, ``forward_dynamics``) should be overridden with closed forms.
    """

    #: model name as used in scenario files (``model: planar_2dof``)
    name: str = ""
    #: number of joints
    n: int = 0
    #: number of dynamic parameters theta
    n_theta: int = 0

    def __init__(self, theta: np.ndarray | None = None) -> None:
        # nominal theta (the model's own default, e.g. the thesis' true values)
        self.theta_nominal = np.asarray(
            self.default_theta() if theta is None else theta, dtype=float
        ).copy()
        if self.theta_nominal.shape != (self.n_theta,):
            raise ValueError(
                f"{self.name}: theta must have {self.n_theta} entries, got {self.theta_nominal.shape}"
            )

    # --- parameters ------------------------------------------------------------------
    @abc.abstractmethod
    def default_theta(self) -> np.ndarray:
        """The model's reference parameter values (n_theta,)."""

    @property
    def theta_names(self) -> list[str]:
        return [f"theta{i + 1}" for i in range(self.n_theta)]

    @property
    def joint_names(self) -> list[str]:
        return [f"joint{i + 1}" for i in range(self.n)]

    # --- dynamics --------------------------------------------------------------------
    @abc.abstractmethod
    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """M(q, theta), symmetric positive definite (n, n)."""

    @abc.abstractmethod
    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """dM/dt = sum_k dM/dq_k qd_k (n, n), analytic."""

    @abc.abstractmethod
    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Christoffel Coriolis/centrifugal matrix C(q, qd, theta) (n, n)."""

    @abc.abstractmethod
    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """g(q, theta) (n,)."""

    @abc.abstractmethod
    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        """Potential energy U with dU/dq = g (for energy checks)."""

    @abc.abstractmethod
    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Y(q, qd, qdd) with M qdd + C qd + g = Y theta, (n, n_theta)."""

    @abc.abstractmethod
    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(d tau/dq, d tau/dqd) of tau = M(q) qdd + C(q, qd) qd + g(q) at fixed qdd, analytic."""

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Inverse dynamics of the rigid body: M qdd + C qd + g (no friction)."""
        return self.inertia(q, theta) @ qdd + self.coriolis(q, qd, theta) @ qd + self.gravity(q, theta)

    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - g); ``tau`` is the net joint torque T_c - T_e - T_f."""
        M = self.inertia(q, theta)
        h = self.coriolis(q, qd, theta) @ qd + self.gravity(q, theta)
        return np.linalg.solve(M, tau - h)

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        """Forward dynamics and its partial derivatives for the observer's F, (3.17b).

        ``tau`` is the net torque on the rigid body (T_c - T_e - T_f). The observer forms
        F1 = -Minv (dtau_dq + dTf/dq), F2 = -Minv (dtau_dqd + dTf/dqd), F3 = -Minv Y, ...
        """
        M = self.inertia(q, theta)
        Minv = np.linalg.inv(M)
        h = self.coriolis(q, qd, theta) @ qd + self.gravity(q, theta)
        qdd = Minv @ (tau - h)
        dq, dqd = self.rnea_derivatives(q, qd, qdd, theta)
        return Linearization(qdd, Minv, dq, dqd, self.regressor(q, qd, qdd))

    def energy(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> float:
        """Total mechanical energy 0.5 qd^T M qd + U(q)."""
        return 0.5 * float(qd @ self.inertia(q, theta) @ qd) + self.potential(q, theta)

    # --- kinematics ------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool-point position in task space (m); joint-space models return q itself."""
        return np.asarray(q, dtype=float).copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d fk / dq."""
        return np.eye(self.n)

    #: joint ranges (lower, upper) per joint, used by tests and by config validation
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return -np.pi * np.ones(self.n), np.pi * np.ones(self.n)
