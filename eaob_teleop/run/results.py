"""What a run returns: :class:`LoopResult` (one estimator's recorded loop), :class:`Result` (a
single-arm run) and the names of the recorded series; :class:`~eaob_teleop.run.bilateral.BilateralResult`
is the bilateral one."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..scenario import Scenario

__all__ = ["LoopResult", "Result", "TRUTH_FIELDS", "EST_FIELDS"]


@dataclass
class LoopResult:
    """One estimator's recorded run.

    Attributes:
        name, kind: estimator key and kind.
        loop: "own" (it drove the controller) or the name of the loop it rode along.
        arrays: recorded series, cut at ``samples`` rows (see :data:`TRUTH_FIELDS`, :data:`EST_FIELDS`).
        stable: False if the loop stopped early.
        failure: why it stopped ("" if it ran to the end).
        t_end_s: time of the last recorded sample.
        wall_time_s: wall time of the loop (host and riders share it).
        estimates_theta, estimates_friction: whether theta / vv, vc are estimator states.
    """

    name: str
    kind: str
    loop: str
    arrays: dict
    stable: bool = True
    failure: str = ""
    t_end_s: float = 0.0
    wall_time_s: float = 0.0
    estimates_theta: bool = False
    estimates_friction: bool = False

    @property
    def samples(self) -> int:
        return int(self.arrays["t"].shape[0])


@dataclass
class Result:
    """A scenario run: the loops, the desired trajectory and the metrics dict (metrics.json)."""

    scenario: Scenario
    t: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray
    loops: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    @property
    def stable(self) -> bool:
        return all(lp.stable for lp in self.loops.values())


#: truth series of a loop, per sample (T rows)
TRUTH_FIELDS = ("q", "qd", "te", "tf", "contact", "y", "tau")
#: estimate series of a loop, per sample
EST_FIELDS = ("est_q", "est_qd", "est_qdd", "est_te", "est_tf", "est_theta", "est_vv", "est_vc",
              "est_p_diag", "est_innovation", "est_nis", "est_contact", "est_te_derivs")
