"""UD factorization for the UD-IEAOB, thesis 5.2.

P = U D U^T with U unit upper triangular and D diagonal. The time update (5.1f)
P~ = Phi P Phi^T + Gamma Q Gamma^T is refactored by modified weighted Gram-Schmidt on the rows
of W = [Phi U, Gamma] with weights diag(D, Q) ((5.2)-(5.7), Theorem 5.1); the measurement
update (5.1g) is processed one scalar measurement at a time by Bierman's algorithm
((5.8)-(5.11), Theorem 5.2). A full Q is factored Q = Uq Dq Uq^T (Gamma -> Gamma Uq); a full R
is decorrelated by its Cholesky factor (y -> L^-1 y, H -> L^-1 H), so every scalar update has
an independent noise.

Two implementations of the same algorithm: :func:`mwgs` / :func:`bierman` below in numpy, the
reference (and the path when the library is missing, ``KERNEL == "numpy"``), and ``ud_step`` of
``native/_ieaob_kernel.c`` (:mod:`eaob_teleop.native`), which the tests hold to it. Why the
kernel: MWGS is n sequential rounds, too many numpy calls for 1 kHz at 25 states
(docs/findings/estimation_kernels.md).

Findings: docs/findings/estimation.md#ud
"""

from __future__ import annotations

import numpy as np

from .ieaob_native import LIB, REASON

__all__ = ["udu", "mwgs", "bierman", "agee_turner", "UDStep", "KERNEL"]

_KERNEL_FN = LIB.ud_step if LIB is not None else None
#: which implementation is available by default: "c" (compiled kernel) or "numpy"
KERNEL = "c" if LIB is not None else "numpy"


