"""What a lockstep graph must equal (for the lockstep tests of test/integration and test/launch):
the offline runner on the same scenario, with every Estimate each side's estimator returned."""

from __future__ import annotations

import numpy as np

from eaob_teleop.bag.schema import ESTIMATE_FIELDS
from eaob_teleop.run import bilateral as B
from eaob_teleop.scenario import assemble as A

SIDES = ("master", "slave")


def offline_with_estimates(cfg):
    """``(result, kept)``: run_bilateral on ``cfg`` and, per side, every Estimate as
    ``{attribute: flat array}`` (the estimators are wrapped to keep what they return)."""
    kept = {s: [] for s in SIDES}
    real = A.build_side_estimator

    def recording(cfg_, side, model=None, kernel=None):
        est, kind, params = real(cfg_, side, model, kernel)
        step = est.step

        def step_and_keep(y, tau, dt):
            e = step(y, tau, dt)
            kept[side].append({a: np.array(getattr(e, a), dtype=float).ravel() for a in ESTIMATE_FIELDS.values()})
            return e

        est.step = step_and_keep
        return est, kind, params

    A.build_side_estimator = recording
    try:
        result = B.run_bilateral(cfg, progress=False)
    finally:
        A.build_side_estimator = real
    return result, kept
