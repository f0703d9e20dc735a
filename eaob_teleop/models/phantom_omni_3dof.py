"""Phantom Omni, all three actuated joints: thesis (3.40)-(3.44), parameters of Table 5.1 / 5.3.

Dynamics (3.40), ``t_i`` = theta_i::

    M11 = t1 + t2 cos(2 q2) + t3 cos(2 q3) + t4 cos(q2) sin(q3)
    M12 = M21 = t5 sin(q2),   M13 = M31 = 0
    M22 = t6,   M23 = M32 = -0.5 t4 sin(q2 - q3),   M33 = t7
    g   = [0, t8 cos(q2) + t10 (q2 - pi/2), t9 sin(q3)]

M does not depend on q1. The potential with dU/dq = g is
U = t8 sin(q2) + 0.5 t10 (q2 - pi/2)^2 - t9 cos(q3) (t10 acts like a torsion spring on joint 2).

Coriolis matrix. ``C`` here is the Christoffel matrix of M,
C_kj = sum_i 0.5 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i, not the thesis' printed V (which is
inconsistent with the printed M; see Findings). With a = dM11/dq2, b = dM11/dq3, e = dM12/dq2 and
f = dM23/dq3 = -dM23/dq2 the Christoffel matrix is::

    C = [[ (a qd2 + b qd3)/2,  a qd1/2 + e qd2,  b qd1/2 ],
         [ -a qd1/2,           0,                f qd3   ],
         [ -b qd1/2,           -f qd2,           0       ]]

Kinematics (3.41)-(3.43), tool point in metres (L1 = L2 = 133.35 mm, L3 = 23.35 mm,
L4 = 168.35 mm)::

    x = -sin q1 (L2 sin q3 + L1 cos q2)
    y = -L2 cos q3 + L1 sin q2 + L3
    z =  L2 cos q1 sin q3 + L1 cos q1 cos q2 - L4

Jacobian: :meth:`PhantomOmni3Dof.jacobian` is d(fk)/dq (two entries of the printed (3.44) differ
from it; see Findings).

Joint ranges. M of (3.40) is positive definite only in a diagonal band of (q2, q3), so the box
stated by :meth:`joint_limits` is q1 in [-1, 1], q2 in [-0.5, 0.5], q3 in [-0.5, 0.5] rad; it holds
the thesis' trajectories (0.5 sin t on each joint, 5.3) and the gravity equilibrium (q2 ~ 0.2,
q3 = 0). Off-nominal theta narrows the band, so an observer whose theta estimate wanders must
guard its M.

Findings: docs/findings/models.md#phantom_omni_3dof
"""

from __future__ import annotations

from math import cos, pi, sin

import numpy as np

from eaob_teleop.models._closed_form import floats, pack_linearization
from eaob_teleop.models.base import Linearization, RobotModel

__all__ = [
    "PhantomOmni3Dof",
    "THETA_TABLE_5_1",
    "FRICTION_TABLE_5_1",
    "THETA_CONVERGED",
    "FRICTION_CONVERGED",
    "L1",
    "L2",
    "L3",
    "L4",
]

#: link lengths and workspace offsets of (3.41)-(3.43), m
L1 = 0.13335
L2 = 0.13335
L3 = 0.02335
L4 = 0.16835

#: initial (identified) theta of Table 5.1, the observer's starting guess
THETA_TABLE_5_1 = (
    1.438e-3, 0.691e-3, 0.389e-3, 2.213e-3, 0.246e-3,
    2.021e-3, 0.522e-3, 131.566e-3, 75.240e-3, 93.835e-3,
)  # fmt: skip
#: initial friction of Table 5.1: viscous ``vv`` and Coulomb ``vc`` per joint
FRICTION_TABLE_5_1 = {"vv": (-2.5e-4, 3.0e-4, -1.5e-4), "vc": (2.4e-3, 1.5e-3, -6.5e-3)}
#: theta the IEAOB converged to in 5.3: the simulated "true device" (the default theta)
THETA_CONVERGED = (
    1.798e-3, 0.864e-3, 0.486e-3, 2.766e-3, 0.308e-3,
    2.526e-3, 0.652e-3, 164.458e-3, 94.050e-3, 117.294e-3,
)  # fmt: skip
#: friction the IEAOB converged to in 5.3
FRICTION_CONVERGED = {"vv": (-1.55e-3, -1.7e-3, -0.7e-3), "vc": (1.0e-3, 1.3e-3, 1.0e-3)}

