"""Phantom Omni on joints 1 and 3, joint 2 locked at 0: thesis (5.13)-(5.14), [165].

The model's joint vector is q = [q1, q3] (joint names ``joint1``, ``joint3``). With t_i = theta_i::

    M11 = t1 + t2 cos(2 q3) + t3 sin(2 q3) + t4 sin(q3) + t5 cos(q3)     (5.13b)
    M12 = M21 = 0,   M22 = t6
    g   = [0, t7 sin(q3) + t8 cos(q3)],    U = -t7 cos(q3) + t8 sin(q3)

With m' = dM11/dq3 = -2 t2 sin 2q3 + 2 t3 cos 2q3 + t4 cos q3 - t5 sin q3 the Christoffel matrix is
C = [[m' qd3 / 2, m' qd1 / 2], [-m' qd1 / 2, 0]], which is the printed V of (5.13b) (there the
velocities appear as q1, q3 in the garbled text): (5.13) is Christoffel-consistent, unlike (3.40).

Kinematics: the 3-DOF Phantom fk (3.41)-(3.43) at q2 = 0, tool point (x, y, z) in m; the
jacobian is its 3 x 2 derivative with respect to (q1, q3).

Joint ranges: q1 in [-1, 1], q3 in [-0.8, 1.2] rad; M > 0 over them (smallest eigenvalue
M22 = t6).

Findings: docs/findings/models.md#phantom_omni_2dof
"""

from __future__ import annotations

from math import cos, sin

import numpy as np

from eaob_teleop.models._closed_form import floats, pack_linearization
from eaob_teleop.models.base import Linearization, RobotModel
from eaob_teleop.models.phantom_omni_3dof import L1, L2, L3, L4

__all__ = ["PhantomOmni2Dof", "THETA_IDENTIFIED", "THETA_SLAVE_INITIAL"]

#: theta identified in [165], 5.4.1.2: the master device and the simulated "true" slave
THETA_IDENTIFIED = (5.0e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 1.6e-1, -5.5e-3)
#: the slave observer's initial theta, Table 5.3 / 5.7
THETA_SLAVE_INITIAL = (3.9e-3, -1.7e-3, -2.5e-3, 2.7e-3, 1.7e-3, 1.6e-3, 1.25e-1, -4.3e-3)

_LOWER = (-1.0, -0.8)
_UPPER = (1.0, 1.2)


def _terms(q3: float, th: list[float]) -> tuple[float, ...]:
    """s3, c3, sin 2q3, cos 2q3, M11 (5.13b), m' = dM11/dq3, m'' = d2M11/dq3^2."""
    t1, t2, t3, t4, t5 = th[:5]
    s = sin(q3)
    c = cos(q3)
    S2 = 2.0 * s * c
    C2 = c * c - s * s
    m11 = t1 + t2 * C2 + t3 * S2 + t4 * s + t5 * c  # (5.13b)
    dm = -2.0 * t2 * S2 + 2.0 * t3 * C2 + t4 * c - t5 * s
    ddm = -4.0 * t2 * C2 - 4.0 * t3 * S2 - t4 * s - t5 * c
    return s, c, S2, C2, m11, dm, ddm


def _regressor_columns(
    s: float, c: float, S2: float, C2: float, w: list[float], u: list[float]
) -> list[float]:
    """Y (2 x 8) of M u + C w + g = Y theta, column by column: d tau / d theta_j."""
    w1, w3 = w
    u1, u3 = u
    w11 = w1 * w1
    w13 = w1 * w3
    return [
        u1, 0.0,  # t1
        C2 * u1 - 2.0 * S2 * w13, S2 * w11,  # t2
        S2 * u1 + 2.0 * C2 * w13, -C2 * w11,  # t3
        s * u1 + c * w13, -0.5 * c * w11,  # t4
        c * u1 - s * w13, 0.5 * s * w11,  # t5
        0.0, u3,  # t6
        0.0, s,  # t7
        0.0, c,  # t8
    ]  # fmt: skip


