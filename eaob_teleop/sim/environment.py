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

Hot path: each environment works on Python float lists (``_te``), which for n <= 6 is several
times faster than numpy on tiny arrays; ``torque`` wraps it.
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
    "ENVIRONMENT_TYPES",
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


#: scenario-file ``type`` -> class (constructor keywords are the file's keys, n is the model's)
ENVIRONMENT_TYPES: dict[str, type[Environment]] = {
    "spring_wall": SpringWall,
    "pulse": PulseTrain,
    "square_wave": SquareWave,
    "raised_cosine": RaisedCosine,
}


def build_environment(specs: list[dict] | None, n: int) -> Environment:
    """Build the environment of a scenario: a list of ``{type: ..., <keywords>}`` entries, summed.

    ``None`` or an empty list is free motion.
    """
    if not specs:
        return NoEnvironment(n)
    parts = []
    for spec in specs:
        spec = dict(spec)
        kind = spec.pop("type")
        parts.append(ENVIRONMENT_TYPES[kind](n, **spec))
    return parts[0] if len(parts) == 1 else SumEnvironment(parts)


def _floats(x) -> list[float]:
    if type(x) is np.ndarray:
        return x.tolist()
    return [float(v) for v in x]
