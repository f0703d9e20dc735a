"""Validation of covariance arguments (Q, R, P0) at the boundary: config load, parameter set.

A covariance is given as its diagonal (length ``size``) or as a full matrix (``size`` x ``size``,
nested or flattened row-major). Errors are :class:`ValueError` naming the argument and value.
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_covariance", "as_vector"]


def _short(value) -> str:
    text = repr(value if not isinstance(value, np.ndarray) else value.tolist())
    return text if len(text) <= 120 else text[:117] + "..."


def as_vector(name: str, value, size: int) -> np.ndarray:
    """A finite float vector of length ``size``; a scalar is broadcast."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected {size} values, got {arr.size}: {_short(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite entry in {_short(value)}")
    return arr.copy()


def as_covariance(name: str, value, size: int, *, positive: bool = False) -> np.ndarray:
    """Return a full symmetric (size, size) covariance from a diagonal or a full matrix.

    Args:
        name: argument name for error messages (e.g. ``"Q"``).
        value: diagonal (size,), scalar, full matrix (size, size) or flattened (size*size,).
        size: state or measurement dimension.
        positive: require positive definiteness (R, whose inverse the update needs).

    Raises:
        ValueError: wrong length, non-finite, negative diagonal, asymmetric or indefinite.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.ndim == 1 and arr.size == size * size and size > 1:
        arr = arr.reshape(size, size)
    if arr.ndim == 1:
        if arr.size != size:
            raise ValueError(
                f"{name}: expected {size} diagonal entries (or {size}x{size}), "
                f"got {arr.size}: {_short(value)}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: non-finite entry in {_short(value)}")
        if np.any(arr < 0.0):
            bad = int(np.flatnonzero(arr < 0.0)[0])
            raise ValueError(f"{name}: negative variance {float(arr[bad])!r} at index {bad}")
        if positive and np.any(arr <= 0.0):
            bad = int(np.flatnonzero(arr <= 0.0)[0])
            raise ValueError(f"{name}: variance must be > 0, got {float(arr[bad])!r} at index {bad}")
        return np.diag(arr)
    if arr.shape != (size, size):
        raise ValueError(f"{name}: expected shape ({size}, {size}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite entry in {_short(value)}")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-15):
        raise ValueError(f"{name}: matrix is not symmetric")
    eig_min = float(np.linalg.eigvalsh(arr).min())
    scale = max(float(np.abs(arr).max()), 1e-300)
    if eig_min < -1e-12 * scale or (positive and eig_min <= 0.0):
        raise ValueError(f"{name}: matrix is not positive {'definite' if positive else 'semidefinite'} "
                         f"(smallest eigenvalue {eig_min:.3e})")
    return arr.copy()