class PhantomOmni2Dof(RobotModel):
    """Phantom Omni joints 1 and 3 of thesis (5.13); theta (8,), default ``THETA_IDENTIFIED``."""

    name = "phantom_omni_2dof"
    n = 2
    n_theta = 8

    def default_theta(self) -> np.ndarray:
        return np.array(THETA_IDENTIFIED)

    @property
    def joint_names(self) -> list[str]:
        return ["joint1", "joint3"]

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """q1 in [-1, 1], q3 in [-0.8, 1.2] rad, where M > 0 (see module docstring)."""
        return np.array(_LOWER), np.array(_UPPER)

    # --- dynamics --------------------------------------------------------------------
    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        th = floats(theta)
        return np.array([[_terms(floats(q)[1], th)[4], 0.0], [0.0, th[5]]])

    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        dm = _terms(floats(q)[1], floats(theta))[5]
        return np.array([[dm * floats(qd)[1], 0.0], [0.0, 0.0]])

    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Christoffel C, equal to the printed V of (5.13b)."""
        w1, w3 = floats(qd)
        h = 0.5 * _terms(floats(q)[1], floats(theta))[5]
        return np.array([[h * w3, h * w1], [-h * w1, 0.0]])

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        q3 = floats(q)[1]
        t7, t8 = floats(theta)[6:]
        return np.array([0.0, t7 * sin(q3) + t8 * cos(q3)])  # (5.13b)

    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        q3 = floats(q)[1]
        t7, t8 = floats(theta)[6:]
        return -t7 * cos(q3) + t8 * sin(q3)

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        q3 = floats(q)[1]
        s = sin(q3)
        c = cos(q3)
        cols = _regressor_columns(s, c, 2.0 * s * c, c * c - s * s, floats(qd), floats(qdd))
        return np.array(cols).reshape(8, 2).T.copy()

    @staticmethod
    def _partials(
        c: float, s: float, dm: float, ddm: float, th: list[float], w: list[float], u: list[float]
    ) -> tuple[list[float], list[float]]:
        """Row-major d tau/dq, d tau/dqd of tau = M u + C w + g at fixed u."""
        w1, w3 = w
        w11 = w1 * w1
        dq = [0.0, dm * u[0] + ddm * w1 * w3, 0.0, -0.5 * ddm * w11 + th[6] * c - th[7] * s]
        dqd = [dm * w3, dm * w1, -dm * w1, 0.0]
        return dq, dqd

    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        th = floats(theta)
        s, c, _, _, _, dm, ddm = _terms(floats(q)[1], th)
        dq, dqd = self._partials(c, s, dm, ddm, th, floats(qd), floats(qdd))
        return np.array(dq).reshape(2, 2), np.array(dqd).reshape(2, 2)

    # --- hot paths -------------------------------------------------------------------
    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        th = floats(theta)
        w1, w3 = floats(qd)
        r1, r3 = floats(tau)
        s, c, _, _, m11, dm, _ = _terms(floats(q)[1], th)
        # M diagonal: qdd = (tau - C qd - g) / diag(M)
        return np.array(
            [
                (r1 - dm * w1 * w3) / m11,
                (r3 + 0.5 * dm * w1 * w1 - th[6] * s - th[7] * c) / th[5],
            ]
        )

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        th = floats(theta)
        w = floats(qd)
        w1, w3 = w
        r1, r3 = floats(tau)
        s, c, S2, C2, m11, dm, ddm = _terms(floats(q)[1], th)
        k11 = 1.0 / m11
        k22 = 1.0 / th[5]
        u = [(r1 - dm * w1 * w3) * k11, (r3 + 0.5 * dm * w1 * w1 - th[6] * s - th[7] * c) * k22]
        dq, dqd = self._partials(c, s, dm, ddm, th, w, u)
        Y = _regressor_columns(s, c, S2, C2, w, u)
        return pack_linearization([*u, k11, 0.0, 0.0, k22, *dq, *dqd, *Y], 2, 8)

    # --- kinematics ------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool point (x, y, z) of (3.41)-(3.43) at q2 = 0, m."""
        q1, q3 = floats(q)
        reach = L2 * sin(q3) + L1
        return np.array([-sin(q1) * reach, -L2 * cos(q3) + L3, cos(q1) * reach - L4])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d fk / d(q1, q3), 3 x 2."""
        q1, q3 = floats(q)
        s1 = sin(q1)
        c1 = cos(q1)
        c3 = cos(q3)
        reach = L2 * sin(q3) + L1
        return np.array(
            [[-c1 * reach, -L2 * s1 * c3], [0.0, L2 * sin(q3)], [-s1 * reach, L2 * c1 * c3]]
        )
