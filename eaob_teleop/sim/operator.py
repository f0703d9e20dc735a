"""The human operator on the master: force-source profiles of the thesis and an impedance hand.

Sign. T_h is the operator's torque on the master's joints, positive when the hand pushes along
+q (thesis (4.5a): ``M qdd + ... = T_m + T_h``). The plant and the observers use (3.9),
``M qdd + ... = T_c - T_ext``, so on the master ``T_ext = -T_h``. An :class:`Operator` is an
:class:`~eaob_teleop.sim.environment.Environment` whose ``torque`` is that ``T_ext = -T_h``, so
a :class:`~eaob_teleop.sim.plant.Plant` takes it as the master's environment unchanged;
:meth:`Operator.human_torque` returns T_h itself.

Truth. ``human_torque`` (and an environment's ``torque``) are the simulator's truth, for metrics
and recordings only. Observers and controllers never read them: they see encoder positions and
the packets of the other side.

Profiles (force sources, they do not react to the device):

- :class:`FilteredStepForce`: a step of ``amplitude`` at ``start`` through the critically damped
  pre-filter ``w^2 / (s + w)^2`` (thesis 4.3.4.3.1: 2 N through ``4 / (s^2 + 4 s + 4)``, w = 2).
  The filter is evaluated by its exact discretization (:class:`CriticallyDampedFilter`): for a
  step input that is exact at every t, ``A (1 - e^{-w t} (1 + w t))``.
- :class:`SineForce`: ``amplitude sin(freq (t - start) + phase)`` (4.4.3: 0.7 sin t).
- :class:`RectifiedSineForce`: ``amplitude (s + |s|)``, s = sin(freq (t - start) + phase) (4.5.4:
  T_h1 = sin t + |sin t|, T_h2 = 0.5 (sin t + |sin t|): amplitude [1, 0.5]).

``space="joint"`` (default): the amplitude is per joint and T_h is the profile (4.4.3, 4.5.4
give joint torques). ``space="task"``: the amplitude is per task axis of ``model.fk`` and
``T_h = J(q)^T f_h`` (4.3.4 gives f_h1, f_h2 "in Z_m1 and Z_m2 directions", (4.6a)).

Reacting operator: :class:`ImpedanceHand`, a spring-damper pulling the master toward an intended
motion, ``T_h = K_h (q_int - q) + B_h (qd_int - qd)`` in joint space, or
``f_h = K_h (x_int - fk(q)) + B_h (xd_int - J qd)``, ``T_h = J^T f_h`` in task space, with an
optional force limit (a person's strength). Force feedback on the master changes q and so T_h,
as a hand does.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ..checks import number
from ..errors import ConfigError
from .environment import Environment, _floats
from .trajectory import SumOfSines, build_trajectory, check_terms

__all__ = [
    "CriticallyDampedFilter",
    "Operator",
    "FilteredStepForce",
    "SineForce",
    "RectifiedSineForce",
    "ImpedanceHand",
    "SumOperator",
    "OPERATOR_TYPES",
    "build_operator",
]


class CriticallyDampedFilter:
    """``y = w^2 / (s + w)^2 u`` (unit DC gain; ``4 / (s^2 + 4 s + 4)`` for w = 2), exact ZOH.

    State x = [y, y'], ``x' = A x + B u`` with A = [[0, 1], [-w^2, -2 w]], B = [0, w^2]. For an
    input held over a step h the exact discretization is ``x+ = Phi(h) x + Gamma(h) u`` with

        Phi(h)   = e^{-w h} [[1 + w h, h], [-w^2 h, 1 - w h]]
        Gamma(h) = [1 - e^{-w h} (1 + w h), w^2 h e^{-w h}]

    so a step input gives ``y(t) = 1 - e^{-w t} (1 + w t)`` exactly, whatever the steps.

    Args:
        omega: w > 0 (rad/s); the thesis' filter has w = 2 (bandwidth 2 rad/s).
        n: channels filtered in parallel.
    """

    def __init__(self, omega: float = 2.0, n: int = 1) -> None:
        self.omega = float(omega)
        if not (math.isfinite(self.omega) and self.omega > 0):
            raise ValueError(f"omega: must be > 0, got {omega!r}")
        self.n = int(n)
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros((2, self.n))   # rows y, y'

    @property
    def y(self) -> np.ndarray:
        return self.x[0].copy()

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi(h), Gamma(h)) of the exact discretization."""
        w = self.omega
        e = math.exp(-w * h)
        Phi = e * np.array([[1.0 + w * h, h], [-w * w * h, 1.0 - w * h]])
        Gamma = np.array([1.0 - e * (1.0 + w * h), w * w * h * e])
        return Phi, Gamma

    def step(self, u, h: float) -> np.ndarray:
        """Advance by h with the input u held; returns y at the end."""
        Phi, Gamma = self.matrices(float(h))
        u = np.broadcast_to(np.asarray(u, dtype=float), (self.n,))
        self.x = Phi @ self.x + np.outer(Gamma, u)
        return self.y


def _per_axis(name: str, value, m: int) -> np.ndarray:
    if value is None or isinstance(value, (bool, str)):
        raise ConfigError(name, f"expected a scalar or {m} values", value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, f"expected a scalar or {m} values", value) from None
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ConfigError(name, f"expected a scalar or {m} values", value)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, "non-finite entry", value)
    return arr


