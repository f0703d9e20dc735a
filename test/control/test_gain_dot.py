"""The laws' hot path multiplies a gain by a vector with ``ndarray.dot`` instead of ``@``: for a
C-contiguous float64 (n, n) gain and an (n,) vector both are one cblas_dgemv call, so the bits
are the same. This holds the laws' gains (``gain()``'s scalar, diagonal and full symmetric
forms) to that, on fresh vectors and on strided views like an Estimate's."""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.control._common import gain


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_dot_equals_matmul_on_gains(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n))
    for value in (0.8, rng.uniform(0.1, 3.0, n).tolist(), (a @ a.T).tolist()):
        K = gain("K", value, n)
        assert K.flags.c_contiguous
        for scale in (1e-9, 1e-3, 1.0, 1e4):
            buf = rng.standard_normal(4 * n) * scale
            for v in (buf[:n].copy(), buf[n:2 * n], buf[::4]):
                assert K.dot(v).tobytes() == (K @ v).tobytes()
                assert (-K).dot(v).tobytes() == (-K @ v).tobytes()
