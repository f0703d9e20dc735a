"""Shared plumbing of the baseline observers (Nicosia, RTOB, NDO, momentum, KFSO).

- gain parsing and validation at construction (:func:`gain_matrix`, :func:`per_joint`,
  :func:`model_values`), raising :class:`ValueError` that names the argument and the value;
- :class:`Decay`: the exact (ZOH) discrete transition ``exp(-G dt)`` of a first-order low-pass
  ``x' = G (u - x)``, cached per ``dt``;
- :class:`PseudoDifferentiator`: velocity from encoder positions by a backward difference
  through a first-order low-pass, ``qd_k = A qd_{k-1} + (I - A) (y_k - y_{k-1}) / dt`` with
  ``A = exp(-G dt)`` (the exact ZOH discretization of ``G / (s + G)`` applied to the mean
  velocity of the last interval), and the acceleration as the backward difference of that
  filtered velocity;
- :class:`BaselineObserver`: the model values an observer assumes (theta, vv, vc), input
  checking and the :class:`~eaob_teleop.estimation.base.Estimate` it returns.

Sign convention everywhere (thesis (3.9)): ``M qdd + C qd + g + T_f = T_c - T_e``, so ``T_e`` is
the torque the environment takes away from the joint.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

from ..errors import ConfigError
from ..models.base import friction_torque
from .base import Estimate, Estimator

__all__ = [
    "gain_matrix",
    "per_joint",
    "positive_scalar",
    "model_values",
    "Decay",
    "ZohLowPass",
    "PseudoDifferentiator",
    "BaselineObserver",
]


def _bad(name: str, message: str, value) -> ConfigError:
    """The error for argument ``name``: a ValueError whose text names it and shows the value."""
    try:
        value = np.asarray(value).tolist()
    except Exception:  # pragma: no cover - arbitrary objects keep their repr
        pass
    return ConfigError(name, message, value)


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _bad(name, "not numeric", value) from None
    if not np.all(np.isfinite(arr)):
        raise _bad(name, "non-finite entries", value)
    return arr


def gain_matrix(name: str, value, n: int, *, positive: bool = True) -> np.ndarray:
    """A gain as an (n, n) matrix: scalar -> s I, n values -> diag, (n, n) -> as given.

    With ``positive`` (the observer law needs a positive definite gain) every diagonal entry
    must be > 0, and a full matrix must be symmetric positive definite.

    Raises:
        ConfigError (a ValueError): wrong shape, non-finite, not positive (definite); the
            message names ``name`` and shows the value.
    """
    arr = _as_float_array(name, value)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
        diag = np.diag(arr)
    elif arr.shape == (n,):
        diag = arr
        arr = np.diag(arr)
    elif arr.shape == (n, n):
        diag = np.diag(arr)
        if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(arr).max())):
            raise _bad(name, "a full gain matrix must be symmetric", value)
        arr = 0.5 * (arr + arr.T)
    else:
        raise _bad(name, f"expected a scalar, {n} per-joint values or a {n}x{n} matrix", value)
    if positive:
        if np.any(diag <= 0.0):
            raise _bad(name, "must be positive", value)
        if np.any(np.linalg.eigvalsh(arr) <= 0.0):
            raise _bad(name, "must be positive definite", value)
    return arr.copy()


def velocity_cutoff_matrix(gain: np.ndarray, velocity_cutoff, n: int) -> np.ndarray:
    """The pseudo-differentiator cut-off as an (n, n) gain; default: the observer gain's
    largest eigenvalue (so the velocity is no slower than the observer itself)."""
    if velocity_cutoff is None:
        velocity_cutoff = float(np.linalg.eigvalsh(gain).max())
    return gain_matrix("velocity_cutoff", velocity_cutoff, n)


def per_joint(
    name: str,
    value,
    n: int,
    width: int | None = None,
    *,
    minimum: float | None = None,
    strict: bool = False,
) -> np.ndarray:
    """Per-joint values as (n,) (``width`` None) or (n, width) from a broadcastable input.

    ``width`` None: a scalar or n values. ``width`` w: w values shared by all joints, or an
    n x w list (one row per joint). ``minimum``: entries must be >= it (> it with ``strict``).

    Raises:
        ValueError: naming ``name`` and the value.
    """
    arr = _as_float_array(name, value)
    if width is None:
        if arr.ndim == 0:
            out = np.full(n, float(arr))
        elif arr.shape == (n,):
            out = arr.copy()
        else:
            raise _bad(name, f"expected a scalar or {n} per-joint values", value)
    else:
        if arr.ndim == 0:
            out = np.full((n, width), float(arr))
        elif arr.shape == (width,):
            out = np.tile(arr, (n, 1))
        elif arr.shape == (n, width):
            out = arr.copy()
        else:
            raise _bad(name, f"expected {width} values or {n} rows of {width} (one per joint)", value)
    if minimum is not None:
        bad = out <= minimum if strict else out < minimum
        if np.any(bad):
            rel = ">" if strict else ">="
            raise _bad(name, f"entries must be {rel} {minimum:g}", value)
    return out


def positive_scalar(name: str, value) -> float:
    """A finite, strictly positive scalar (a cut-off frequency, a time step).

    Raises:
        ValueError: naming ``name`` and the value.
    """
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise _bad(name, "expected a positive number", value)
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise _bad(name, "expected a positive finite number", value)
    return v


def model_values(model, theta=None, vv=None, vc=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model values an observer assumes: theta (default ``model.theta_nominal``), viscous
    and Coulomb friction coefficients (default zeros). Friction may be negative (the Phantom's
    identified vv is). This is how the thesis' "parameter variation" enters a baseline.

    Raises:
        ValueError: wrong length or non-finite, naming the argument.
    """
    n = model.n
    th = _as_float_array("theta", model.theta_nominal if theta is None else theta)
    if th.shape != (model.n_theta,):
        raise _bad("theta", f"expected {model.n_theta} values", theta)
    vv_ = np.zeros(n) if vv is None else per_joint("vv", vv, n)
    vc_ = np.zeros(n) if vc is None else per_joint("vc", vc, n)
    return th.copy(), vv_, vc_