_LOWER = (-1.0, -0.5, -0.5)
_UPPER = (1.0, 0.5, 0.5)
_HALF_PI = 0.5 * pi


def _trig(q2: float, q3: float) -> tuple[float, ...]:
    """s2, c2, s3, c3, sin 2q2, cos 2q2, sin 2q3, cos 2q3, sin(q2 - q3), cos(q2 - q3)."""
    s2 = sin(q2)
    c2 = cos(q2)
    s3 = sin(q3)
    c3 = cos(q3)
    return (
        s2, c2, s3, c3,
        2.0 * s2 * c2, c2 * c2 - s2 * s2,
        2.0 * s3 * c3, c3 * c3 - s3 * s3,
        s2 * c3 - c2 * s3, c2 * c3 + s2 * s3,
    )  # fmt: skip


def _terms(tr: tuple[float, ...], th: list[float], q2: float) -> tuple[float, ...]:
    """M entries (3.40), their Christoffel building blocks a, b, e, f, and g2, g3."""
    s2, c2, s3, c3, S22, C22, S23, C23, sd, cd = tr
    t1, t2, t3, t4, t5, t6, t7, t8, t9, t10 = th
    m11 = t1 + t2 * C22 + t3 * C23 + t4 * c2 * s3  # (3.40)
    m12 = t5 * s2
    m23 = -0.5 * t4 * sd
    a = -2.0 * t2 * S22 - t4 * s2 * s3  # dM11/dq2
    b = -2.0 * t3 * S23 + t4 * c2 * c3  # dM11/dq3
    e = t5 * c2  # dM12/dq2
    f = 0.5 * t4 * cd  # dM23/dq3 = -dM23/dq2
    g2 = t8 * c2 + t10 * (q2 - _HALF_PI)  # (3.40) gravity
    g3 = t9 * s3
    return m11, m12, t6, m23, t7, a, b, e, f, g2, g3


def _inverse(m11: float, m12: float, m22: float, m23: float, m33: float) -> tuple[float, ...]:
    """Upper triangle (k11, k12, k13, k22, k23, k33) of M^-1 by adjugate / determinant (M13 = 0)."""
    k11 = m22 * m33 - m23 * m23
    k12 = -m12 * m33
    k13 = m12 * m23
    k22 = m11 * m33
    k23 = -m11 * m23
    k33 = m11 * m22 - m12 * m12
    inv = 1.0 / (m11 * k11 + m12 * k12)
    return k11 * inv, k12 * inv, k13 * inv, k22 * inv, k23 * inv, k33 * inv


def _partials(
    tr: tuple[float, ...], th: list[float], w: list[float], u: list[float], terms: tuple[float, ...]
) -> tuple[list[float], list[float]]:
    """Row-major d tau/dq and d tau/dqd of tau = M u + C w + g at fixed u (lists of 9)."""
    s2, c2, s3, c3, S22, C22, S23, C23, sd, cd = tr
    t4, t5, t8, t9, t10 = th[3], th[4], th[7], th[8], th[9]
    m23, a, b, e, f = terms[3], terms[5], terms[6], terms[7], terms[8]
    w1, w2, w3 = w
    u1, u2, u3 = u
    # second partials of M: a_2 = da/dq2, a_3 = da/dq3 = db/dq2, b_3 = db/dq3, e_2, f_2 = -f_3
    a_2 = -4.0 * th[1] * C22 - t4 * c2 * s3
    a_3 = -t4 * s2 * c3
    b_3 = -4.0 * th[2] * C23 - t4 * c2 * s3
    e_2 = -t5 * s2
    f_2 = m23  # d(0.5 t4 cos(q2 - q3))/dq2 = -0.5 t4 sin(q2 - q3)
    w11 = w1 * w1
    w12 = w1 * w2
    w13 = w1 * w3
    w22 = w2 * w2
    w33 = w3 * w3
    dq = [
        0.0, a * u1 + e * u2 + a_2 * w12 + a_3 * w13 + e_2 * w22, b * u1 + a_3 * w12 + b_3 * w13,
        0.0, e * u1 - f * u3 - 0.5 * a_2 * w11 + f_2 * w33 + t10 - t8 * s2,
        f * u3 - 0.5 * a_3 * w11 - f_2 * w33,
        0.0, -f * u2 - 0.5 * a_3 * w11 - f_2 * w22, f * u2 - 0.5 * b_3 * w11 + f_2 * w22 + t9 * c3,
    ]  # fmt: skip
    dqd = [
        a * w2 + b * w3, a * w1 + 2.0 * e * w2, b * w1,
        -a * w1, 0.0, 2.0 * f * w3,
        -b * w1, -2.0 * f * w2, 0.0,
    ]  # fmt: skip
    return dq, dqd


