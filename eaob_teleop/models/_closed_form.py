"""Private helpers shared by the closed-form (analytic) models' hot paths.

The simulator calls ``forward_dynamics`` four times per RK4 substep and the observer calls
``linearization`` every step, so the analytic models work on Python floats (``math.sin`` on a
float is far cheaper than ``np.sin`` on a numpy scalar) and build numpy arrays once, at the end.

Findings: docs/findings/models.md#_closed_form
"""

from __future__ import annotations

import numpy as np

from eaob_teleop.models.base import Linearization

__all__ = ["floats", "pack_linearization"]


def floats(x) -> list[float]:
    """The entries of a 1-D array or sequence as Python floats (ints pass through unchanged)."""
    try:
        return x.tolist()  # numpy array: one C call
    except AttributeError:
        return [float(v) for v in x]


def pack_linearization(vals: list[float], n: int, n_theta: int) -> Linearization:
    """A :class:`Linearization` from one flat list ``qdd + Minv + dtau_dq + dtau_dqd + Y^T``.

    ``Minv``, ``dtau_dq`` and ``dtau_dqd`` are row-major; ``Y`` comes column by column (one
    column d tau/d theta_j after the other). One array is built, shape (1 + 3 n + n_theta, n);
    the fields are views into it (``Y`` is a transposed, Fortran-ordered view), and ``flat`` is
    the whole buffer as one vector.
    """
    buf = np.fromiter(vals, np.float64, len(vals)).reshape(1 + 3 * n + n_theta, n)
    i = n + 1
    j = i + n
    k = j + n
    return Linearization(buf[0], buf[1:i], buf[i:j], buf[j:k], buf[k:].T, buf.reshape(-1))
