"""Sensor models: the encoder the observers read (the only measurement, thesis (3.15b)).

``y = Q_r(q) + eta``: quantization to the encoder resolution ``r`` (round to the nearest count),
then additive Gaussian noise eta ~ N(0, noise_var) per joint from a seeded numpy Generator, so a
run is repeatable and every observer of a comparison sees the same noise realization.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Encoder"]


class Encoder:
    """Joint encoder: quantization, then additive white Gaussian noise.

    Args:
        n: number of joints.
        resolution: count size in rad, scalar or (n,); ``None`` (or 0) is an ideal encoder.
        noise_var: variance of the additive noise, rad^2, scalar or (n,); 0 disables it.
        rng: ``numpy.random.Generator`` (or an int seed); the noise draws come only from it.

    Raises:
        ValueError: negative or non-finite resolution / variance, wrong length.
    """

    def __init__(self, n: int, resolution=None, noise_var=0.0, rng=None) -> None:
        self.n = int(n)
        res = np.zeros(self.n) if resolution is None else _vec("resolution", resolution, self.n)
        var = _vec("noise_var", noise_var, self.n)
        self.resolution = res
        self.noise_var = var
        self._quantize = bool(np.any(res > 0))
        self._res_safe = np.where(res > 0, res, 1.0)
        self._std = np.sqrt(var)
        self._noisy = bool(np.any(var > 0))
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._buf = np.empty(self.n)

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """Round ``q`` to the nearest count (joints with resolution 0 pass unchanged)."""
        q = np.asarray(q, dtype=float)
        if not self._quantize:
            return q.copy()
        return np.where(self.resolution > 0, np.round(q / self._res_safe) * self._res_safe, q)

    def measure(self, q: np.ndarray) -> np.ndarray:
        """One reading y_k of the true position ``q`` (a new array)."""
        y = self.quantize(q)
        if self._noisy:
            # one draw of n standard normals per sample: same sequence for every observer
            y += self._std * self.rng.standard_normal(self.n)
        return y


def _vec(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or {n} values, got {arr.tolist()!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name}: entries must be finite and >= 0, got {arr.tolist()!r}")
    return arr
