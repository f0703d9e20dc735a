"""Boundary validation shared by the delay, loss and channel constructors and ``build_channel``.

Every failure is a :class:`~eaob_teleop.errors.ConfigError` naming the key and the bad value.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError

__all__ = ["number", "probability", "boolean", "choice", "mapping", "join"]


def join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def number(key: str, v, *, minimum: float | None = None, strict: bool = False,
           allow_inf: bool = False) -> float:
    """A finite real (bools are not numbers), optionally ``>= minimum`` (``> minimum`` if strict)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(key, "expected a number", v)
    x = float(v)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ConfigError(key, "non-finite value", v)
    if minimum is not None and (x < minimum or (strict and x == minimum)):
        if minimum == 0 and not strict:
            raise ConfigError(key, "must not be negative", v)
        raise ConfigError(key, f"must be {'>' if strict else '>='} {minimum:g}", v)
    return x


def probability(key: str, v) -> float:
    """A probability in [0, 1]."""
    x = number(key, v)
    if not 0.0 <= x <= 1.0:
        raise ConfigError(key, "probability must be in [0, 1]", v)
    return x


def boolean(key: str, v) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise ConfigError(key, "expected true or false", v)
    return bool(v)


def choice(key: str, v, options) -> str:
    if not isinstance(v, str) or v not in options:
        raise ConfigError(key, f"expected one of {', '.join(options)}", v)
    return v


def mapping(key: str, v, allowed, required=()) -> dict:
    """``v`` as a dict with only ``allowed`` keys and every ``required`` key."""
    if not isinstance(v, dict):
        raise ConfigError(key, "expected a mapping", v)
    for k in v:
        if k not in allowed:
            raise ConfigError(join(key, str(k)), f"unknown key; known: {', '.join(sorted(allowed))}",
                              v[k])
    for k in required:
        if k not in v:
            raise ConfigError(join(key, k), "missing required key", has_value=False)
    return v
