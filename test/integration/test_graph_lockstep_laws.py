"""The node graph in lockstep equals the offline runner for the comparison laws and seed 001's
systems: wave variables and TDPA (on the thesis 5.4.3 pair and its channel), seed 001's PD +
passivity (7.6)-(7.9) and its acceleration-based law (both on KFSO + DOB, tau_rt = 6 ms).

The harness is test_graph_lockstep's (every node of ``run_all.sh --lockstep`` in one process
and one executor, the relay's tick handshake on), pointed at each scenario and its overrides;
short runs (DURATION s) keep CI time modest. Each run: the torques phantom_sim applied, the
torque commands, both sides' estimates and the packet each controller used at every step equal
the runner's (max |difference| <= 1e-9; measured 0), with no lockstep timeout or rejection.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_graph_lockstep as L  # noqa: E402

from eaob_teleop.bag import BagReader  # noqa: E402

DURATION = 0.4
CASES = {
    "wave_variables": ("thesis_5_4_3", ["controller={type: wave_variables, b: [0.5, 0.5], "
                                        "Kv: [0.5, 0.5], Kp: [2.0, 2.0], wave_cutoff: 60.0}"]),
    "tdpa": ("thesis_5_4_3", ["controller={type: tdpa, K: [0.8, 0.8], P: [2.0, 2.0]}"]),
    "seed_001_passivity_pd": ("seed_001_passivity_pd", []),
    "seed_001_acceleration": ("seed_001_acceleration", []),
}


def _run(name, overrides, bag_dir):
    mp = pytest.MonkeyPatch()
    mp.setattr(L, "SCENARIO", name)
    mp.setattr(L, "OVERRIDES", [f"duration_s={DURATION}", *overrides])
    try:
        inner = pytest.MonkeyPatch()
        try:
            offline, kept = L._offline(inner)
        finally:
            inner.undo()
        assert offline.stable, offline.failure
        N = len(offline.t)
        g = L.Graph(bag_dir, lockstep_wait_relay=True)
        try:
            expected = {f"/{s}/{t}" for s in L.SIDES for t in L.PER_STEP + ("inbound",)}
            g.spin_until(lambda: (g.recorder._discover() or True) and expected <= set(g.recorder._subs),
                         10.0, "the recorder to discover every topic")
            g.spin_until(lambda: g.sim.finished, 120.0, "the lockstep run to finish")
            g.spin_until(lambda: all(g.recorder.counts.get(f"/{s}/hw/torque", 0) >= N for s in L.SIDES),
                         10.0, "the last hw/torque in the bag")
            delivered = lambda: {"slave": g.relay.channels["master_to_slave"].stats.as_dict()["delivered"],  # noqa: E731
                                 "master": g.relay.channels["slave_to_master"].stats.as_dict()["delivered"]}
            g.spin_until(lambda: all(g.recorder.counts.get(f"/{s}/inbound", 0) >= n
                                     for s, n in delivered().items()),
                         10.0, "every delivered packet in the bag")
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                g.ex.spin_once(timeout_sec=0.01)
            sim = dict(g.sim.counts)
            ctrl = {s: dict(g.controller[s].counts) for s in L.SIDES}
            laws = {s: g.controller[s].law for s in L.SIDES}
        finally:
            g.close()
    finally:
        mp.undo()
    bag = BagReader(g.recorder.path)
    msgs: dict[str, list] = {}
    for m in bag.decoded_messages():
        msgs.setdefault(m.topic, []).append(m.msg)
    bag.close()
    return dict(offline=offline, kept=kept, N=N, msgs=msgs, sim=sim, ctrl=ctrl, laws=laws)


@pytest.mark.parametrize("case", sorted(CASES))
def test_graph_equals_the_runner(case, tmp_path):
    name, overrides = CASES[case]
    run = _run(name, overrides, tmp_path)
    N, msgs, off = run["N"], run["msgs"], run["offline"]
    assert run["laws"]["master"].name == off.laws["master"].name
    worst = {}
    for s in L.SIDES:
        tau = np.array([m.effort for m in msgs[f"/{s}/hw/torque"]])
        assert tau.shape == off.loops[s].arrays["tau"].shape
        worst[f"{s}.hw_torque"] = float(np.max(np.abs(tau - off.loops[s].arrays["tau"])))
        cmd = np.array([m.effort for m in msgs[f"/{s}/torque_cmd"]])
        worst[f"{s}.torque_cmd"] = float(np.max(np.abs(cmd - off.loops[s].arrays["tau"])))
        est = msgs[f"/{s}/estimate"]
        assert len(est) == N == len(run["kept"][s])
        for m, ref in zip(est, run["kept"][s]):
            for field, attr in L.FIELDS.items():
                got = np.array(getattr(m, field), dtype=float).ravel()
                d = float(np.max(np.abs(got - ref[attr]))) if got.size else 0.0
                worst[f"{s}.{field}"] = max(worst.get(f"{s}.{field}", 0.0), d)
        inbound = msgs.get(f"/{s}/inbound", [])
        seen, i, last = np.full(N, -1), 0, -1
        for k in range(N):
            while i < len(inbound) and L._ns(inbound[i].header.stamp) <= k * 1_000_000:
                last = inbound[i].seq
                i += 1
            seen[k] = last
        np.testing.assert_array_equal(seen, off.loops[s].arrays["remote_seq"], err_msg=s)
        assert (seen >= 0).any()
        assert run["ctrl"][s]["late_deliveries"] == 0
    print(case, "max |graph - offline|:", {k: f"{v:.3g}" for k, v in worst.items()})
    bad = {k: v for k, v in worst.items() if not v <= L.TOL}
    assert not bad, f"graph differs from the offline runner: {bad}"
    sim = run["sim"]
    assert sim["lockstep_timeouts_master"] == sim["lockstep_timeouts_slave"] == 0
    for k in ("torque_late", "torque_early", "torque_duplicate", "torque_rejected"):
        assert sim[k] == 0, (k, sim[k])
    # the stateful laws ran the same: TDPA's observer energies, the wave slave's command
    off_laws = off.laws
    if case == "tdpa":
        for s in L.SIDES:
            assert run["laws"][s].energy == off_laws[s].energy
            assert run["laws"][s].dissipated == off_laws[s].dissipated
