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
        resolution: count size in rad, scalar or (n,); ``None`` (or 0) is an ideal encoder.
        noise_var: variance of the additive noise, rad^2, scalar or (n,); 0 disables it.
        rng: ``numpy.random.Generator`` (or an int seed); the noise draws come only from it,
            one ``standard_normal(n)`` per reading.
        n: number of joints; if omitted it is taken from a vector argument or from the first
            reading.

    Raises:
        ValueError: negative or non-finite resolution / variance, inconsistent lengths.
    """

    def __init__(self, resolution=None, noise_var=0.0, rng=None, n: int | None = None) -> None:
        self._resolution_arg = 0.0 if resolution is None else resolution
        self._noise_var_arg = noise_var
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.n = None
        self._quantize_all = False      # set with the size (_setup)
        self._shape = None
        sizes = {np.size(a) for a in (self._resolution_arg, noise_var) if np.ndim(a) > 0}
        if n is not None:
            self._setup(int(n))
        elif sizes:
            self._setup(sizes.pop() if len(sizes) == 1 else -1)
        else:
            # scalars only: validate now, size on the first reading
            _vec("resolution", self._resolution_arg, 1)
            _vec("noise_var", noise_var, 1)

    def _setup(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"resolution / noise_var: inconsistent lengths "
                             f"{np.asarray(self._resolution_arg).tolist()!r}, {np.asarray(self._noise_var_arg).tolist()!r}")
        self.n = n
        self.resolution = _vec("resolution", self._resolution_arg, n)
        self.noise_var = _vec("noise_var", self._noise_var_arg, n)
        self._quantize = bool(np.any(self.resolution > 0))
        self._quantize_all = bool(np.all(self.resolution > 0))
        self._res_safe = np.where(self.resolution > 0, self.resolution, 1.0)
        self._std = np.sqrt(self.noise_var)
        self._noisy = bool(np.any(self.noise_var > 0))
        self._shape = (n,)
        self._z = np.empty(n)           # the noise draw's buffer (measure)

    def quantize(self, q) -> np.ndarray:
        """Round ``q`` to the nearest count (joints with resolution 0 pass unchanged)."""
        q = np.asarray(q, dtype=float)
        if self.n is None:
            self._setup(q.shape[0])
        if not self._quantize:
            return q.copy()
        if self._quantize_all:  # the same expression as below, without the per-joint select
            return np.round(q / self._res_safe) * self._res_safe
        return np.where(self.resolution > 0, np.round(q / self._res_safe) * self._res_safe, q)

    def measure(self, q) -> np.ndarray:
        """One reading y_k of the true position ``q`` (a new array)."""
        if self._quantize_all and type(q) is np.ndarray and q.dtype == np.float64 \
                and q.shape == self._shape:
            # quantize's expression with in-place ufuncs (np.round at 0 decimals is np.rint):
            # the same roundings, no temporaries
            res = self._res_safe
            y = np.divide(q, res)
            np.rint(y, out=y)
            y *= res
        else:
            y = self.quantize(q)
        if self._noisy:
            # one draw of n standard normals per sample: same sequence for every observer
            # (standard_normal(out=) draws the same numbers as standard_normal(n), into a buffer)
            z = self.rng.standard_normal(out=self._z)
            z *= self._std
            y += z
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
