"""Two-link planar arm in a horizontal plane: thesis (3.28)-(3.29), (4.13).

Point masses m1, m2 at the link tips, link lengths l1, l2, theta = [m1 l1^2, m2 l2^2]
(default [1.0, 2.0] kg m^2, l1 = l2 = 1 m as in 3.7 / 4.3.4.3). With r = l1 / l2::

    M = [[t1 + t2 (1 + r^2 + 2 r cos q2),  t2 (1 + r cos q2)],
         [t2 (1 + r cos q2),               t2              ]]          (3.28)
    g = 0                                  (horizontal plane)

For l1 = l2 (r = 1) this is exactly the printed (3.28),
M = [[t1 + 2 t2 + 2 t2 cos q2, t2 + t2 cos q2], [t2 + t2 cos q2, t2]]; the r-form is the same
point-mass arm for unequal lengths and stays linear in theta. det M = t1 t2 + r^2 t2^2 sin^2 q2,
so M > 0 for every q whenever t1, t2 > 0.

Coriolis: with h = dM12/dq2 = -r t2 sin q2 the Christoffel matrix is
C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]. The thesis prints V = [[2 h qd2, h qd2], [-h qd1, 0]]
(for r = 1): the same V qd = C qd, but V is not the Christoffel matrix (M_dot - 2V is not
skew-symmetric), so V is not used here.
"""

from __future__ import annotations

from math import cos, sin

import numpy as np

from eaob_teleop.models._closed_form import floats, pack_linearization
from eaob_teleop.models.base import Linearization, RobotModel

__all__ = ["Planar2Dof", "THETA_3_29"]

#: theta of (3.29) / 3.7.2: [m1 l1^2, m2 l2^2] = [1.0, 2.0] kg m^2
THETA_3_29 = (1.0, 2.0)


