"""Input gating shared by the nodes (no rclpy): bad input is rejected and counted, never passed on.

A sample is accepted only if every vector has the expected length, every entry is finite, and its
stamp is strictly newer than the last accepted one (out-of-order and duplicate stamps rejected)
and not older than ``max_gap_s`` behind it (a stale stamp after a gap means the interval the
sample closes is unknown). Counters say why each rejection happened; the nodes publish them on
/diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["InputGate", "Rejections"]


@dataclass
class Rejections:
    """Counts of rejected samples by reason."""

    size: int = 0
    non_finite: int = 0
    out_of_order: int = 0
    gap: int = 0

    @property
    def total(self) -> int:
        return self.size + self.non_finite + self.out_of_order + self.gap

    def as_dict(self) -> dict[str, int]:
        return {"rejected_size": self.size, "rejected_non_finite": self.non_finite,
                "rejected_out_of_order": self.out_of_order, "rejected_gap": self.gap}


@dataclass
class InputGate:
    """Accept or reject time-stamped vector samples.

    Args:
        sizes: expected length per field name, e.g. ``{"position": 3, "effort": 3}``.
        max_gap_s: largest accepted interval since the last accepted sample (s); a larger one is
            rejected and resets the stream (the next sample is treated as the first).
    """

    sizes: dict[str, int]
    max_gap_s: float = 0.1
    rejected: Rejections = field(default_factory=Rejections)
    accepted: int = 0
    last_stamp_ns: int | None = None

    def check(self, stamp_ns: int, **fields) -> tuple[bool, float | None]:
        """Return (accepted, dt since the last accepted sample or None for the first)."""
        for name, n in self.sizes.items():
            v = fields.get(name)
            if v is None or len(v) != n:
                self.rejected.size += 1
                return False, None
        for name in self.sizes:
            if not all(math.isfinite(x) for x in fields[name]):
                self.rejected.non_finite += 1
                return False, None
        if self.last_stamp_ns is not None:
            if stamp_ns <= self.last_stamp_ns:
                self.rejected.out_of_order += 1
                return False, None
            dt = (stamp_ns - self.last_stamp_ns) * 1e-9
            if dt > self.max_gap_s:
                self.rejected.gap += 1
                self.last_stamp_ns = None
                return False, None
        else:
            dt = None
        self.last_stamp_ns = stamp_ns
        self.accepted += 1
        return True, dt

    def reset(self) -> None:
        self.last_stamp_ns = None


def as_array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)
