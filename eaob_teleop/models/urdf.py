"""Any fixed-base, revolute/prismatic URDF robot through pinocchio 4.1.

theta is the concatenation, over the *estimated* links, of each link's 10 dynamic parameters in
pinocchio's ``Inertia.toDynamicParameters`` order::

    [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

(mass, first moment, and the inertia tensor about the joint-frame origin, in the joint frame).
pinocchio stores one inertia per joint: an estimated link stands for the inertia its joint
carries, i.e. that link plus any links welded to it by fixed joints (pinocchio merges them).
The links that are not estimated keep their URDF inertias.

Regressor. pinocchio's joint-torque regressor gives rnea = Y_all theta_all over all joints. This
model's :meth:`UrdfModel.regressor` returns the columns of the estimated links only, so

    rnea(q, qd, qdd) = Y(q, qd, qdd) theta + tau_fixed(q, qd, qdd)

with ``tau_fixed`` (:meth:`UrdfModel.fixed_torque`) the torque of the non-estimated links at
their URDF inertias (zero when every link is estimated). ``Y`` is exactly d rnea / d theta, which
is what :class:`~eaob_teleop.models.base.Linearization` needs.

Coriolis: pinocchio's ``computeCoriolisMatrix``, which satisfies M_dot = C + C^T (M_dot - 2C
skew-symmetric) and gives the unique C qd; :meth:`UrdfModel.inertia_dot` is C + C^T.

Setting theta rebuilds the estimated joints' ``pin.Inertia`` (``FromDynamicParameters``) on this
object's own pinocchio model; the last theta is cached, so repeated calls with the same theta
cost one comparison. theta with a zero mass entry is not allowed (pinocchio divides by m).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin

from eaob_teleop.errors import ConfigError
from eaob_teleop.models.base import Linearization, RobotModel

__all__ = ["UrdfModel", "DYNAMIC_PARAMETER_NAMES", "PLANAR_2DOF_URDF"]

#: pinocchio's order of the 10 dynamic parameters of one body
DYNAMIC_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: the shipped URDF of the planar arm of (3.28) (see urdf/planar_2dof.urdf)
PLANAR_2DOF_URDF = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "urdf", "planar_2dof.urdf"
)


def _build(urdf) -> pin.Model:
    if not isinstance(urdf, (str, os.PathLike)):
        raise ConfigError("urdf", "expected the path of a URDF file or the URDF XML text", urdf)
    text = os.fspath(urdf)
    if text.lstrip().startswith("<"):
        return pin.buildModelFromXML(text)
    if not os.path.isfile(text):
        raise ConfigError("urdf", f"no such file: {os.path.abspath(text)}", has_value=False)
    return pin.buildModelFromUrdf(text)


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _numbers(value, size: int) -> bool:
    """``value`` is ``size`` finite numbers (not booleans)."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != size:
        return False
    return all(
        isinstance(v, (int, float, np.integer, np.floating))
        and not isinstance(v, bool)
        and math.isfinite(float(v))
        for v in value
    )