class Planar2Dof(RobotModel):
    """Planar 2-link arm of thesis (3.28), horizontal (g = 0); theta = [m1 l1^2, m2 l2^2].

    Args:
        theta: default parameters (2,), [1.0, 2.0] if None.
        link_lengths: (l1, l2) in m, for fk / jacobian and the ratio r = l1 / l2 in M.

    Raises:
        ValueError: if a link length is not positive, or theta has the wrong size.
    """

    name = "planar_2dof"
    n = 2
    n_theta = 2

    def __init__(
        self, theta: np.ndarray | None = None, link_lengths: tuple[float, float] = (1.0, 1.0)
    ) -> None:
        l1, l2 = (float(v) for v in link_lengths)
        if not (l1 > 0.0 and l2 > 0.0):
            raise ValueError(f"planar_2dof: link_lengths must be positive, got {link_lengths!r}")
        self.link_lengths = (l1, l2)
        self._r = l1 / l2
        super().__init__(theta)

    def default_theta(self) -> np.ndarray:
        return np.array(THETA_3_29)

    @property
    def theta_names(self) -> list[str]:
        return ["m1_l1_sq", "m2_l2_sq"]

    # --- dynamics --------------------------------------------------------------------
    def _m(self, c2: float, t1: float, t2: float) -> tuple[float, float, float]:
        r = self._r
        m12 = t2 * (1.0 + r * c2)
        return t1 + t2 * (1.0 + r * r) + 2.0 * r * t2 * c2, m12, t2  # (3.28)

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        t1, t2 = floats(theta)
        m11, m12, m22 = self._m(cos(floats(q)[1]), t1, t2)
        return np.array([[m11, m12], [m12, m22]])

    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        w2 = floats(qd)[1]
        h = -self._r * floats(theta)[1] * sin(floats(q)[1])  # dM12/dq2 = dM11/dq2 / 2
        return np.array([[2.0 * h * w2, h * w2], [h * w2, 0.0]])

    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Christoffel C (not the printed V of (3.28), which is not Christoffel)."""
        w1, w2 = floats(qd)
        h = -self._r * floats(theta)[1] * sin(floats(q)[1])
        return np.array([[h * w2, h * (w1 + w2)], [-h * w1, 0.0]])

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros(2)

    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        return 0.0

    def _regressor_columns(self, s2: float, c2: float, w: list[float], u: list[float]) -> list:
        """Y of M u + C w = Y theta column by column: [d tau/d t1, d tau/d t2]."""
        r = self._r
        w1, w2 = w
        u1, u2 = u
        return [
            u1, 0.0,  # t1
            (1.0 + r * r + 2.0 * r * c2) * u1 + (1.0 + r * c2) * u2 - r * s2 * (2.0 * w1 + w2) * w2,
            (1.0 + r * c2) * u1 + u2 + r * s2 * w1 * w1,  # t2
        ]  # fmt: skip

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        q2 = floats(q)[1]
        cols = self._regressor_columns(sin(q2), cos(q2), floats(qd), floats(qdd))
        return np.array([[cols[0], cols[2]], [cols[1], cols[3]]])

    def _partials(
        self, s2: float, c2: float, t2: float, w: list[float], u: list[float]
    ) -> tuple[list[float], list[float]]:
        """Row-major d tau/dq, d tau/dqd of tau = M u + C w at fixed u."""
        r = self._r
        w1, w2 = w
        u1, u2 = u
        h = -r * t2 * s2
        h_2 = -r * t2 * c2  # dh/dq2
        dq = [
            0.0, 2.0 * h * u1 + h * u2 + h_2 * (2.0 * w1 + w2) * w2,
            0.0, h * u1 - h_2 * w1 * w1,
        ]  # fmt: skip
        dqd = [
            2.0 * h * w2, 2.0 * h * (w1 + w2),
            -2.0 * h * w1, 0.0,
        ]  # fmt: skip
        return dq, dqd

    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        q2 = floats(q)[1]
        dq, dqd = self._partials(sin(q2), cos(q2), floats(theta)[1], floats(qd), floats(qdd))
        return np.array(dq).reshape(2, 2), np.array(dqd).reshape(2, 2)

    # --- hot paths -------------------------------------------------------------------
    def _solve(self, q2: float, w: list[float], tau: np.ndarray, theta: np.ndarray) -> tuple:
        t1, t2 = floats(theta)
        w1, w2 = w
        r1, r2 = floats(tau)
        s2 = sin(q2)
        c2 = cos(q2)
        m11, m12, m22 = self._m(c2, t1, t2)
        h = -self._r * t2 * s2
        r1 -= h * (2.0 * w1 + w2) * w2  # tau - C qd
        r2 += h * w1 * w1
        inv = 1.0 / (m11 * m22 - m12 * m12)
        k11 = m22 * inv
        k12 = -m12 * inv
        k22 = m11 * inv
        return s2, c2, t2, k11, k12, k22, [k11 * r1 + k12 * r2, k12 * r1 + k22 * r2]

    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        return np.array(self._solve(floats(q)[1], floats(qd), tau, theta)[6])

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        w = floats(qd)
        s2, c2, t2, k11, k12, k22, u = self._solve(floats(q)[1], w, tau, theta)
        dq, dqd = self._partials(s2, c2, t2, w, u)
        Y = self._regressor_columns(s2, c2, w, u)
        return pack_linearization([*u, k11, k12, k12, k22, *dq, *dqd, *Y], 2, 2)

    # --- kinematics ------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tip position (x, y) in the plane, m."""
        q1, q2 = floats(q)
        l1, l2 = self.link_lengths
        return np.array([l1 * cos(q1) + l2 * cos(q1 + q2), l1 * sin(q1) + l2 * sin(q1 + q2)])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        q1, q2 = floats(q)
        l1, l2 = self.link_lengths
        s12 = l2 * sin(q1 + q2)
        c12 = l2 * cos(q1 + q2)
        return np.array([[-l1 * sin(q1) - s12, -s12], [l1 * cos(q1) + c12, c12]])
