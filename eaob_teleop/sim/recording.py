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

    def estimate(self, k: int, est) -> None:
        a = self.a
        a["est_q"][k] = est.q
        a["est_qd"][k] = est.qd
        a["est_qdd"][k] = est.qdd
        a["est_te"][k] = est.te
        a["est_tf"][k] = est.tf
        a["est_theta"][k] = est.theta
        a["est_vv"][k] = est.vv
        a["est_vc"][k] = est.vc
        a["est_nis"][k] = est.nis
        a["est_contact"][k] = est.contact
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