def _regressor_columns(
    tr: tuple[float, ...], q2: float, w: list[float], u: list[float]
) -> list[float]:
    """Y (3 x 10) of M u + C w + g = Y theta, column by column: d tau / d theta_j, j = 1..10."""
    s2, c2, s3, c3, S22, C22, S23, C23, sd, cd = tr
    w1, w2, w3 = w
    u1, u2, u3 = u
    w11 = w1 * w1
    w12 = w1 * w2
    w13 = w1 * w3
    return [
        u1, 0.0, 0.0,  # t1
        C22 * u1 - 2.0 * S22 * w12, S22 * w11, 0.0,  # t2
        C23 * u1 - 2.0 * S23 * w13, 0.0, S23 * w11,  # t3
        c2 * s3 * u1 - s2 * s3 * w12 + c2 * c3 * w13,  # t4
        -0.5 * sd * u3 + 0.5 * s2 * s3 * w11 + 0.5 * cd * w3 * w3,
        -0.5 * sd * u2 - 0.5 * c2 * c3 * w11 - 0.5 * cd * w2 * w2,
        s2 * u2 + c2 * w2 * w2, s2 * u1, 0.0,  # t5
        0.0, u2, 0.0,  # t6
        0.0, 0.0, u3,  # t7
        0.0, c2, 0.0,  # t8
        0.0, 0.0, s3,  # t9
        0.0, q2 - _HALF_PI, 0.0,  # t10
    ]  # fmt: skip


