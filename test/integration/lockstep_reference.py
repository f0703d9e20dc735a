"""What a lockstep graph must equal (for the lockstep tests of test/integration and test/launch):
the offline runner on the same scenario, with every Estimate each side's estimator returned."""

from __future__ import annotations

import numpy as np

from eaob_teleop.bag import BagReader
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


def bag_messages(bag_dir) -> dict[str, list]:
    """Every message of the bag at ``bag_dir``, decoded, per topic in log order."""
    bag = BagReader(bag_dir)
    out: dict[str, list] = {}
    for m in bag.decoded_messages():
        out.setdefault(m.topic, []).append(m.msg)
    bag.close()
    return out


def max_differences(msgs: dict, off, kept: dict, commands=None) -> dict[str, float]:
    """max |bag - runner| per side and field: every Estimate field (against ``kept``), hw/torque
    and torque_cmd (the runner's tau), truth (q) and hw/encoder (y) of ``off``; each topic must
    hold one message per runner sample (asserted). ``commands``: keeps the torque_cmd messages
    it is true for (e.g. only a controller's signed ones when a stranger also published)."""
    worst: dict[str, float] = {}
    N = len(off.t)
    for s in SIDES:
        est = msgs[f"/{s}/estimate"]
        assert len(est) == N == len(kept[s]), (s, len(est), N)
        for m, ref in zip(est, kept[s]):
            for field, attr in ESTIMATE_FIELDS.items():
                got = np.array(getattr(m, field), dtype=float).ravel()
                d = float(np.max(np.abs(got - ref[attr]))) if got.size else 0.0
                worst[f"{s}.{field}"] = max(worst.get(f"{s}.{field}", 0.0), d)
        a = off.loops[s].arrays
        for topic, key, get in (("hw/torque", "tau", "effort"), ("torque_cmd", "tau", "effort"),
                                ("truth", "q", "position"), ("hw/encoder", "y", "position")):
            ms = msgs[f"/{s}/{topic}"]
            if topic == "torque_cmd" and commands is not None:
                ms = [m for m in ms if commands(m)]
            got = np.array([getattr(m, get) for m in ms])
            assert got.shape == a[key].shape, (s, topic, got.shape)
            worst[f"{s}.{topic}"] = float(np.max(np.abs(got - a[key])))
    return worst