class Operator(Environment):
    """Base of the operators: ``human_torque(t, q, qd) -> T_h`` (n,); as an environment its
    ``torque`` is ``-T_h`` (the master's T_ext of (3.9)). Never in contact."""

    def __init__(self, model, space: str = "joint") -> None:
        super().__init__(model.n)
        if not isinstance(space, str) or space not in ("joint", "task"):
            raise ConfigError("space", "expected joint or task", space)
        self.model = model
        self.space = space
        self.m = self.n if space == "joint" else int(np.asarray(model.fk(np.zeros(model.n))).size)

    def _th(self, t: float, q: list[float], qd: list[float]) -> list[float]:
        raise NotImplementedError

    def _te(self, t, q, qd):
        return [-v for v in self._th(t, q, qd)]

    def human_torque(self, t: float, q, qd) -> np.ndarray:
        """T_h (n,), positive along +q (truth, for metrics only)."""
        return np.array(self._th(float(t), _floats(q), _floats(qd)))

    def _to_joint(self, f: np.ndarray, q: list[float]) -> list[float]:
        if self.space == "joint":
            return f.tolist()
        return (self.model.jacobian(np.array(q)).T @ f).tolist()     # T_h = J^T f_h (4.6a)


class _Profile(Operator):
    def __init__(self, model, amplitude, *, space: str = "joint", start: float = 0.0) -> None:
        super().__init__(model, space)
        self.amplitude = _per_axis("amplitude", amplitude, self.m)
        self.start = float(number("start", start))

    def profile(self, t: float) -> float:
        raise NotImplementedError

    def force(self, t: float) -> np.ndarray:
        """The profile value per axis (joint torques or task forces), ``amplitude * profile(t)``."""
        return self.amplitude * self.profile(float(t))

    def _th(self, t, q, qd):
        return self._to_joint(self.force(t), q)


class FilteredStepForce(_Profile):
    """``amplitude`` step at ``start`` through ``omega^2 / (s + omega)^2`` (thesis 4.3.4)."""

    def __init__(self, model, amplitude, *, omega: float = 2.0, space: str = "joint",
                 start: float = 0.0) -> None:
        super().__init__(model, amplitude, space=space, start=start)
        self.filter = CriticallyDampedFilter(number("omega", omega, minimum=0.0, strict=True))

    def profile(self, t: float) -> float:
        if t <= self.start:
            return 0.0
        _, Gamma = self.filter.matrices(t - self.start)   # exact discretization from rest
        return float(Gamma[0])


class SineForce(_Profile):
    """``amplitude sin(freq (t - start) + phase)`` for t >= start (thesis 4.4.3: 0.7 sin t)."""

    def __init__(self, model, amplitude, *, freq: float = 1.0, phase: float = 0.0,
                 space: str = "joint", start: float = 0.0) -> None:
        super().__init__(model, amplitude, space=space, start=start)
        self.freq, self.phase = float(number("freq", freq)), float(number("phase", phase))

    def profile(self, t: float) -> float:
        return 0.0 if t < self.start else math.sin(self.freq * (t - self.start) + self.phase)


class RectifiedSineForce(SineForce):
    """``amplitude (s + |s|)``, s = sin(freq (t - start) + phase) (thesis 4.5.4)."""

    def profile(self, t: float) -> float:
        s = super().profile(t)
        return s + abs(s)


class ImpedanceHand(Operator):
    """A spring-damper hand pulling the master toward an intended motion.

    Joint space: ``T_h = K_h (q_int - q) + B_h (qd_int - qd)``. Task space:
    ``f_h = K_h (x_int - fk(q)) + B_h (xd_int - J(q) qd)``, ``T_h = J^T f_h``.

    Args:
        model: the master's (true) model, for fk / J in task space.
        stiffness, damping: K_h, B_h per axis (N m/rad, N m s/rad or N/m, N s/m), >= 0.
        intended: q_int(t) / x_int(t) as a :class:`~eaob_teleop.sim.trajectory.SumOfSines` or its
            scenario form (a list, one ``{offset, sines: [...]}`` per axis).
        space: ``"joint"`` (default) or ``"task"``.
        force_limit: |T_h,i| (joint) or |f_h,i| (task) <= force_limit_i; None: no limit.
    """

    def __init__(self, model, stiffness, damping, intended, *, space: str = "joint",
                 force_limit=None) -> None:
        super().__init__(model, space)
        self.stiffness = _per_axis("stiffness", stiffness, self.m)
        self.damping = _per_axis("damping", damping, self.m)
        if np.any(self.stiffness < 0) or np.any(self.damping < 0):
            raise ConfigError("stiffness", "stiffness and damping must be >= 0",
                              [self.stiffness.tolist(), self.damping.tolist()])
        if not isinstance(intended, SumOfSines):
            check_terms(intended, "intended")
            intended = build_trajectory(intended)
        self.intended = intended
        if self.intended.n != self.m:
            raise ConfigError("intended", f"expected {self.m} axes ({space} space), got "
                              f"{self.intended.n}", has_value=False)
        self.force_limit = None if force_limit is None else _per_axis("force_limit", force_limit,
                                                                      self.m)
        if self.force_limit is not None and np.any(self.force_limit <= 0):
            raise ConfigError("force_limit", "must be > 0", force_limit)

    def force(self, t: float, q, qd) -> np.ndarray:
        """T_h (joint) or f_h (task) before the J^T mapping."""
        x_int, xd_int, _ = self.intended.evaluate(float(t))
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if self.space == "joint":
            x, xd = q, qd
        else:
            x, xd = np.asarray(self.model.fk(q), dtype=float), self.model.jacobian(q) @ qd
        f = self.stiffness * (x_int - x) + self.damping * (xd_int - xd)
        if self.force_limit is not None:
            f = np.clip(f, -self.force_limit, self.force_limit)
        return f

    def _th(self, t, q, qd):
        return self._to_joint(self.force(t, q, qd), q)