def udu(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U-D factors of a symmetric positive semidefinite P (P = U diag(D) U^T)."""
    P = np.array(P, dtype=float)
    n = P.shape[0]
    U = np.eye(n)
    D = np.zeros(n)
    for j in range(n - 1, -1, -1):
        D[j] = P[j, j]
        if D[j] > 0.0:
            U[:j, j] = P[:j, j] / D[j]
        else:
            U[:j, j] = 0.0
        P[:j, :j] -= D[j] * np.outer(U[:j, j], U[:j, j])
    return U, D


def mwgs(W: np.ndarray, dw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U-D factors of W diag(dw) W^T by modified weighted Gram-Schmidt, (5.6)-(5.7)."""
    W = np.array(W, dtype=float)
    n = W.shape[0]
    U = np.eye(n)
    D = np.zeros(n)
    for j in range(n - 1, -1, -1):
        wd = dw * W[j]
        D[j] = W[j] @ wd                                  # (5.6)
        if D[j] <= 0.0:
            continue
        u = (W[:j] @ wd) / D[j]                           # (5.7)
        U[:j, j] = u
        W[:j] -= np.outer(u, W[j])
    return U, D


def bierman(U: np.ndarray, D: np.ndarray, x: np.ndarray, h: np.ndarray, r: float,
            resid: float) -> float:
    """Bierman's scalar measurement update (5.10)-(5.11) in place; returns h^T P h + r."""
    n = U.shape[0]
    f = U.T @ h
    v = D * f
    b = np.zeros(n)
    alpha = r + v[0] * f[0]                               # (5.10)
    D[0] *= r / alpha
    b[0] = v[0]
    for j in range(1, n):                                 # (5.11)
        alpha_prev = alpha
        alpha = alpha_prev + f[j] * v[j]
        D[j] *= alpha_prev / alpha
        p = -f[j] / alpha_prev
        u_old = U[:j, j].copy()
        U[:j, j] = u_old + b[:j] * p
        b[:j] += u_old * v[j]
        b[j] = v[j]
    x += b * (resid / alpha)                              # K = b / alpha_n
    return alpha


def agee_turner(U: np.ndarray, D: np.ndarray, c: float, a: np.ndarray) -> None:
    """Rank-one update U D U^T + c a a^T (c > 0) -> U D U^T in place (Agee-Turner; Bierman
    1977, "Factorization Methods for Discrete Sequential Estimation", V.3)."""
    a = np.array(a, dtype=float)
    for j in range(U.shape[0] - 1, 0, -1):
        s = a[j]
        if s == 0.0:
            continue
        dj = D[j] + c * s * s
        b = c * s / dj
        c = c * D[j] / dj
        D[j] = dj
        a[:j] -= s * U[:j, j]
        U[:j, j] += b * a[:j]
    D[0] += c * a[0] * a[0]


class UDStep:
    """One UD-IEAOB covariance step on persistent U, D buffers (C kernel or numpy).

    Args:
        nx: state size; nz: measurement size; H: (nz, nx) measurement matrix.
        kernel: "c", "numpy" or None (best available).
    """

    def __init__(self, nx: int, nz: int, H: np.ndarray, kernel: str | None = None) -> None:
        if kernel is None:
            kernel = KERNEL
        if kernel == "c" and _KERNEL_FN is None:
            raise ValueError(f"kernel: the compiled UD kernel is not available ({REASON})")
        if kernel not in ("c", "numpy"):
            raise ValueError(f"kernel: must be 'c' or 'numpy', got {kernel!r}")
        self.kernel = kernel
        self.nx, self.nz = nx, nz
        self.H = np.ascontiguousarray(H, dtype=float)
        self.U = np.eye(nx)
        self.D = np.zeros(nx)
        self._x = np.zeros(nx)
        self._G = np.zeros((nx, nx))
        self._q = np.zeros(nx)
        self._Phi = np.zeros((nx, nx))
        self._Hm = self.H.copy()
        self._r = np.zeros(nz)
        self._z = np.zeros(nz)
        self._out = np.zeros(nz + 1)
        # ud_step's work layout (see _ieaob_kernel.c), with room for the frozen-state terms
        self._work = np.zeros(2 * nx * nx + 12 * nx + nz * (2 * nx + 2 * nz + 1))
        self._R_cached: np.ndarray | None = None
        self._Q_cached: np.ndarray | None = None
        self._addr = [a.ctypes.data for a in (self.U, self.D, self._x, self._Phi, self._G, self._q,
                                              self._Hm, self._r, self._z, self._work, self._out)]

    def set_P(self, P: np.ndarray) -> None:
        U, D = udu(P)
        self.U[:] = U
        self.D[:] = D

    @property
    def P(self) -> np.ndarray:
        return (self.U * self.D) @ self.U.T

    def _noise(self, Gamma: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
        # process noise: diagonal Q goes straight in; a full Q is factored (Gamma -> Gamma Uq)
        if self._Q_cached is None or not np.array_equal(self._Q_cached, Q):
            off = Q - np.diag(np.diag(Q))
            if np.any(off):
                Uq, Dq = udu(Q)
                self._Uq = Uq
            else:
                self._Uq, Dq = None, np.diag(Q).copy()
            self._q[:] = Dq
            self._Q_cached = Q.copy()
        if self._Uq is None:
            self._G[:] = Gamma
        else:
            np.matmul(Gamma, self._Uq, out=self._G)
        # measurement noise: decorrelate a full R by its Cholesky factor
        if self._R_cached is None or not np.array_equal(self._R_cached, R):
            off = R - np.diag(np.diag(R))
            if np.any(off):
                Lr = np.linalg.cholesky(R)
                self._Linv = np.linalg.inv(Lr)
                self._Hm[:] = self._Linv @ self.H
                self._r[:] = 1.0
            else:
                self._Linv = None
                self._Hm[:] = self.H
                self._r[:] = np.diag(R)
            self._R_cached = R.copy()

    def step(self, x_pred: np.ndarray, Phi: np.ndarray, Gamma: np.ndarray, Q: np.ndarray,
             R: np.ndarray, y: np.ndarray, frozen: slice | None = None
             ) -> tuple[np.ndarray, np.ndarray, float]:
        """Time update with Phi, Gamma, Q, then the measurement update with y.

        ``frozen``: states that receive no correction (Schmidt consider update): the optimal
        update by Bierman, then x[frozen] restored and P += K_p S K_p^T added by Agee-Turner
        rank-one updates, since P_schmidt = P_opt + (K - K_c) S (K - K_c)^T with K_c = K whose
        frozen rows are zero.

        Returns:
            (posterior x, prior innovation variances (H P~ H^T + R)_ii, NIS).
        """
        self._noise(Gamma, Q, R)
        if self._Linv is not None:
            # prior innovation variances in the original measurement coordinates (full R only)
            HPhi, HG = self.H @ Phi, self.H @ Gamma
            S_full = np.diag((HPhi @ self.P @ HPhi.T) + (HG @ Q @ HG.T)) + np.diag(R)
        self._x[:] = x_pred
        self._z[:] = y if self._Linv is None else self._Linv @ y
        p0, p1 = (frozen.start, frozen.stop) if frozen is not None else (0, 0)
        if self.kernel == "c":
            self._Phi[:] = Phi
            _KERNEL_FN(self.nx, self.nx, self.nz, *self._addr, p0, p1)
            out = self._out
            S_diag = out[: self.nz].copy()
            nis = float(out[self.nz])
        else:
            W = np.hstack([Phi @ self.U, self._G])                    # (5.3)
            U, D = mwgs(W, np.concatenate([self.D, self._q]))         # (5.4)-(5.7)
            self.U[:] = U
            self.D[:] = D
            S_diag = np.einsum("lj,j,lj->l", self._Hm @ U, D, self._Hm @ U) + self._r
            if p1 > p0:
                PH = ((U * D) @ U.T) @ self._Hm.T                     # P~ H^T
                S = self._Hm @ PH + np.diag(self._r)
                Ls = np.linalg.cholesky(S)
                Kp = np.linalg.solve(S, PH[p0:p1].T).T
                x_frozen = self._x[p0:p1].copy()
            nis = 0.0
            for l in range(self.nz):
                h = self._Hm[l]
                resid = self._z[l] - h @ self._x
                alpha = bierman(self.U, self.D, self._x, h, self._r[l], resid)
                nis += resid * resid / alpha
            if p1 > p0:
                self._x[p0:p1] = x_frozen
                M = Kp @ Ls
                for l in range(self.nz):
                    a = np.zeros(self.nx)
                    a[p0:p1] = M[:, l]
                    agee_turner(self.U, self.D, 1.0, a)
        if self._Linv is not None:
            S_diag = S_full
        return self._x.copy(), S_diag, nis
