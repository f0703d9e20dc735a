"""Block-buffered draws from a numpy Generator (a scalar ``rng.random()`` costs far more than a
list index). The sequence is fully determined by the Generator's seed and the order of the
calls, so a seeded run is repeatable.

Findings: docs/findings/network.md#_random
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_generator", "Uniform01"]

_BLOCK = 1024


def as_generator(rng) -> np.random.Generator:
    """``rng`` as a Generator: a Generator passes through, anything else goes to ``default_rng``."""
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


class _Buffered:
    """Floats drawn ``block`` at a time by ``draw(block)`` (a bound Generator method)."""

    __slots__ = ("rng", "_draw", "_buf", "_i", "_block")

    def __init__(self, rng: np.random.Generator, draw, block: int) -> None:
        self.rng = rng
        self._draw = draw
        self._block = int(block)
        self._buf: list[float] = []
        self._i = 0

    def __call__(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self._draw(self._block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]


class Uniform01(_Buffered):
    """Uniform [0, 1) floats drawn ``block`` at a time from ``rng``."""

    __slots__ = ()

    def __init__(self, rng: np.random.Generator, block: int = _BLOCK) -> None:
        super().__init__(rng, rng.random, block)


class StandardNormal(_Buffered):
    """Standard normal floats drawn ``block`` at a time from ``rng``."""

    __slots__ = ()

    def __init__(self, rng: np.random.Generator, block: int = _BLOCK) -> None:
        super().__init__(rng, rng.standard_normal, block)