class Decay:
    """Exact discrete transition of ``x' = -G x``: ``A(dt) = exp(-G dt)``, cached per dt.

    ``G`` symmetric positive definite (n, n); a diagonal G is exponentiated entry-wise, a full
    one through its eigendecomposition (computed once).
    """

    def __init__(self, G: np.ndarray) -> None:
        self.G = np.asarray(G, dtype=float)
        self._diag = bool(np.count_nonzero(self.G - np.diag(np.diag(self.G))) == 0)
        if self._diag:
            self._g = np.diag(self.G).copy()
        else:
            self._w, self._V = np.linalg.eigh(self.G)
        self._dt = None
        self._A = None

    def __call__(self, dt: float) -> np.ndarray:
        if dt != self._dt:
            if self._diag:
                self._A = np.diag(np.exp(-self._g * dt))
            else:
                self._A = (self._V * np.exp(-self._w * dt)) @ self._V.T
            self._dt = dt
        return self._A


class ZohLowPass:
    """First-order low-pass ``x' = G (u - x)``, exact for ``u`` held over each interval:
    ``x_k = A x_{k-1} + (I - A) u_k``, ``A = exp(-G dt)``; starts at zero."""

    def __init__(self, n: int, G: np.ndarray) -> None:
        self.n = n
        self._decay = Decay(G)
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros(self.n)

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        A = self._decay(dt)
        self.x = A @ self.x + u - A @ u
        return self.x


