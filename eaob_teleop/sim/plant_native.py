"""The compiled backend of :class:`~eaob_teleop.sim.plant.Plant` (``fast=True``).

Contract: ``attach(plant)`` returns a :class:`PlantKernel` when the C kernel
(``native/_plant_kernel.c``, loaded as ``native.load("plant")``) implements the plant's model
(the closed-form phantom_omni_3dof) and environment (none, impedance hand in joint or task
space, task-space wall, joint spring / Hunt-Crossley wall; :func:`env_spec`), and one step from
a few states agrees with ``plant.reference_step`` to :data:`RTOL` (a sanity check against a
wrong build, not a rounding test); otherwise None, and the plant runs its Python reference. The
kernel integrates one control period of (3.9) with RK4 (T_c held, T_e per stage) and evaluates
T_e and the contact flags, repeating the Python arithmetic operation by operation; where the C
compiler fuses a multiply-add that numpy's BLAS rounds separately (the task-space J^T f) the last
bit can differ, which is why the reference holds it to a tolerance (tests: test_plant_kernel.py).
:func:`fk_series` is the kernel's forward kinematics, checked the same way at import.

``LIB`` is the library or None; ``REASON`` says why not (:func:`eaob_teleop.native.status`).
Why a backend: plant.py stays the readable RK4 reference; the speed lives here.
"""

from __future__ import annotations

import numpy as np

from .. import native
from ..models.phantom_omni_3dof import PhantomOmni3Dof
from .environment import Environment, HuntCrossleyWall, NoEnvironment, SpringWall, TaskSpaceWall
from .operator import ImpedanceHand
from .trajectory import SumOfSines

__all__ = ["LIB", "REASON", "RTOL", "PlantKernel", "attach", "env_spec", "fk_series"]

#: how close the kernel's step must be to the reference's for the sanity checks (relative, with
#: an absolute floor of RTOL * 1e-3 for entries near zero); a rounding difference is ~1e-16
RTOL = 1e-9


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.allclose(a, b, rtol=RTOL, atol=RTOL * 1e-3))

LIB, REASON = native.load("plant")

#: the environment types of the kernel (ENV_* of the .c)
ENV_NONE, ENV_HAND_JOINT, ENV_HAND_TASK, ENV_TASK_WALL, ENV_SPRING, ENV_HUNT = range(6)


def env_spec(env: Environment) -> tuple[int, list[float]] | None:
    """(kernel environment type, parameters) for the environments the kernel implements."""
    kind = type(env)
    if kind in (Environment, NoEnvironment):
        return ENV_NONE, [0.0]
    if kind is ImpedanceHand:
        traj = env.intended
        if type(traj) is not SumOfSines or traj.amp.shape[0] != 3 or traj.amp.shape[1] > 7:
            return None
        if env.space == "task" and type(env.model) is not PhantomOmni3Dof:
            return None
        m = traj.amp.shape[1]
        lim = env.force_limit
        p = [float(m), *traj.offset.tolist(), *traj.amp.ravel().tolist(),
             *traj.freq.ravel().tolist(), *traj.phase.ravel().tolist(),
             *env.stiffness.tolist(), *env.damping.tolist(),
             0.0 if lim is None else 1.0, *([0.0] * 3 if lim is None else lim.tolist())]
        return (ENV_HAND_JOINT if env.space == "joint" else ENV_HAND_TASK), p
    if kind is TaskSpaceWall:
        if type(env.model) is not PhantomOmni3Dof:
            return None
        return ENV_TASK_WALL, [*env.normal.tolist(), *env.point.tolist(), env.stiffness,
                               env.damping, 0.0 if env.contact_model == "linear" else 1.0,
                               env.exponent]
    if kind is SpringWall:
        return ENV_SPRING, [float(v) for row in env._rows for v in row]
    if kind is HuntCrossleyWall:
        return ENV_HUNT, [float(v) for row in env._rows for v in row]
    return None


