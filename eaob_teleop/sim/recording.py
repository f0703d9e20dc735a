"""Preallocated arrays for one loop's recorded series (truth and estimates), filled row by row."""

from __future__ import annotations

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """Preallocated arrays for one loop's series."""

    def __init__(self, T: int, n: int, n_theta: int, truth: bool) -> None:
        self.T, self.n = T, n
        self.a: dict[str, np.ndarray] = {}
        if truth:
            for f in ("q", "qd", "te", "tf", "y", "tau"):
                self.a[f] = np.full((T, n), np.nan)
            self.a["contact"] = np.zeros((T, n), dtype=bool)
        for f in ("est_q", "est_qd", "est_qdd", "est_te", "est_tf", "est_vv", "est_vc"):
            self.a[f] = np.full((T, n), np.nan)
        self.a["est_theta"] = np.full((T, n_theta), np.nan)
        self.a["est_nis"] = np.full(T, np.nan)
        self.a["est_contact"] = np.zeros(T, dtype=bool)
        self._pd = None
        self._td = None
        self._inn = None
        # the per-sample arrays of estimate(), bound once (not looked up by name every sample)
        self._est_rows = tuple(self.a[f] for f in ("est_q", "est_qd", "est_qdd", "est_te", "est_tf",
                                                   "est_theta", "est_vv", "est_vc", "est_nis",
                                                   "est_contact"))

    def estimate(self, k: int, est) -> None:
        a = self.a
        r_q, r_qd, r_qdd, r_te, r_tf, r_theta, r_vv, r_vc, r_nis, r_contact = self._est_rows
        r_q[k] = est.q
        r_qd[k] = est.qd
        r_qdd[k] = est.qdd
        r_te[k] = est.te
        r_tf[k] = est.tf
        r_theta[k] = est.theta
        r_vv[k] = est.vv
        r_vc[k] = est.vc
        r_nis[k] = est.nis
        r_contact[k] = est.contact
        pd = est.p_diag
        if self._pd is None:
            self._pd = a["est_p_diag"] = np.full((self.T, len(pd)), np.nan)
        if len(pd):
            self._pd[k] = pd
        inn = est.innovation
        if self._inn is None:
            self._inn = a["est_innovation"] = np.full((self.T, len(inn)), np.nan)
        if len(inn):
            self._inn[k] = inn
        td = est.te_derivs
        if td is not None and td.size:
            if self._td is None:
                self._td = a["est_te_derivs"] = np.full((self.T,) + td.shape, np.nan)
            self._td[k] = td

    def cut(self, samples: int) -> dict:
        return {k: v[:samples] for k, v in self.a.items()}
