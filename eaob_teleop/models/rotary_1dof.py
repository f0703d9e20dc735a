"""One rotary joint without gravity: thesis (3.45) and (4.20), M qdd + T_f = T_c - T_e.

theta = [M], the joint's moment of inertia (kg m^2); C = 0, g = 0. The default is the Phantom
Omni's joint 1 (Table 3.3, M = 5.0e-3 kg m^2); the 1-DOF teleoperation simulation of 4.4.3 uses
M = 1.0 (``SIM_4_4_3``). fk / jacobian are the base class' joint-space identity (the tool "point"
is the joint angle).
"""

from __future__ import annotations

import numpy as np

from eaob_teleop.models._closed_form import floats, pack_linearization
from eaob_teleop.models.base import Linearization, RobotModel

__all__ = ["Rotary1Dof", "PHANTOM_JOINT1", "SIM_4_4_3"]

#: Phantom Omni joint 1, Table 3.3 / Table 5.5: inertia (theta), viscous vv, Coulomb vc
PHANTOM_JOINT1 = {"theta": (5.0e-3,), "vv": (-1.5e-3,), "vc": (1.0e-3,)}
#: the 1-DOF plant of the 4.4.3 simulation
SIM_4_4_3 = {"theta": (1.0,), "vv": (0.08,), "vc": (0.015,)}


class Rotary1Dof(RobotModel):
    """Single rotary joint of (3.45) / (4.20); theta = [M], default [5.0e-3] kg m^2."""

    name = "rotary_1dof"
    n = 1
    n_theta = 1

    def default_theta(self) -> np.ndarray:
        return np.array(PHANTOM_JOINT1["theta"])

    @property
    def theta_names(self) -> list[str]:
        return ["M"]

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.array([[float(theta[0])]])

    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros((1, 1))

    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros((1, 1))

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.zeros(1)

    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        return 0.0

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return np.array([[float(qdd[0])]])  # tau = M qdd

    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((1, 1)), np.zeros((1, 1))

    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        return np.array([float(tau[0]) / float(theta[0])])  # (3.45)

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        (m,) = floats(theta)
        qdd = float(tau[0]) / m
        # qdd, Minv, dtau_dq = 0, dtau_dqd = 0, Y = d(M qdd)/dM = qdd
        return pack_linearization([qdd, 1.0 / m, 0.0, 0.0, qdd], 1, 1)
