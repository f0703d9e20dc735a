"""The compiled backend of :class:`~eaob_teleop.estimation.ieaob.IEAOB` (``kernel="c"``).

Contract: ``CompiledSteps(obs)`` owns the buffers the C kernel (``native/_ieaob_kernel.c``,
loaded as ``native.load("ieaob")``) reads and updates in place (obs.x, obs.P or the UD factors,
and its own), and runs one filter step of (3.25)-(3.27) (UD form: (5.2)-(5.11)) per call:

- :meth:`CompiledSteps.step`: the step given the model's Python linearization (F of (3.17b)
  built in C), the same arithmetic as ``IEAOB._step_numpy`` to rounding (the tests: 1e-9);
- :meth:`CompiledSteps.step_fused`: for the closed-form models of ``MODEL_IDS``, the model's
  linearization (3.40) in C too, and the Estimate's vectors, in one call; used only if the C
  linearization equals the Python model's bit for bit at a few states (checked here, per
  observer), so its estimates are bit-for-bit :meth:`step`'s.

``LIB`` is the library or None; ``REASON`` says why not (:func:`eaob_teleop.native.status`).
Why a backend: ieaob.py stays the readable numpy reference; the speed lives here.
"""

from __future__ import annotations

import math

import numpy as np

from .. import native

__all__ = ["LIB", "REASON", "MODEL_IDS", "CompiledSteps"]

LIB, REASON = native.load("ieaob")

#: the closed-form models whose linearization the fused step computes in C (MODEL_* of the .c)
MODEL_IDS = {"phantom_omni_3dof": 1}


def _model_linearization(name: str):
    """The closed-form ``linearization`` the fused kernel step reproduces, by model name."""
    if name == "phantom_omni_3dof":
        from ..models.phantom_omni_3dof import PhantomOmni3Dof

        return PhantomOmni3Dof.linearization
    return None


