"""The compiled backend of :class:`~eaob_teleop.sim.plant.Plant` (``fast=True``).

Contract: ``attach(plant)`` returns a :class:`PlantKernel` when the C kernel
(``native/_plant_kernel.c``, loaded as ``native.load("plant")``) implements the plant's model
(the closed-form phantom_omni_3dof and phantom_omni_2dof, :data:`MODEL_IDS`) and environment
(none, impedance hand in joint or task space, task-space wall, joint spring / Hunt-Crossley
wall; :func:`env_spec`), and one step from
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
from ..models.phantom_omni_2dof import PhantomOmni2Dof
from ..models.phantom_omni_3dof import PhantomOmni3Dof
from .environment import Environment, HuntCrossleyWall, NoEnvironment, SpringWall, TaskSpaceWall
from .operator import ImpedanceHand
from .trajectory import SumOfSines

__all__ = ["LIB", "MODEL_IDS", "REASON", "RTOL", "PlantKernel", "attach", "env_spec", "fk_series"]

#: how close the kernel's step must be to the reference's for the sanity checks (relative, with
#: an absolute floor of RTOL * 1e-3 for entries near zero); a rounding difference is ~1e-16
RTOL = 1e-9

#: the closed-form model classes the kernel implements -> its model id
MODEL_IDS = {PhantomOmni3Dof: 3, PhantomOmni2Dof: 2}


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.allclose(a, b, rtol=RTOL, atol=RTOL * 1e-3))

LIB, REASON = native.load("plant")

#: the environment types of the kernel (ENV_* of the .c)
ENV_NONE, ENV_HAND_JOINT, ENV_HAND_TASK, ENV_TASK_WALL, ENV_SPRING, ENV_HUNT = range(6)


def _model_id(model) -> int | None:
    """The kernel's id of ``model`` if it is exactly one of the closed forms (not a subclass,
    which may change the dynamics or the kinematics); else None."""
    return MODEL_IDS.get(type(model))


def env_spec(env: Environment) -> tuple[int, list[float]] | None:
    """(kernel environment type, parameters) for the environments the kernel implements."""
    kind = type(env)
    if kind in (Environment, NoEnvironment):
        return ENV_NONE, [0.0]
    if kind is ImpedanceHand:
        traj = env.intended
        axes = env.m
        if type(traj) is not SumOfSines or traj.amp.shape[0] != axes or traj.amp.shape[1] > 7:
            return None
        if env.space == "task" and (_model_id(env.model) is None or axes != 3):
            return None
        m = traj.amp.shape[1]
        lim = env.force_limit
        p = [float(m), float(axes), *traj.offset.tolist(), *traj.amp.ravel().tolist(),
             *traj.freq.ravel().tolist(), *traj.phase.ravel().tolist(),
             *env.stiffness.tolist(), *env.damping.tolist(),
             0.0 if lim is None else 1.0, *([0.0] * axes if lim is None else lim.tolist())]
        return (ENV_HAND_JOINT if env.space == "joint" else ENV_HAND_TASK), p
    if kind is TaskSpaceWall:
        if _model_id(env.model) is None:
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
    """The kernel's buffers and calls for one plant's model, parameters, substeps and environment."""

    def __init__(self, model_id: int, n: int, theta, vv, vc, substeps: int, et: int, params) -> None:
        self._model = int(model_id)
        self._n = n
        self._par = np.array([*np.asarray(theta).tolist(), *vv, *vc])
        self._ep = np.array(params, dtype=float)
        self._et = et
        self._substeps = substeps
        self._buf = np.zeros(3 * n)                   # q qd tau_c of plant_step_model
        self._te_buf = np.zeros(3 * n)                # q qd -> T_e of plant_env_te
        self._te_addr = self._te_buf.ctypes.data
        self._sbuf = np.zeros(3 * n + 2)              # q qd tau_c t dt of plant_step_tbl
        # its q, qd, tau_c parts as views (step fills them with view[...] = v: the same copy,
        # without building the slice on every call)
        self._sq, self._sqd, self._stau = (self._sbuf[0:n], self._sbuf[n:2 * n],
                                          self._sbuf[2 * n:3 * n])
        self._tbl = np.array([self._sbuf.ctypes.data, self._par.ctypes.data, self._ep.ctypes.data,
                              et, substeps, self._model], dtype=np.int64)
        self._tbl_addr = self._tbl.ctypes.data
        self._step_tbl = LIB.plant_step_tbl

    def step(self, q, qd, tau_c, t: float, dt: float):
        """One control period from (q, qd) with ``tau_c`` held: (q, qd, tau_c as float64), three
        disjoint views of one new array."""
        n, buf = self._n, self._sbuf
        self._sq[...] = q
        self._sqd[...] = qd
        self._stau[...] = tau_c           # float64 whatever tau_c's dtype, as np.array(.., float)
        buf[3 * n] = t
        buf[3 * n + 1] = dt
        self._step_tbl(self._tbl_addr)
        out = buf[0:3 * n].copy()
        return out[0:n], out[n:2 * n], out[2 * n:3 * n]

    def step_unbuffered(self, q, qd, tau_c, t: float, dt: float):
        """:meth:`step` through ``plant_step_model`` (the acceptance check compares this entry)."""
        n, buf = self._n, self._buf
        buf[0:n], buf[n:2 * n], buf[2 * n:3 * n] = q, qd, tau_c
        LIB.plant_step_model(self._model, buf.ctypes.data, self._par.ctypes.data, t, dt,
                             self._substeps, self._et, self._ep.ctypes.data)
        return buf[0:n].copy(), buf[n:2 * n].copy()

    def env_te(self, t: float, q: list, qd: list) -> list:
        """``environment._te`` in C (held to it in :func:`attach` and the tests)."""
        n, buf = self._n, self._te_buf
        buf[0:n] = q
        buf[n:2 * n] = qd
        LIB.plant_env_te(self._model, self._te_addr, t, self._et, self._ep.ctypes.data,
                         self._te_addr + 16 * n)
        return buf[2 * n:3 * n].tolist()

    def env_series(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, te: np.ndarray,
                   contact: np.ndarray) -> None:
        """T_e and the contact flags at every row of (t, q, qd) into ``te``, ``contact``."""
        N = t.shape[0]
        if N:
            LIB.plant_env_series(self._model, N, t.ctypes.data, q.ctypes.data, qd.ctypes.data,
                                 self._et, self._ep.ctypes.data, te.ctypes.data, contact.ctypes.data)


def attach(plant) -> PlantKernel | None:
    """The kernel of ``plant``, or None for the Python path (see the module docstring)."""
    mid = _model_id(plant.model)
    if LIB is None or mid is None:
        return None
    spec = env_spec(plant.environment)
    if spec is None:
        return None
    env, n = plant.environment, plant.n
    k = PlantKernel(mid, n, plant.theta, plant.vv.tolist(), plant.vc.tolist(), plant.substeps, *spec)
    # one step from a few states against the reference; any difference: Python path
    rng = np.random.default_rng(4321)
    for q, qd in ((plant.q, plant.qd), *((rng.uniform(-0.4, 0.4, n), rng.uniform(-1, 1, n))
                                         for _ in range(3))):
        tau = rng.uniform(-0.05, 0.05, n)
        got_q, got_qd = k.step_unbuffered(q, qd, tau, 0.37, 1e-3)
        ref_q, ref_qd = plant.reference_step(np.array(q, dtype=float), np.array(qd, dtype=float),
                                             tau, 1e-3, 0.37)
        if not (_close(got_q, ref_q) and _close(got_qd, ref_qd)):
            return None
        ql, qdl = np.asarray(q, dtype=float).tolist(), np.asarray(qd, dtype=float).tolist()
        ref_te = env._te(0.37, ql, qdl)
        if not _close(k.env_te(0.37, ql, qdl), ref_te):
            return None
        te, c = np.zeros((1, n)), np.zeros((1, n), dtype=bool)
        k.env_series(np.array([0.37]), np.array([ql]), np.array([qdl]), te, c)
        if not _close(te[0], ref_te) or c[0].tolist() != list(env._contact(0.37, ql, qdl)):
            return None
    return k


def _fk_ok() -> dict[int, bool]:
    """Per model id: the kernel's fk agrees with the model's fk at a few hundred joint vectors."""
    if LIB is None:
        return {}
    rng = np.random.default_rng(99)
    ok = {}
    for cls, mid in MODEL_IDS.items():
        m = cls()
        q = np.ascontiguousarray(np.vstack([rng.uniform(-3.5, 3.5, (300, m.n)), np.zeros((1, m.n))]))
        x = np.empty((q.shape[0], 3))
        LIB.plant_fk_series(mid, q.shape[0], q.ctypes.data, x.ctypes.data)
        ok[mid] = _close(x, [m.fk(row) for row in q])
    return ok


FK_OK = _fk_ok()


def fk_series(model, q) -> np.ndarray | None:
    """``model.fk`` of every row of ``q`` (N, n) as (N, 3) from the kernel for the closed-form
    Phantom models; None where the kernel does not apply."""
    mid = _model_id(model)
    if LIB is None or mid is None or not FK_OK.get(mid):
        return None
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != model.n:
        return None
    x = np.empty((q.shape[0], 3))
    if q.shape[0]:
        LIB.plant_fk_series(mid, q.shape[0], q.ctypes.data, x.ctypes.data)
    return x
