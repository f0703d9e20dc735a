"""Boundary checks of scenario and parameter files: each returns the checked value or raises
:class:`~eaob_teleop.errors.ConfigError` naming the dotted key and the value.

One validator set for the scenario schema (:mod:`eaob_teleop.scenario.validate`) and the
per-module schemas that validate their own sections (laws, operators, environments).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from .errors import ConfigError

__all__ = ["is_number", "number", "boolean", "numeric_array", "vector", "matrix_or_diag",
           "check_min", "mapping", "join_key", "check_finite_tree"]


def is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def number(key: str, v, *, minimum: float | None = None, strict: bool = False,
            integer: bool = False, maximum: float | None = None) -> float | int:
    if not is_number(v):
        raise ConfigError(key, "expected a number", v)
    if integer:
        if float(v) != int(v):
            raise ConfigError(key, "expected an integer", v)
        v = int(v)
    if not math.isfinite(float(v)):
        raise ConfigError(key, "non-finite value", v)
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise ConfigError(key, f"must be {'>' if strict else '>='} {minimum:g}", v)
    if maximum is not None and v > maximum:
        raise ConfigError(key, f"must be <= {maximum:g}", v)
    return v


def boolean(key: str, v) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(key, "expected true or false", v)
    return v


def numeric_array(key: str, v) -> np.ndarray:
    def check(x, path):
        if isinstance(x, (list, tuple)):
            for i, e in enumerate(x):
                check(e, path)
        elif not is_number(x):
            raise ConfigError(key, "expected numbers", v)

    check(v, key)
    try:
        arr = np.asarray(v, dtype=float)
    except ValueError:
        raise ConfigError(key, "ragged nested list", v) from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, "non-finite value", v)
    return arr


def vector(key: str, v, size: int, *, scalar_ok: bool = True, minimum: float | None = None,
            strict: bool = False, what: str = "") -> list[float]:
    """A vector of ``size`` entries (a scalar broadcasts when ``scalar_ok``)."""
    arr = numeric_array(key, v)
    if arr.ndim == 0:
        if not scalar_ok:
            raise ConfigError(key, f"expected a list of {size} values{what}", v)
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ConfigError(key, f"expected {size} values{what}" + (" or a scalar" if scalar_ok else "")
                          + f", got {arr.size}", v)
    check_min(key, arr, v, minimum, strict)
    return arr.tolist()


def matrix_or_diag(key: str, v, size: int, *, minimum: float = 0.0, strict: bool = False,
                    what: str = "") -> list:
    """A covariance / gain: scalar, diagonal (size,), full (size, size) or flattened size*size."""
    arr = numeric_array(key, v)
    if arr.ndim == 0:
        check_min(key, arr.reshape(1), v, minimum, strict)
        return float(arr)
    if arr.ndim == 1 and arr.size == size:
        check_min(key, arr, v, minimum, strict)
        return arr.tolist()
    if arr.ndim == 1 and arr.size == size * size and size > 1:
        arr = arr.reshape(size, size)
    if arr.shape == (size, size):
        check_min(key, np.diag(arr), v, minimum, strict)
        return arr.tolist()
    raise ConfigError(key, f"expected a scalar, {size} diagonal entries{what} or a {size}x{size} matrix, "
                      f"got shape {list(arr.shape)}", v)


def check_min(key, arr, v, minimum, strict):
    if minimum is None:
        return
    bad = arr <= minimum if strict else arr < minimum
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        if minimum == 0 and not strict:
            raise ConfigError(key, f"negative entry {arr[i]:g} at index {i}", v)
        raise ConfigError(key, f"entry {arr[i]:g} at index {i} must be {'>' if strict else '>='} {minimum:g}", v)


def mapping(key: str, v, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
    if not isinstance(v, dict):
        raise ConfigError(key, "expected a mapping", v)
    allowed = set(allowed)
    for k in v:
        if k not in allowed:
            raise ConfigError(join_key(key, k), f"unknown key; known: {', '.join(sorted(allowed))}", v[k])
    for k in required:
        if k not in v:
            raise ConfigError(join_key(key, k), "missing required key", has_value=False)
    return v


def join_key(prefix: str, k) -> str:
    return f"{prefix}.{k}" if prefix else str(k)


def check_finite_tree(key: str, v) -> None:
    """Reject NaN / inf anywhere (before the specific checks run)."""
    if isinstance(v, dict):
        for k, e in v.items():
            check_finite_tree(join_key(key, k), e)
    elif isinstance(v, list):
        for i, e in enumerate(v):
            if isinstance(e, (dict, list)):
                check_finite_tree(join_key(key, i), e)
            elif is_number(e) and not math.isfinite(float(e)):
                raise ConfigError(key, "non-finite value", v)
    elif is_number(v) and not math.isfinite(float(v)):
        raise ConfigError(key, "non-finite value", v)


# --------------------------------------------------------------------------------------------
# estimators
# --------------------------------------------------------------------------------------------