class PhantomOmni3Dof(RobotModel):
    """3-DOF Phantom Omni of thesis (3.40)-(3.44); theta (10,), default ``THETA_CONVERGED``."""

    name = "phantom_omni_3dof"
    n = 3
    n_theta = 10

    def default_theta(self) -> np.ndarray:
        return np.array(THETA_CONVERGED)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """q1 in [-1, 1], q2 and q3 in [-0.5, 0.5] rad, where M > 0 (see module docstring)."""
        return np.array(_LOWER), np.array(_UPPER)

    # --- dynamics --------------------------------------------------------------------
    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, q2, q3 = floats(q)
        m11, m12, m22, m23, m33 = _terms(_trig(q2, q3), floats(theta), q2)[:5]
        return np.array([[m11, m12, 0.0], [m12, m22, m23], [0.0, m23, m33]])  # (3.40)

    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, q2, q3 = floats(q)
        _, w2, w3 = floats(qd)
        a, b, e, f = _terms(_trig(q2, q3), floats(theta), q2)[5:9]
        d11 = a * w2 + b * w3
        d12 = e * w2
        d23 = f * (w3 - w2)
        return np.array([[d11, d12, 0.0], [d12, 0.0, d23], [0.0, d23, 0.0]])

    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Christoffel C of M (see the module docstring; not the printed V of (3.40))."""
        _, q2, q3 = floats(q)
        w1, w2, w3 = floats(qd)
        a, b, e, f = _terms(_trig(q2, q3), floats(theta), q2)[5:9]
        return np.array(
            [
                [0.5 * (a * w2 + b * w3), 0.5 * a * w1 + e * w2, 0.5 * b * w1],
                [-0.5 * a * w1, 0.0, f * w3],
                [-0.5 * b * w1, -f * w2, 0.0],
            ]
        )

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, q2, q3 = floats(q)
        t8, t9, t10 = floats(theta)[7:]
        return np.array([0.0, t8 * cos(q2) + t10 * (q2 - _HALF_PI), t9 * sin(q3)])  # (3.40)

    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        _, q2, q3 = floats(q)
        t8, t9, t10 = floats(theta)[7:]
        dq2 = q2 - _HALF_PI
        return t8 * sin(q2) + 0.5 * t10 * dq2 * dq2 - t9 * cos(q3)

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        _, q2, q3 = floats(q)
        cols = _regressor_columns(_trig(q2, q3), q2, floats(qd), floats(qdd))
        return np.array(cols).reshape(10, 3).T.copy()

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, q2, q3 = floats(q)
        w1, w2, w3 = floats(qd)
        u1, u2, u3 = floats(qdd)
        m11, m12, m22, m23, m33, a, b, e, f, g2, g3 = _terms(_trig(q2, q3), floats(theta), q2)
        w11 = w1 * w1
        return np.array(
            [
                m11 * u1 + m12 * u2 + (a * w2 + b * w3) * w1 + e * w2 * w2,
                m12 * u1 + m22 * u2 + m23 * u3 - 0.5 * a * w11 + f * w3 * w3 + g2,
                m23 * u2 + m33 * u3 - 0.5 * b * w11 - f * w2 * w2 + g3,
            ]
        )

    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        _, q2, q3 = floats(q)
        th = floats(theta)
        tr = _trig(q2, q3)
        dq, dqd = _partials(tr, th, floats(qd), floats(qdd), _terms(tr, th, q2))
        return np.array(dq).reshape(3, 3), np.array(dqd).reshape(3, 3)

    # --- hot paths -------------------------------------------------------------------
    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        _, q2, q3 = floats(q)
        w1, w2, w3 = floats(qd)
        r1, r2, r3 = floats(tau)
        m11, m12, m22, m23, m33, a, b, e, f, g2, g3 = _terms(_trig(q2, q3), floats(theta), q2)
        w11 = w1 * w1
        # r = tau - C qd - g, with the Christoffel C qd =
        # [a qd1 qd2 + b qd1 qd3 + e qd2^2, -a qd1^2 / 2 + f qd3^2, -b qd1^2 / 2 - f qd2^2]
        r1 -= (a * w2 + b * w3) * w1 + e * w2 * w2
        r2 -= -0.5 * a * w11 + f * w3 * w3 + g2
        r3 -= -0.5 * b * w11 - f * w2 * w2 + g3
        k11, k12, k13, k22, k23, k33 = _inverse(m11, m12, m22, m23, m33)
        return np.array(
            [
                k11 * r1 + k12 * r2 + k13 * r3,
                k12 * r1 + k22 * r2 + k23 * r3,
                k13 * r1 + k23 * r2 + k33 * r3,
            ]
        )

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        _, q2, q3 = floats(q)
        w = floats(qd)
        w1, w2, w3 = w
        r1, r2, r3 = floats(tau)
        th = floats(theta)
        tr = _trig(q2, q3)
        terms = _terms(tr, th, q2)
        m11, m12, m22, m23, m33, a, b, e, f, g2, g3 = terms
        w11 = w1 * w1
        r1 -= (a * w2 + b * w3) * w1 + e * w2 * w2
        r2 -= -0.5 * a * w11 + f * w3 * w3 + g2
        r3 -= -0.5 * b * w11 - f * w2 * w2 + g3
        k11, k12, k13, k22, k23, k33 = _inverse(m11, m12, m22, m23, m33)
        u = [
            k11 * r1 + k12 * r2 + k13 * r3,
            k12 * r1 + k22 * r2 + k23 * r3,
            k13 * r1 + k23 * r2 + k33 * r3,
        ]
        dq, dqd = _partials(tr, th, w, u, terms)
        Y = _regressor_columns(tr, q2, w, u)
        return pack_linearization(
            [*u, k11, k12, k13, k12, k22, k23, k13, k23, k33, *dq, *dqd, *Y], 3, 10
        )

    # --- kinematics ------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool point (x, y, z) of (3.41)-(3.43), m."""
        q1, q2, q3 = floats(q)
        s1 = sin(q1)
        c1 = cos(q1)
        reach = L2 * sin(q3) + L1 * cos(q2)
        return np.array([-s1 * reach, -L2 * cos(q3) + L1 * sin(q2) + L3, c1 * reach - L4])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d fk/dq (3 x 3); corrects J13 and J33 of the printed (3.44), see module docstring."""
        q1, q2, q3 = floats(q)
        s1 = sin(q1)
        c1 = cos(q1)
        s2 = sin(q2)
        c2 = cos(q2)
        s3 = sin(q3)
        c3 = cos(q3)
        reach = L2 * s3 + L1 * c2
        return np.array(
            [
                [-c1 * reach, L1 * s1 * s2, -L2 * s1 * c3],
                [0.0, L1 * c2, L2 * s3],
                [-s1 * reach, -L1 * c1 * s2, L2 * c1 * c3],
            ]
        )