class SumOperator(Operator):
    """The sum of operators on the same model (e.g. a hand plus a push profile)."""

    def __init__(self, parts: list[Operator]) -> None:
        if not parts:
            raise ConfigError("operator", "needs at least one part", has_value=False)
        super().__init__(parts[0].model, "joint")
        if any(p.n != self.n for p in parts):
            raise ConfigError("operator", "parts have different n", [p.n for p in parts])
        self.parts = list(parts)

    def _th(self, t, q, qd):
        out = self.parts[0]._th(t, q, qd)
        for p in self.parts[1:]:
            out = [a + b for a, b in zip(out, p._th(t, q, qd))]
        return out


#: scenario ``operator.type`` -> class (keywords are the file's keys; the model is the master's)
OPERATOR_TYPES: dict[str, type[Operator]] = {
    "filtered_step": FilteredStepForce,
    "sine": SineForce,
    "rectified_sine": RectifiedSineForce,
    "impedance_hand": ImpedanceHand,
}


def build_operator(spec, model, *, key: str = "operator") -> Operator:
    """The operator of a scenario: ``{type: ..., <keywords>}`` or a list of them (summed).

    Examples (thesis)::

        {type: filtered_step, amplitude: [2.0, 2.0], omega: 2.0, space: task}     # 4.3.4
        {type: sine, amplitude: 0.7}                                             # 4.4.3
        {type: rectified_sine, amplitude: [1.0, 0.5]}                            # 4.5.4
        {type: impedance_hand, stiffness: 50, damping: 2,
         intended: [{offset: 0, sines: [{amp: 0.5, freq: 1}]}]}

    Raises:
        ConfigError: unknown type or keyword, or a bad value (naming ``key.<name>``).
    """
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(key, "expected a mapping with 'type' (or a non-empty list of them)",
                              spec)
        parts = [build_operator(s, model, key=f"{key}.{i}") for i, s in enumerate(spec)]
        return parts[0] if len(parts) == 1 else SumOperator(parts)
    if not isinstance(spec, dict):
        raise ConfigError(key, "expected a mapping with 'type' (or a list of them)", spec)
    spec = dict(spec)
    known = ", ".join(OPERATOR_TYPES)
    if "type" not in spec:
        raise ConfigError(f"{key}.type", f"missing required key; one of {known}", has_value=False)
    kind = spec.pop("type")
    if not isinstance(kind, str) or kind not in OPERATOR_TYPES:
        raise ConfigError(f"{key}.type", f"unknown operator type; known: {known}", kind)
    cls = OPERATOR_TYPES[kind]
    params = [p for p in list(inspect.signature(cls.__init__).parameters.values())[2:]
              if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    names = {p.name for p in params}
    for k in spec:
        if k not in names:
            raise ConfigError(f"{key}.{k}", f"unknown key for {kind}; known: "
                              f"{', '.join(sorted(names | {'type'}))}", spec[k])
    for p in params:
        if p.default is inspect.Parameter.empty and p.name not in spec:
            raise ConfigError(f"{key}.{p.name}", f"required for {kind}", has_value=False)
    try:
        return cls(model, **spec)
    except ConfigError as exc:
        text = str(exc)
        if exc.key and text.startswith(exc.key + ": "):
            text = text[len(exc.key) + 2:]
        raise ConfigError(f"{key}.{exc.key}" if exc.key else key, text, exc.value,
                          has_value=False) from None
    except (TypeError, ValueError) as exc:
        msg = " ".join(str(exc).split())
        head, sep, rest = msg.partition(": ")
        if sep and head in names:
            raise ConfigError(f"{key}.{head}", rest, has_value=False) from None
        raise ConfigError(key, f"{kind}: {msg}", has_value=False) from None
