"""Desired joint trajectories q_d(t) with analytic qd_d and qdd_d (for the computed-torque law).

:class:`SumOfSines`: per joint ``q_d,i(t) = offset_i + sum_j amp_ij sin(freq_ij t + phase_ij)``,
with ``freq`` the angular frequency in rad/s, so the thesis' "0.5 sin t" is one term
``amp 0.5, freq 1`` and 3.8.2's "0.3 sin t + 0.4 sin(0.6 t + 1.45 pi)" is two terms, the second
with ``phase_pi: 1.45`` (phase in units of pi; ``phase`` is in rad).

Scenario form (one entry per joint)::

    desired:
      - {offset: 0.0, sines: [{amp: 0.3, freq: 1.0}, {amp: 0.4, freq: 0.6, phase_pi: 1.45}]}
"""

from __future__ import annotations

import math

import numpy as np

from ..checks import join_key, mapping, number
from ..errors import ConfigError

__all__ = ["SumOfSines", "SINE_KEYS", "JOINT_KEYS", "build_trajectory", "check_terms"]

#: keys of one sine term and of one joint entry in a scenario file
SINE_KEYS = frozenset({"amp", "freq", "phase", "phase_pi"})
JOINT_KEYS = frozenset({"offset", "sines"})


class SumOfSines:
    """Sum of sines per joint, evaluated analytically (scalar ``t`` or an array of times).

    Args:
        amp, freq, phase: (n, m) arrays (m terms per joint; pad unused terms with amp 0).
        offset: (n,) constant offsets.
    """

    def __init__(self, amp, freq, phase, offset) -> None:
        self.amp = np.atleast_2d(np.asarray(amp, dtype=float))
        self.freq = np.atleast_2d(np.asarray(freq, dtype=float))
        self.phase = np.atleast_2d(np.asarray(phase, dtype=float))
        self.offset = np.asarray(offset, dtype=float).reshape(-1)
        n = self.offset.shape[0]
        for name in ("amp", "freq", "phase"):
            arr = getattr(self, name)
            if arr.shape[0] != n or arr.shape != self.amp.shape:
                raise ValueError(f"{name}: shape {arr.shape} does not match (n={n}, terms)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: non-finite entry in {arr.tolist()!r}")
        self.n = n

    @classmethod
    def from_terms(cls, joints: list[dict]) -> "SumOfSines":
        """From the scenario form: a list (one per joint) of ``{offset, sines: [{amp, freq, phase|phase_pi}]}``."""
        m = max([len(j.get("sines") or []) for j in joints] + [1])
        n = len(joints)
        amp, freq, phase = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m))
        offset = np.zeros(n)
        for i, joint in enumerate(joints):
            offset[i] = float(joint.get("offset", 0.0))
            for j, term in enumerate(joint.get("sines") or []):
                amp[i, j] = float(term.get("amp", 0.0))
                freq[i, j] = float(term.get("freq", 1.0))
                ph = float(term.get("phase", 0.0))
                if "phase_pi" in term:
                    ph += math.pi * float(term["phase_pi"])
                phase[i, j] = ph
        return cls(amp, freq, phase, offset)

    def evaluate(self, t):
        """(q_d, qd_d, qdd_d) at ``t``: each (n,) for scalar t, (len(t), n) for an array."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            arg = self.freq * float(t) + self.phase               # (n, m)
            s, c = np.sin(arg), np.cos(arg)
            q = self.offset + (self.amp * s).sum(axis=1)
            qd = (self.amp * self.freq * c).sum(axis=1)
            qdd = -(self.amp * self.freq**2 * s).sum(axis=1)
            return q, qd, qdd
        arg = t[:, None, None] * self.freq[None] + self.phase[None]   # (T, n, m)
        s, c = np.sin(arg), np.cos(arg)
        q = self.offset[None] + (self.amp[None] * s).sum(axis=2)
        qd = (self.amp[None] * self.freq[None] * c).sum(axis=2)
        qdd = -(self.amp[None] * self.freq[None] ** 2 * s).sum(axis=2)
        return q, qd, qdd

    __call__ = evaluate


def check_terms(joints, key: str = "") -> None:
    """Check the scenario form of :meth:`SumOfSines.from_terms` (a list, one ``{offset, sines:
    [{amp, freq, phase | phase_pi}]}`` per axis): a ConfigError names ``key.<i>.sines.<j>.amp``."""
    if not isinstance(joints, list) or not joints:
        raise ConfigError(key, "expected a list with one {offset, sines} entry per axis", joints)
    for i, joint in enumerate(joints):
        jk = join_key(key, i)
        mapping(jk, joint, JOINT_KEYS)
        number(join_key(jk, "offset"), joint.get("offset", 0.0))
        sines = joint.get("sines") or []
        if not isinstance(sines, list):
            raise ConfigError(join_key(jk, "sines"), "expected a list of {amp, freq, phase}", sines)
        for j, term in enumerate(sines):
            tk = join_key(join_key(jk, "sines"), j)
            mapping(tk, term, SINE_KEYS)
            if "phase" in term and "phase_pi" in term:
                raise ConfigError(tk, "give phase (rad) or phase_pi (units of pi), not both", term)
            for name in sorted(SINE_KEYS & set(term)):
                number(join_key(tk, name), term[name])


def build_trajectory(joints: list[dict]) -> SumOfSines:
    """The desired trajectory of a scenario's ``desired`` list."""
    return SumOfSines.from_terms(joints)