class PlantKernel:
    """The kernel's buffers and calls for one plant's parameters, substeps and environment."""

    def __init__(self, theta, vv, vc, substeps: int, et: int, params) -> None:
        self._par = np.array([*np.asarray(theta).tolist(), *vv, *vc])
        self._ep = np.array(params, dtype=float)
        self._et = et
        self._substeps = substeps
        self._buf = np.zeros(9)                       # q qd tau_c of phantom3_step
        self._te_buf = np.zeros(9)                    # q qd -> T_e of phantom3_env_te
        self._te_addr = self._te_buf.ctypes.data
        self._sbuf = np.zeros(11)                     # q qd tau_c t dt of phantom3_step_tbl
        self._tbl = np.array([self._sbuf.ctypes.data, self._par.ctypes.data, self._ep.ctypes.data,
                              et, substeps], dtype=np.int64)
        self._tbl_addr = self._tbl.ctypes.data
        self._step_tbl = LIB.phantom3_step_tbl

    def step(self, q, qd, tau_c, t: float, dt: float):
        """One control period from (q, qd) with ``tau_c`` held: (q, qd, tau_c as float64), three
        disjoint views of one new array."""
        buf = self._sbuf
        buf[0:3] = q
        buf[3:6] = qd
        buf[6:9] = tau_c                  # float64 whatever tau_c's dtype, as np.array(.., float)
        buf[9] = t
        buf[10] = dt
        self._step_tbl(self._tbl_addr)
        out = buf[0:9].copy()
        return out[0:3], out[3:6], out[6:9]

    def step_unbuffered(self, q, qd, tau_c, t: float, dt: float):
        """:meth:`step` through ``phantom3_step`` (the acceptance check compares this entry)."""
        buf = self._buf
        buf[0:3], buf[3:6], buf[6:9] = q, qd, tau_c
        LIB.phantom3_step(buf.ctypes.data, self._par.ctypes.data, t, dt, self._substeps, self._et,
                          self._ep.ctypes.data)
        return buf[0:3].copy(), buf[3:6].copy()

    def env_te(self, t: float, q: list, qd: list) -> list:
        """``environment._te`` in C (held to it in :func:`attach` and the tests)."""
        buf = self._te_buf
        buf[0:3] = q
        buf[3:6] = qd
        LIB.phantom3_env_te(self._te_addr, t, self._et, self._ep.ctypes.data, self._te_addr + 48)
        return buf[6:9].tolist()

    def env_series(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, te: np.ndarray,
                   contact: np.ndarray) -> None:
        """T_e and the contact flags at every row of (t, q, qd) into ``te``, ``contact``."""
        N = t.shape[0]
        if N:
            LIB.phantom3_env_series(N, t.ctypes.data, q.ctypes.data, qd.ctypes.data, self._et,
                                    self._ep.ctypes.data, te.ctypes.data, contact.ctypes.data)


def attach(plant) -> PlantKernel | None:
    """The kernel of ``plant``, or None for the Python path (see the module docstring)."""
    if LIB is None or type(plant.model) is not PhantomOmni3Dof:
        return None
    spec = env_spec(plant.environment)
    if spec is None:
        return None
    env = plant.environment
    k = PlantKernel(plant.theta, plant.vv.tolist(), plant.vc.tolist(), plant.substeps, *spec)
    # one step from a few states against the reference; any difference: Python path
    rng = np.random.default_rng(4321)
    for q, qd in ((plant.q, plant.qd), *((rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 3))
                                         for _ in range(3))):
        tau = rng.uniform(-0.05, 0.05, 3)
        got_q, got_qd = k.step_unbuffered(q, qd, tau, 0.37, 1e-3)
        ref_q, ref_qd = plant.reference_step(np.array(q, dtype=float), np.array(qd, dtype=float),
                                             tau, 1e-3, 0.37)
        if not (_close(got_q, ref_q) and _close(got_qd, ref_qd)):
            return None
        ql, qdl = np.asarray(q, dtype=float).tolist(), np.asarray(qd, dtype=float).tolist()
        ref_te = env._te(0.37, ql, qdl)
        if not _close(k.env_te(0.37, ql, qdl), ref_te):
            return None
        te, c = np.zeros((1, 3)), np.zeros((1, 3), dtype=bool)
        k.env_series(np.array([0.37]), np.array([ql]), np.array([qdl]), te, c)
        if not _close(te[0], ref_te) or c[0].tolist() != list(env._contact(0.37, ql, qdl)):
            return None
    return k


def _fk_ok() -> bool:
    """The kernel's fk agrees with PhantomOmni3Dof.fk at a few hundred joint vectors."""
    if LIB is None:
        return False
    rng = np.random.default_rng(99)
    q = np.ascontiguousarray(np.vstack([rng.uniform(-3.5, 3.5, (300, 3)), np.zeros((1, 3))]))
    x = np.empty_like(q)
    LIB.phantom3_fk_series(q.shape[0], q.ctypes.data, x.ctypes.data)
    m = PhantomOmni3Dof()
    return _close(x, [m.fk(row) for row in q])


FK_OK = _fk_ok()


def fk_series(model, q) -> np.ndarray | None:
    """``model.fk`` of every row of ``q`` (N, n) as (N, 3) from the kernel for the closed-form
    phantom_omni_3dof; None where the kernel does not apply."""
    if not FK_OK or LIB is None or type(model) is not PhantomOmni3Dof \
            or type(model).fk is not PhantomOmni3Dof.fk:
        return None
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 3:
        return None
    x = np.empty((q.shape[0], 3))
    if q.shape[0]:
        LIB.phantom3_fk_series(q.shape[0], q.ctypes.data, x.ctypes.data)
    return x