class UrdfModel(RobotModel):
    """Rigid-body dynamics of a URDF through pinocchio; theta = inertial parameters of chosen links.

    Args:
        urdf: path of a URDF file, or the URDF XML itself.
        estimated_links: names of the links whose 10 inertial parameters form theta, in theta's
            order; None estimates every moving link (one per joint, in joint order).
        gravity: gravity vector in the world frame, m/s^2.
        tool_frame: the frame whose origin is the tool point of :meth:`fk`; None takes the last
            frame of the model (for a URDF whose last link is the tool, that link).
        theta: the model's nominal theta; None takes the URDF inertias of the estimated links.

    Raises:
        ConfigError: (a ValueError, its ``key`` the keyword at fault) no such file or
            unreadable URDF, joints with nq != nv (continuous / floating), an unknown link or
            frame name, two estimated links on the same joint, a gravity that is not 3 numbers.
        ValueError: wrong theta size.
    """

    name = "urdf"

    def __init__(
        self,
        urdf: str,
        estimated_links: list[str] | None = None,
        gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
        tool_frame: str | None = None,
        theta: np.ndarray | None = None,
    ) -> None:
        try:
            model = _build(urdf)
        except ConfigError:
            raise
        except Exception as exc:  # pinocchio raises RuntimeError / its own types on bad XML
            where = "the XML text" if os.fspath(urdf).lstrip().startswith("<") else os.path.abspath(urdf)
            raise ConfigError(
                "urdf", f"cannot build a pinocchio model from {where}: {_one_line(exc)}",
                has_value=False,
            ) from exc
        if model.nq != model.nv:
            raise ConfigError(
                "urdf",
                f"only joints with nq == nv are supported (got nq={model.nq}, nv={model.nv};"
                " continuous joints have nq = 2)",
                has_value=False,
            )
        g = np.asarray(gravity, dtype=float) if _numbers(gravity, 3) else None
        if g is None:
            raise ConfigError("gravity", "expected 3 finite numbers (m/s^2, world frame)", gravity)
        model.gravity = pin.Motion(g, np.zeros(3))
        self._model = model
        self._data = model.createData()
        self.n = model.nv
        self._n_bodies = model.njoints - 1

        # the URDF's own parameters of every joint body, (njoints - 1) * 10
        self._theta_all = np.concatenate(
            [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
        )
        if estimated_links is None:
            joints = list(range(1, model.njoints))
            names = [self._body_name(j) for j in joints]
        else:
            if not isinstance(estimated_links, (list, tuple)) or not all(
                isinstance(link, str) for link in estimated_links
            ):
                raise ConfigError("estimated_links", "expected a list of link names",
                                  estimated_links)
            names = list(estimated_links)
            joints = [self._joint_of_link(link) for link in names]
            if len(set(joints)) != len(joints):
                raise ConfigError(
                    "estimated_links", f"{names!r} name two links carried by the same joint",
                    has_value=False,
                )
        self.estimated_links = names
        self._est_joints = joints
        cols = [10 * (j - 1) + k for j in joints for k in range(10)]
        est = set(cols)
        self._est_cols = np.array(cols, dtype=int)
        self._fixed_cols = np.array(
            [c for c in range(10 * self._n_bodies) if c not in est], dtype=int
        )
        self._theta_fixed = self._theta_all[self._fixed_cols]
        self.n_theta = len(cols)

        if tool_frame is None:
            self._tool = model.nframes - 1
        else:
            if not isinstance(tool_frame, str) or not model.existFrame(tool_frame):
                raise ConfigError(
                    "tool_frame",
                    f"unknown frame {tool_frame!r}; frames: {', '.join(f.name for f in model.frames)}",
                    has_value=False,
                )
            self._tool = model.getFrameId(tool_frame)
        self.tool_frame = model.frames[self._tool].name

        self._theta_cached: np.ndarray | None = None
        super().__init__(theta)

    # --- structure -------------------------------------------------------------------
    def _body_name(self, joint: int) -> str:
        """The BODY frame a joint carries (the URDF child link), else the joint name."""
        for f in self._model.frames:
            if f.type == pin.FrameType.BODY and f.parentJoint == joint:
                if self._model.frames[f.parentFrame].type == pin.FrameType.JOINT:
                    return f.name
        return self._model.names[joint]

    def _joint_of_link(self, link: str) -> int:
        m = self._model
        if not m.existBodyName(link):
            bodies = [f.name for f in m.frames if f.type == pin.FrameType.BODY]
            raise ConfigError(
                "estimated_links", f"unknown link {link!r}; links: {', '.join(bodies)}",
                has_value=False,
            )
        joint = m.frames[m.getBodyId(link)].parentJoint
        if joint == 0:
            raise ConfigError(
                "estimated_links",
                f"link {link!r} is fixed to the base: it has no dynamics to estimate",
                has_value=False,
            )
        return joint

    def default_theta(self) -> np.ndarray:
        return self._theta_all[self._est_cols].copy()

    @property
    def theta_names(self) -> list[str]:
        return [f"{link}.{p}" for link in self.estimated_links for p in DYNAMIC_PARAMETER_NAMES]

    @property
    def joint_names(self) -> list[str]:
        return list(self._model.names)[1:]

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The URDF's position limits; -pi / pi where a limit is missing or not finite."""
        lo = np.array(self._model.lowerPositionLimit, dtype=float)
        hi = np.array(self._model.upperPositionLimit, dtype=float)
        bad = (
            ~np.isfinite(lo)
            | ~np.isfinite(hi)
            | (np.abs(lo) > 1e10)
            | (np.abs(hi) > 1e10)
            | (lo >= hi)
        )
        lo[bad] = -math.pi
        hi[bad] = math.pi
        return lo, hi

    @property
    def pin_model(self) -> pin.Model:
        """This model's own pinocchio model (inertias as of the last theta used)."""
        return self._model

    def _use(self, theta: np.ndarray) -> None:
        """Load theta into the estimated joints' inertias unless it is the cached one."""
        theta = np.asarray(theta, dtype=float)
        cached = self._theta_cached
        if cached is not None and np.array_equal(cached, theta):
            return
        if theta.shape != (self.n_theta,):
            raise ValueError(f"urdf: theta must have {self.n_theta} entries, got {theta.shape}")
        for k, j in enumerate(self._est_joints):
            self._model.inertias[j] = pin.Inertia.FromDynamicParameters(theta[10 * k : 10 * k + 10])
        self._theta_cached = theta.copy()

    @staticmethod
    def _vec(x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)

    # --- dynamics --------------------------------------------------------------------
    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """crba, upper triangle mirrored."""
        self._use(theta)
        M = pin.crba(self._model, self._data, self._vec(q))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        self._use(theta)
        return pin.computeCoriolisMatrix(
            self._model, self._data, self._vec(q), self._vec(qd)
        ).copy()

    def inertia_dot(self, q: np.ndarray, qd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """M_dot = C + C^T (pinocchio's C makes M_dot - 2C skew-symmetric)."""
        C = self.coriolis(q, qd, theta)
        return C + C.T

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        self._use(theta)
        return pin.computeGeneralizedGravity(self._model, self._data, self._vec(q)).copy()

    def potential(self, q: np.ndarray, theta: np.ndarray) -> float:
        """U of every body (estimated at theta, the rest at their URDF values)."""
        self._use(theta)
        return float(pin.computePotentialEnergy(self._model, self._data, self._vec(q)))

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray) -> np.ndarray:
        self._use(theta)
        return pin.rnea(self._model, self._data, self._vec(q), self._vec(qd), self._vec(qdd)).copy()

    def _regressor_all(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return pin.computeJointTorqueRegressor(
            self._model, self._data, self._vec(q), self._vec(qd), self._vec(qdd)
        )

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Columns of the estimated links: d rnea / d theta (rnea = Y theta + fixed_torque)."""
        return self._regressor_all(q, qd, qdd)[:, self._est_cols]

    def fixed_torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """tau_fixed of the non-estimated links at their URDF inertias (independent of theta)."""
        if self._fixed_cols.size == 0:
            return np.zeros(self.n)
        return self._regressor_all(q, qd, qdd)[:, self._fixed_cols] @ self._theta_fixed

    def rnea_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        self._use(theta)
        dq, dqd, _ = pin.computeRNEADerivatives(
            self._model, self._data, self._vec(q), self._vec(qd), self._vec(qdd)
        )
        return dq.copy(), dqd.copy()

    # --- hot paths -------------------------------------------------------------------
    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> np.ndarray:
        """ABA: qdd = M^-1 (tau - C qd - g)."""
        self._use(theta)
        return pin.aba(self._model, self._data, self._vec(q), self._vec(qd), self._vec(tau)).copy()

    def linearization(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, theta: np.ndarray
    ) -> Linearization:
        self._use(theta)
        m, d = self._model, self._data
        q = self._vec(q)
        qd = self._vec(qd)
        qdd = pin.aba(m, d, q, qd, self._vec(tau)).copy()
        Minv = pin.computeMinverse(m, d, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        dq, dqd, _ = pin.computeRNEADerivatives(m, d, q, qd, qdd)
        return Linearization(qdd, Minv, dq.copy(), dqd.copy(), self.regressor(q, qd, qdd))

    # --- kinematics ------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Origin of ``tool_frame`` in the world frame, m (3,)."""
        m, d = self._model, self._data
        pin.forwardKinematics(m, d, self._vec(q))
        return pin.updateFramePlacement(m, d, self._tool).translation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d fk / dq (3, n): translation rows of the LOCAL_WORLD_ALIGNED frame jacobian."""
        J = pin.computeFrameJacobian(
            self._model, self._data, self._vec(q), self._tool, pin.LOCAL_WORLD_ALIGNED
        )
        return J[:3, :].copy()