class CompiledSteps:
    """The kernel's buffers and calls for one IEAOB ``obs`` (built after obs's own buffers).

    Attributes:
        fused: the fused step's model id (``MODEL_IDS``), 0 when the fused step is not used.
        slices: where the fused step's output vector holds nis, q, qd, theta, vv, vc, T_e, its
            derivatives, qdd, T_f, diag P, e and S_ii (None entries: not in the state).

    Raises:
        ValueError: the library is not available (``REASON``).
    """

    def __init__(self, obs) -> None:
        if LIB is None:
            raise ValueError(f"kernel: the compiled IEAOB kernel is not available ({REASON})")
        self._obs = obs
        L, n, nx, m = obs.layout, obs.n, obs.nx, obs.model.n_theta
        self._lay = np.array([n, m, nx, obs.order, L.theta.start, int(L.estimate_theta),
                              int(L.estimate_friction), L.vv.start, L.vc.start, L.te(0).start],
                             dtype=np.int32)
        self._lin = np.zeros(n + 3 * n * n + n * m)
        o = np.cumsum([0, n, n * n, n * n, n * n, n * m])
        self._lin_parts = [self._lin[o[i]:o[i + 1]] for i in range(5)]
        self._fixed = np.concatenate([obs.vv_fixed, obs.vc_fixed])
        self._qbuf = np.zeros(nx)
        self._ybuf = np.zeros(n)
        self._out = np.zeros(n + 1)
        self._ebuf = np.zeros(n)
        self._rdiag = np.zeros(n)
        self._Rbuf = np.zeros((n, n))
        ud_work = 2 * nx * nx + 12 * nx + n * (2 * nx + 2 * n + 1)
        self._work = np.zeros(4 * n * nx + 2 * nx * nx + 3 * nx + n * n + ud_work)
        self._unit = np.zeros(2 * nx, dtype=np.int32)
        addr = lambda a: a.ctypes.data  # noqa: E731
        self._addr_std = [addr(self._lay), m, None, addr(obs.x), addr(obs.P), addr(self._qbuf),
                          addr(self._Rbuf), addr(self._ybuf), addr(self._lin), addr(self._fixed),
                          addr(self._out), addr(self._ebuf), addr(self._work), addr(self._unit)]
        if obs.form == "ud":
            ud = obs._ud
            self._addr_ud = [addr(self._lay), m, None, addr(obs.x), addr(ud.U), addr(ud.D),
                             addr(self._qbuf), addr(self._rdiag), addr(self._ybuf),
                             addr(self._lin), addr(self._fixed), addr(self._out), addr(self._work),
                             addr(self._unit)]
        p = L.params                    # the parameter states (step's frozen range), built once
        self._params01 = (p.start, p.stop)
        self.fused = 0
        self.slices = None
        self._setup_fused()

    def set_R(self, R: np.ndarray) -> None:
        """The measurement noise the next steps use."""
        self._Rbuf[:] = R
        self._rdiag[:] = np.diag(R)

    def _setup_fused(self) -> None:
        """The fused kernel step (the model's linearization in C too) for the closed-form models
        the kernel implements (``MODEL_IDS``), if its linearization equals the Python model's
        exactly at a few states; otherwise the step stays on the Python linearization."""
        obs = self._obs
        model_id = MODEL_IDS.get(getattr(obs.model, "name", None), 0)
        entry = "ieaob_fused_step" if obs.form == "standard" else "ieaob_fused_ud_step"
        if not model_id or type(obs.model).linearization is not _model_linearization(obs.model.name):
            return
        n, nx, L = obs.n, obs.nx, obs.layout
        self._taubuf = np.zeros(n)
        self._theta_buf = np.array(obs.theta_fixed, dtype=float)
        # est = [x (nx), qdd (n), tf (n), diag P (nx), e (n), S_ii (n), NIS], see the .c
        self._est = np.zeros(2 * nx + 4 * n + 1)
        o = {"x": 0, "qdd": nx, "tf": nx + n, "p": nx + 2 * n, "e": 2 * nx + 2 * n,
             "s": 2 * nx + 3 * n, "nis": 2 * nx + 4 * n}
        th = L.theta
        self._fused_fn = getattr(LIB, entry)
        self.slices = (o["nis"], slice(0, n), slice(n, 2 * n),
                       slice(th.start, th.stop) if L.estimate_theta else None,
                       L.vv if L.estimate_friction else None, L.vc if L.estimate_friction else None,
                       L.te(0), slice(L.te(0).stop, L.te_chain.stop),
                       slice(o["qdd"], o["qdd"] + n), slice(o["tf"], o["tf"] + n),
                       slice(o["p"], o["p"] + nx), slice(o["e"], o["e"] + n),
                       slice(o["s"], o["s"] + n))
        if obs.form == "standard":
            bufs = [self._lay, obs.x, obs.P, self._qbuf, self._Rbuf, self._ybuf, self._taubuf,
                    self._theta_buf, self._fixed, self._out, self._ebuf, self._work, self._unit,
                    self._lin, self._est]
        else:   # the table of ieaob_fused_ud_step (U_* in the .c)
            bufs = [self._lay, obs.x, obs._ud.U, obs._ud.D, self._qbuf, self._rdiag, self._ybuf,
                    self._taubuf, self._theta_buf, self._fixed, self._out, self._work, self._unit,
                    self._lin, self._est]
        self._ptr = np.array([b.ctypes.data for b in bufs], dtype=np.int64)
        self._ptr_addr = self._ptr.ctypes.data
        self._qkey = None
        p = L.params
        self._p01 = (p.start, p.stop)
        # the C linearization against the Python model's, bit for bit, at a few states
        rng = np.random.default_rng(2024)
        x = np.array(obs.x0, dtype=float)
        lin = np.zeros_like(self._lin)
        lim = np.array([1.0, 0.5, 0.5] * (n // 3 + 1))[:n]
        te = L.te(0)
        for i in range(4):
            if i:
                x[:n] = rng.uniform(-lim, lim)
                x[n:2 * n] = rng.uniform(-2.0, 2.0, n) * (i != 2)
                x[te] = rng.normal(0.0, 0.05, n)
            tau = rng.uniform(-0.1, 0.1, n)
            ok = LIB.ieaob_model_lin(model_id, self._lay.ctypes.data, x.ctypes.data, tau.ctypes.data,
                                     self._theta_buf.ctypes.data, self._fixed.ctypes.data,
                                     lin.ctypes.data)
            ref = obs._linearize(x, tau).flat
            if ok != 1 or ref is None or lin.tolist() != ref.tolist():
                return
        self.fused = model_id

    # --- the steps ----------------------------------------------------------------------
    def step(self, lin, qvec: np.ndarray, y: np.ndarray, dt: float, frozen: bool = False):
        """(3.26)-(3.27) (UD: (5.2)-(5.11)) in place on obs.x and P / U, D, given the model's
        linearization ``lin`` and this step's diagonal Q; returns (S_ii, e, healthy, NIS)."""
        obs = self._obs
        n = obs.n
        flat = lin.flat
        if flat is not None and flat.size == self._lin.size:
            self._lin[...] = flat                                 # one copy (models' packed layout)
        else:
            lp = self._lin_parts
            lp[0][:] = lin.qdd
            lp[1][:] = lin.Minv.ravel()
            lp[2][:] = lin.dtau_dq.ravel()
            lp[3][:] = lin.dtau_dqd.ravel()
            lp[4][:] = lin.Y.T.ravel()                            # Y column by column
        self._qbuf[...] = qvec           # [...] = : the same copy as [:] =, a little cheaper
        self._ybuf[...] = y
        p0, p1 = self._params01 if frozen else (0, 0)    # obs.layout.params (a frozen layout)
        if obs.form == "standard":
            a = self._addr_std
            a[2] = dt
            ok = LIB.ieaob_std_step(*a, p0, p1) == 1
            e = self._ebuf.copy()
            S_diag = self._out[:n].copy()
        else:
            x = obs.x
            e = y - (x[:n] + x[n:2 * n] * dt)                     # (3.27d) against the prediction
            a = self._addr_ud
            a[2] = dt
            LIB.ieaob_ud_step(*a, p0, p1)
            S_diag = self._out[:n].copy()
            ok = math.isfinite(float(x.sum())) and S_diag.min() > 0
        return S_diag, e, ok, float(self._out[n])

    def step_fused(self, y, tau, dt: float) -> tuple[int, np.ndarray]:
        """Linearization, (3.26)-(3.27) (UD: (5.2)-(5.11)) and the Estimate's vectors in one C
        call; returns (1 if healthy, the output vector, laid out as ``slices``)."""
        c = self._inputs(y, tau)
        p0, p1 = self._p01 if (c is not None and c.freeze_params and c.in_contact) else (0, 0)
        rc = self._fused_fn(self._ptr_addr, self.fused, dt, p0, p1)
        return rc, self._est.copy()

    def _inputs(self, y, tau):
        """y, tau and this step's diagonal Q into the fused kernel's buffers; the contact detector."""
        obs = self._obs
        self._ybuf[...] = y              # [...] = : the same copy as [:] =, a little cheaper
        self._taubuf[...] = tau
        c = obs.contact
        k = self._qkey                 # this step's diagonal Q into the kernel's buffer, if it changed
        qd = obs._Q_diag
        if c is None:
            if k is not qd:
                self._qbuf[:] = qd
                self._qkey = qd
        elif (k is None or k[0] is not qd or k[1] != c.in_contact or k[2] is not c.q_te_free
              or k[3] is not c.q_te_contact or k[4] != c.param_q_scale_contact):
            self._qbuf[:] = obs._noise_diag()
            self._qkey = (qd, c.in_contact, c.q_te_free, c.q_te_contact, c.param_q_scale_contact)
        return c