class PseudoDifferentiator:
    """Velocity and acceleration from positions: backward difference through a low-pass.

    ``qd_k = A qd_{k-1} + (I - A) (y_k - y_{k-1}) / dt``, ``A = exp(-G dt)`` (exact ZOH of
    ``G / (s + G)`` on the interval's mean velocity); ``qdd_k = (qd_k - qd_{k-1}) / dt``. The
    first sample initializes (qd = qdd = 0).

    Matched torque filter (:meth:`torque`): the control torque of the same interval passed
    through the same low-pass, so that torque and differentiated velocity carry the same lag.
    An observer that balances T_c against d(M qd)/dt built from the filtered velocity is
    otherwise biased by about (dT_c/dt) / G; with the matched filter the estimate becomes
    ``G / (s + G)`` of the true one (one more first-order lag, no bias).
    """

    def __init__(self, n: int, cutoff: np.ndarray) -> None:
        self.n = n
        self._decay = Decay(cutoff)
        self._tau = ZohLowPass(n, cutoff)
        self.reset()

    def reset(self) -> None:
        self._y = None
        self.qd = np.zeros(self.n)
        self.qdd = np.zeros(self.n)
        self._tau.reset()

    def step(self, y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        if self._y is None:
            self._y = y.copy()
            return self.qd, self.qdd
        A = self._decay(dt)
        raw = (y - self._y) / dt
        qd = A @ self.qd + raw - A @ raw
        self.qdd = (qd - self.qd) / dt
        self.qd = qd
        self._y = y.copy()
        return self.qd, self.qdd

    def torque(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """The matched low-pass of the torque applied over the last interval."""
        return self._tau.step(tau, dt)


class BaselineObserver(Estimator):
    """Common base: assumed model values, input checks, Estimate assembly.

    Subclasses call ``super().__init__(model, theta=..., vv=..., vc=...)`` and use
    :meth:`_inputs` and :meth:`_estimate`.
    """

    def __init__(self, model, *, theta=None, vv=None, vc=None) -> None:
        super().__init__(model)
        self.theta, self.vv, self.vc = model_values(model, theta, vv, vc)
        self._empty_derivs = np.zeros((0, self.n))

    def _friction(self, qd: np.ndarray) -> np.ndarray:
        """T_f of (3.10)/(3.18) at ``qd`` with the assumed coefficients."""
        return friction_torque(qd, self.vv, self.vc)

    def _inputs(self, y, tau_applied, dt) -> tuple[np.ndarray, np.ndarray, float]:
        """Checked copies of the step inputs (shapes and a positive dt; values may be NaN:
        a non-finite input makes the estimate unhealthy, it does not raise)."""
        n = self.n
        y = np.array(y, dtype=float).reshape(-1)
        tau = np.array(tau_applied, dtype=float).reshape(-1)
        if y.shape != (n,):
            raise ValueError(f"{self.name}: y must have {n} entries, got {y.shape[0]}")
        if tau.shape != (n,):
            raise ValueError(f"{self.name}: tau_applied must have {n} entries, got {tau.shape[0]}")
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"{self.name}: dt must be positive and finite, got {dt!r}")
        return y, tau, dt

    def _estimate(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        te: np.ndarray,
        innovation: np.ndarray | None = None,
        p_diag: np.ndarray | None = None,
        nis: float = 0.0,
        healthy: bool = True,
    ) -> Estimate:
        tf = self._friction(qd)
        innov = np.zeros(self.n) if innovation is None else innovation.copy()
        pd = np.zeros(0) if p_diag is None else p_diag
        # one finiteness check over everything reported (a NaN/inf anywhere -> unhealthy)
        ok = bool(healthy) and math.isfinite(nis) and bool(
            np.isfinite(np.concatenate((q, qd, qdd, te, innov, pd))).all()
        )
        return Estimate(
            q=q.copy(),
            qd=qd.copy(),
            qdd=qdd.copy(),
            te=te.copy(),
            tf=tf,
            theta=self.theta.copy(),
            vv=self.vv.copy(),
            vc=self.vc.copy(),
            te_derivs=self._empty_derivs.copy(),
            p_diag=pd.copy(),
            innovation=innov,
            nis=float(nis),
            contact=False,
            healthy=ok,
        )
