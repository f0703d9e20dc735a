"""Environments: the external torque T_e acting on the simulated arm, in joint space.

Sign convention of thesis (3.9): ``M qdd + C qd + g + T_f = T_c - T_e``, so a wall that pushes
back on a joint moving into it has T_e of the same sign as the penetration.

Every environment has ``torque(t, q, qd) -> T_e (n,)`` and ``in_contact(t, q, qd) -> bool (n,)``
(the truth contact, for metrics only: no observer or controller ever reads it). The plant
evaluates ``torque`` at every RK4 stage, so a stiff wall is integrated with the state it sees.

- :class:`SpringWall`: one-sided spring(-damper) wall per joint, the thesis' "T_e = k (q - q0)"
  environments (3.7.2.5.1.1, 4.4.3, 4.5.4); ``direction=-1`` for a wall on the negative side.
- :class:`PulseTrain`, :class:`SquareWave`: active torques switching between two levels
  (3.7 simulation 2, 3.8.4).
- :class:`RaisedCosine`: ``0.5 peak (1 - cos(2 pi t / period))``, a smooth active torque.
- :class:`SumEnvironment`: the sum of several (contact: any of them).
- :class:`HuntCrossleyWall`: one-sided Hunt-Crossley wall per joint,
  ``f = k x^e + lambda x^e xd`` with x the penetration (never pulling).
- :class:`TaskSpaceWall`: a plane in the tool's task space (``model.fk``), linear spring-damper or
  Hunt-Crossley along its normal, mapped to the joints by ``T_e = J(q)^T f_e`` (thesis (4.6b)).
  It needs the model, so :func:`build_environment` takes ``model=`` for it.

Truth: ``torque`` and ``in_contact`` are the simulator's truth (for metrics and recordings);
observers and controllers never read them.

Hot path: each environment works on Python float lists (``_te``), faster than numpy on tiny
arrays (n <= 6); ``torque`` wraps it.

Findings: docs/findings/sim.md#environment
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "Environment",
    "NoEnvironment",
    "SpringWall",
    "PulseTrain",
    "SquareWave",
    "RaisedCosine",
    "SumEnvironment",
    "HuntCrossleyWall",
    "TaskSpaceWall",
    "ENVIRONMENT_TYPES",
    "MODEL_ENVIRONMENT_TYPES",
    "build_environment",
]


def _vec(name: str, value, n: int) -> list[float]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or {n} values, got {np.asarray(value).tolist()!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite entry in {arr.tolist()!r}")
    return arr.tolist()


class Environment:
    """Base: zero torque, never in contact. Subclasses implement :meth:`_te` and :meth:`_contact`."""

    def __init__(self, n: int) -> None:
        self.n = int(n)

    def _te(self, t: float, q: list[float], qd: list[float]) -> list[float]:
        return [0.0] * self.n

    def _contact(self, t: float, q: list[float], qd: list[float]) -> list[bool]:
        return [False] * self.n

    def torque(self, t: float, q, qd) -> np.ndarray:
        """External torque T_e (n,) at time ``t`` and state (q, qd)."""
        return np.array(self._te(float(t), _floats(q), _floats(qd)))

    def in_contact(self, t: float, q, qd) -> np.ndarray:
        """Truth contact flag per joint (n,) bool (for metrics only)."""
        return np.array(self._contact(float(t), _floats(q), _floats(qd)), dtype=bool)

    def __add__(self, other: "Environment") -> "SumEnvironment":
        return SumEnvironment([self, other])


class NoEnvironment(Environment):
    """Free motion everywhere."""


class SpringWall(Environment):
    """One-sided spring-damper wall per joint.

    For joint i with direction d_i = +1 (wall at q0_i, free for q_i <= q0_i):
    ``T_e,i = k_i (q_i - q0_i) + b_i qd_i`` while ``d_i (q_i - q0_i) > 0``, else 0. With d_i = -1 the
    wall is on the negative side (penetration ``q_i < q0_i``). The damping term never lets the wall
    pull (``d_i T_e,i >= 0`` is enforced), as a real surface can only push.

    Args:
        n: joints.
        stiffness: k_i >= 0 (N m / rad), scalar or (n,); 0 with damping 0 means no wall there.
        position: q0_i (rad), scalar or (n,).
        damping: b_i >= 0 (N m s / rad), scalar or (n,).
        direction: +1 or -1 per joint (scalar or (n,)).
    """

    def __init__(self, n: int, stiffness, position, damping=0.0, direction=1) -> None:
        super().__init__(n)
        self.stiffness = _vec("stiffness", stiffness, self.n)
        self.position = _vec("position", position, self.n)
        self.damping = _vec("damping", damping, self.n)
        self.direction = _vec("direction", direction, self.n)
        for name in ("stiffness", "damping"):
            if any(v < 0 for v in getattr(self, name)):
                raise ValueError(f"{name}: entries must be >= 0, got {getattr(self, name)!r}")
        if any(d not in (1.0, -1.0) for d in self.direction):
            raise ValueError(f"direction: entries must be +1 or -1, got {self.direction!r}")
        self._active = [k > 0 or b > 0 for k, b in zip(self.stiffness, self.damping)]
        self._rows = list(zip(self.stiffness, self.position, self.damping, self.direction, self._active))

    def _te(self, t, q, qd):
        out = []
        for (k, q0, b, d, act), qi, qdi in zip(self._rows, q, qd):
            pen = qi - q0
            if act and d * pen > 0.0:
                te = k * pen + b * qdi
                out.append(te if d * te > 0.0 else 0.0)
            else:
                out.append(0.0)
        return out

    def _contact(self, t, q, qd):
        return [act and d * (qi - q0) > 0.0 for (k, q0, b, d, act), qi in zip(self._rows, q)]


class _TwoLevel(Environment):
    """Periodic torque: ``high`` for the first ``duty`` fraction of each period after ``start``."""

    def __init__(self, n, high, low, period, duty, start, contact_threshold) -> None:
        super().__init__(n)
        self.high = _vec("peak", high, self.n)
        self.low = _vec("low", low, self.n)
        self.period = float(period)
        self.duty = float(duty)
        self.start = float(start)
        self.contact_threshold = float(contact_threshold)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period: must be > 0, got {period!r}")
        if not (0.0 <= self.duty <= 1.0):
            raise ValueError(f"duty: must be in [0, 1], got {duty!r}")
        if not math.isfinite(self.start):
            raise ValueError(f"start: must be finite, got {start!r}")
        if not (math.isfinite(self.contact_threshold) and self.contact_threshold >= 0):
            raise ValueError(f"contact_threshold: must be >= 0, got {contact_threshold!r}")
        self._on_time = self.duty * self.period

    def is_high(self, t: float) -> bool:
        if t < self.start:
            return False
        return math.fmod(t - self.start, self.period) < self._on_time

    def _te(self, t, q, qd):
        if t < self.start:
            return [0.0] * self.n
        return list(self.high) if self.is_high(t) else list(self.low)

    def _contact(self, t, q, qd):
        thr = self.contact_threshold
        return [abs(v) > thr for v in self._te(t, q, qd)]


class PulseTrain(_TwoLevel):
    """Pulse train: ``peak`` for ``duty * period`` at the start of every period from ``start``, else 0.

    Contact (truth) where ``|T_e| > contact_threshold`` (default: while the pulse is on).
    """

    def __init__(self, n, peak, period, duty=0.5, start=0.0, contact_threshold=0.0) -> None:
        super().__init__(n, peak, 0.0, period, duty, start, contact_threshold)


class SquareWave(_TwoLevel):
    """Square wave: ``level`` for the first ``duty`` of each period from ``start``, ``low`` after.

    Before ``start`` the torque is 0. Contact (truth) where ``|T_e| > contact_threshold``.
    """

    def __init__(self, n, level, duty, period, start=0.0, low=0.0, contact_threshold=0.0) -> None:
        super().__init__(n, level, low, period, duty, start, contact_threshold)


class RaisedCosine(Environment):
    """``T_e = 0.5 peak (1 - cos(2 pi (t - start) / period))`` for t >= start, else 0.

    Contact (truth) where ``|T_e| > contact_threshold`` (default 0: everywhere but the zeros).
    """

    def __init__(self, n, peak, period, start=0.0, contact_threshold=0.0) -> None:
        super().__init__(n)
        self.peak = _vec("peak", peak, self.n)
        self.period = float(period)
        self.start = float(start)
        self.contact_threshold = float(contact_threshold)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period: must be > 0, got {period!r}")
        if not (math.isfinite(self.contact_threshold) and self.contact_threshold >= 0):
            raise ValueError(f"contact_threshold: must be >= 0, got {contact_threshold!r}")
        self._w = 2.0 * math.pi / self.period

    def _te(self, t, q, qd):
        if t < self.start:
            return [0.0] * self.n
        s = 0.5 * (1.0 - math.cos(self._w * (t - self.start)))
        return [p * s for p in self.peak]

    def _contact(self, t, q, qd):
        thr = self.contact_threshold
        return [abs(v) > thr for v in self._te(t, q, qd)]


class SumEnvironment(Environment):
    """The sum of environments (same n); a joint is in contact when any part says so."""

    def __init__(self, parts: list[Environment]) -> None:
        parts = [p for p in parts]
        if not parts:
            raise ValueError("SumEnvironment: needs at least one part")
        n = parts[0].n
        if any(p.n != n for p in parts):
            raise ValueError(f"SumEnvironment: parts have different n: {[p.n for p in parts]}")
        super().__init__(n)
        self.parts = parts

    def _te(self, t, q, qd):
        out = self.parts[0]._te(t, q, qd)
        for p in self.parts[1:]:
            out = [a + b for a, b in zip(out, p._te(t, q, qd))]
        return out

    def _contact(self, t, q, qd):
        out = self.parts[0]._contact(t, q, qd)
        for p in self.parts[1:]:
            out = [a or b for a, b in zip(out, p._contact(t, q, qd))]
        return out


class HuntCrossleyWall(Environment):
    """One-sided Hunt-Crossley wall per joint.

    With penetration ``x_i = d_i (q_i - q0_i) > 0`` and its rate ``xd_i = d_i qd_i``:
    ``f_i = k_i x_i^e_i + lambda_i x_i^e_i xd_i``, clipped at 0 (the wall only pushes), and
    ``T_e,i = d_i f_i`` (sign of (3.9): the same sign as the penetration). Unlike a linear
    spring-damper the force is continuous at first contact (x^e -> 0).

    Args:
        n: joints.
        stiffness: k_i >= 0 (N m / rad^e), scalar or (n,).
        position: q0_i (rad).
        exponent: e_i > 0 (typically 1 to 1.5), default 1.5.
        damping: lambda_i >= 0 (N m s / rad^(e+1)), default 0.
        direction: +1 (wall on the positive side) or -1 per joint.
    """

    def __init__(self, n: int, stiffness, position, exponent=1.5, damping=0.0, direction=1) -> None:
        super().__init__(n)
        self.stiffness = _vec("stiffness", stiffness, self.n)
        self.position = _vec("position", position, self.n)
        self.exponent = _vec("exponent", exponent, self.n)
        self.damping = _vec("damping", damping, self.n)
        self.direction = _vec("direction", direction, self.n)
        for name in ("stiffness", "damping"):
            if any(v < 0 for v in getattr(self, name)):
                raise ValueError(f"{name}: entries must be >= 0, got {getattr(self, name)!r}")
        if any(v <= 0 for v in self.exponent):
            raise ValueError(f"exponent: entries must be > 0, got {self.exponent!r}")
        if any(d not in (1.0, -1.0) for d in self.direction):
            raise ValueError(f"direction: entries must be +1 or -1, got {self.direction!r}")
        self._rows = list(zip(self.stiffness, self.position, self.exponent, self.damping,
                              self.direction))

    def _te(self, t, q, qd):
        out = []
        for (k, q0, e, lam, d), qi, qdi in zip(self._rows, q, qd):
            x = d * (qi - q0)
            if x > 0.0 and (k > 0.0 or lam > 0.0):
                xe = x ** e
                f = k * xe + lam * xe * d * qdi
                out.append(d * f if f > 0.0 else 0.0)
            else:
                out.append(0.0)
        return out

    def _contact(self, t, q, qd):
        return [(k > 0.0 or lam > 0.0) and d * (qi - q0) > 0.0
                for (k, q0, e, lam, d), qi in zip(self._rows, q)]


class TaskSpaceWall(Environment):
    """A plane wall in the tool's task space, pushing along its normal.

    The wall fills ``nu . (x - p) > 0`` (``nu`` the unit normal pointing into the wall, ``p`` a
    point of the surface, ``x = model.fk(q)``). With penetration ``delta = nu . (x - p) > 0`` and
    rate ``delta_dot = nu . (J(q) qd)`` the normal force magnitude is

        linear:         f = k delta + b delta_dot
        hunt_crossley:  f = k delta^e + b delta^e delta_dot

    clipped at 0 (it only pushes). The wall's force on the tool is ``-f nu``; in the thesis'
    (4.6b) sign ``f_e = f nu`` and the joint torque is ``T_e = J(q)^T f_e`` (sign of (3.9)). For
    4.3.4's ``f_e1 = 5 (Z_s1 - 1.0)`` (one-sided): ``normal=[1, 0], point=[1, 0], stiffness=5``.

    Contact (truth): every joint is flagged while delta > 0.

    Args:
        model: the arm's (true) model: ``fk`` and ``jacobian``.
        normal: nu (m-vector of fk's size), normalized here.
        point: p on the surface (m).
        stiffness: k >= 0 (N/m, or N/m^e).
        damping: b >= 0 (N s/m, or the Hunt-Crossley lambda), default 0.
        contact_model: ``"linear"`` (default) or ``"hunt_crossley"``.
        exponent: e > 0 for Hunt-Crossley (default 1.5).
    """

    def __init__(self, model, normal, point, stiffness, damping=0.0, contact_model="linear",
                 exponent=1.5) -> None:
        super().__init__(model.n)
        self.model = model
        m = int(np.asarray(model.fk(np.zeros(model.n))).size)
        nu = np.asarray(normal, dtype=float).reshape(-1)
        p = np.asarray(point, dtype=float).reshape(-1)
        if nu.shape != (m,) or p.shape != (m,):
            raise ValueError(f"normal, point: expected {m} values each (fk size), got "
                             f"{np.asarray(normal).tolist()!r}, {np.asarray(point).tolist()!r}")
        norm = float(np.linalg.norm(nu))
        if not (np.all(np.isfinite(nu)) and np.all(np.isfinite(p)) and norm > 0):
            raise ValueError(f"normal: must be finite and non-zero, got {nu.tolist()!r}")
        self.normal = nu / norm
        self.point = p
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.exponent = float(exponent)
        for name in ("stiffness", "damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be >= 0, got {v!r}")
        if not (math.isfinite(self.exponent) and self.exponent > 0):
            raise ValueError(f"exponent: must be > 0, got {exponent!r}")
        if contact_model not in ("linear", "hunt_crossley"):
            raise ValueError(f"contact_model: expected linear or hunt_crossley, "
                             f"got {contact_model!r}")
        self.contact_model = contact_model

    def penetration(self, q) -> float:
        """delta = nu . (fk(q) - p) (m); > 0 inside the wall."""
        x = np.asarray(self.model.fk(np.asarray(q, dtype=float)))
        return float(self.normal @ (x - self.point))

    def force(self, t: float, q, qd) -> np.ndarray:
        """f_e = f nu, the task-space force of (4.6b) (m,); zero outside the wall."""
        q = np.asarray(q, dtype=float)
        delta = self.penetration(q)
        if delta <= 0.0:
            return np.zeros_like(self.normal)
        J = self.model.jacobian(q)
        rate = float(self.normal @ (J @ np.asarray(qd, dtype=float)))
        if self.contact_model == "linear":
            f = self.stiffness * delta + self.damping * rate
        else:
            de = delta ** self.exponent
            f = self.stiffness * de + self.damping * de * rate
        return max(f, 0.0) * self.normal

    def _te(self, t, q, qd):
        q = np.asarray(q, dtype=float)
        f_e = self.force(t, q, qd)
        if not np.any(f_e):
            return [0.0] * self.n
        return (self.model.jacobian(q).T @ f_e).tolist()            # T_e = J^T f_e (4.6b)

    def _contact(self, t, q, qd):
        return [self.penetration(q) > 0.0] * self.n


#: scenario-file ``type`` -> class (constructor keywords are the file's keys, n is the model's)
ENVIRONMENT_TYPES: dict[str, type[Environment]] = {
    "spring_wall": SpringWall,
    "pulse": PulseTrain,
    "square_wave": SquareWave,
    "raised_cosine": RaisedCosine,
    "hunt_crossley": HuntCrossleyWall,
}

#: types that need the arm's model (task space): ``type`` -> class taking ``model`` first
MODEL_ENVIRONMENT_TYPES: dict[str, type[Environment]] = {
    "task_space_wall": TaskSpaceWall,
}


def build_environment(specs: list[dict] | None, n: int, model=None) -> Environment:
    """Build the environment of a scenario: a list of ``{type: ..., <keywords>}`` entries, summed.

    ``None`` or an empty list is free motion. Joint-space types (:data:`ENVIRONMENT_TYPES`) are
    built with ``n``; task-space types (:data:`MODEL_ENVIRONMENT_TYPES`, e.g. ``task_space_wall``)
    need ``model`` (the arm's true model, with ``model.n == n``).

    Raises:
        ValueError: a task-space type without ``model``, or a model of another size.
    """
    if not specs:
        return NoEnvironment(n)
    if model is not None and model.n != n:
        raise ValueError(f"model: has n={model.n}, expected n={n}")
    parts = []
    for spec in specs:
        spec = dict(spec)
        kind = spec.pop("type")
        if kind in MODEL_ENVIRONMENT_TYPES:
            if model is None:
                raise ValueError(f"environment type {kind!r} needs the arm's model (model=...)")
            parts.append(MODEL_ENVIRONMENT_TYPES[kind](model, **spec))
            continue
        parts.append(ENVIRONMENT_TYPES[kind](n, **spec))
    return parts[0] if len(parts) == 1 else SumEnvironment(parts)


def _floats(x) -> list[float]:
    if type(x) is np.ndarray:
        return x.tolist()
    return [float(v) for v in x]
