"""``eaob-scenario run`` writes DIR/run.mcap + DIR/metadata.yaml: the run as the node graph records
it (eaob_teleop.run.bag). Read back with BagReader and compared with DIR/timeseries.npz; the
topic set, types and per-topic counts are those of the recorded sample session (lockstep graph)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eaob_teleop.bag import BagReader
from eaob_teleop.cli.scenario import main

ROOT = Path(__file__).resolve().parents[2]
SIDES = ("master", "slave")


def _ns(stamp) -> int:
    return int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])


@pytest.fixture(scope="module")
def bilateral(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["run", "sample_session", "--out", str(out), "--no-plots", "--quiet",
                 "--progress", "never"]) == 0
    with BagReader(out) as r:
        msgs: dict[str, list] = {}
        for m in r.decoded_messages(as_dict=True):
            msgs.setdefault(m.topic, []).append((m.t_ns, m.msg))
        types = {t: i.type for t, i in r.topics.items()}
        complete = r.complete
    return out, msgs, types, complete, np.load(out / "timeseries.npz")


def test_bag_files_and_counts(bilateral):
    out, msgs, types, complete, ts = bilateral
    assert complete and (out / "metadata.yaml").is_file() and (out / "run.mcap").is_file()
    N = ts["t"].size
    assert N == 3001
    counts = {t: len(v) for t, v in msgs.items()}
    for s in SIDES:
        for t in ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "hw/torque", "outbound"):
            assert counts[f"/{s}/{t}"] == N, (s, t)
    assert counts["/clock"] == N
    # what the lockstep graph delivers and publishes (bags/sample, the same scenario)
    assert counts["/master/inbound"] == counts["/slave/inbound"] == 2840
    assert counts["/relay/stats"] == 60
    if (ROOT / "bags" / "sample" / "metadata.yaml").is_file():
        with BagReader(ROOT / "bags" / "sample") as sample:
            graph = {t: i.type for t, i in sample.topics.items()
                     if t not in ("/diagnostics", "/master/ready", "/slave/ready")}
            assert types == graph
            assert {t: c for t, c in sample.counts.items() if t in graph} == counts


def test_values_equal_the_timeseries(bilateral):
    _, msgs, _, _, ts = bilateral
    N = ts["t"].size
    stamps = [k * 1_000_000 for k in range(N)]
    for s in SIDES:
        for topic in ("hw/encoder", "truth", "joint_states", "estimate", "hw/torque"):
            assert [_ns(m["header"]["stamp"]) for _, m in msgs[f"/{s}/{topic}"]] == stamps
            assert [t for t, _ in msgs[f"/{s}/{topic}"]] == stamps
        col = lambda topic, field: np.array([m[field] for _, m in msgs[f"/{s}/{topic}"]])  # noqa: E731
        tol = dict(rtol=0, atol=1e-12)
        np.testing.assert_allclose(col("hw/encoder", "position"), ts[f"{s}.y"], **tol)
        np.testing.assert_allclose(col("truth", "position"), ts[f"{s}.q"], **tol)
        np.testing.assert_allclose(col("truth", "velocity"), ts[f"{s}.qd"], **tol)
        np.testing.assert_allclose(col("truth", "effort"), ts[f"{s}.te"], **tol)
        np.testing.assert_allclose(col("hw/torque", "effort"), ts[f"{s}.tau"], **tol)
        np.testing.assert_allclose(col("torque_cmd", "effort"), ts[f"{s}.tau"], **tol)
        js_eff = col("joint_states", "effort")
        np.testing.assert_allclose(js_eff[1:], ts[f"{s}.tau"][:-1], **tol)   # tau_{k-1} applied
        assert np.all(js_eff[0] == 0.0)
        for field, key in (("position", "est_q"), ("velocity", "est_qd"), ("acceleration", "est_qdd"),
                           ("external_torque", "est_te"), ("theta", "est_theta"),
                           ("covariance_diagonal", "est_p_diag"), ("innovation", "est_innovation")):
            np.testing.assert_allclose(col("estimate", field), ts[f"{s}.{key}"], **tol, err_msg=field)
        np.testing.assert_allclose(col("estimate", "nis"), ts[f"{s}.est_nis"], **tol)
        assert np.array_equal(col("estimate", "contact"), ts[f"{s}.est_contact"])
        est = [m for _, m in msgs[f"/{s}/estimate"]]
        assert {(m["role"], m["estimator"], m["healthy"]) for m in est} == {(s, "ieaob1", True)}
        assert np.all(np.abs(col("estimate", "innovation")).max(axis=0) > 0)
        out = [m for _, m in msgs[f"/{s}/outbound"]]
        assert [m["seq"] for m in out] == list(range(N)) and {m["header"]["frame_id"] for m in out} == {s}
        np.testing.assert_allclose(np.array([m["torque"] for m in out]), ts[f"{s}.est_te"], **tol)
    # inbound: the packet each controller used is the newest delivered by then = remote_seq
    for s, other in (("master", "slave"), ("slave", "master")):
        inbound = msgs[f"/{s}/inbound"]
        seqs = [m["seq"] for _, m in inbound]
        assert seqs == sorted(set(seqs)) and {m["header"]["frame_id"] for _, m in inbound} == {other}
        t_in = np.array([t for t, _ in inbound])
        used = np.full(N, -1)
        idx = np.searchsorted(t_in, stamps, side="right") - 1
        used[idx >= 0] = np.array(seqs)[idx[idx >= 0]]
        np.testing.assert_array_equal(used, ts[f"{s}.remote_seq"])
        for t, m in inbound[::97]:                 # payload = the sender's estimate at send time
            k = m["seq"]
            assert _ns(m["send_stamp"]) == k * 1_000_000 <= t
            np.testing.assert_allclose(m["position"], ts[f"{other}.est_q"][k], rtol=0, atol=1e-12)


def test_no_bag_and_single_arm(tmp_path):
    assert main(["run", "thesis_3_7_sim1", "--out", str(tmp_path / "nb"), "--no-plots", "--quiet",
                 "--no-bag", "--set", "duration_s=0.2", "--progress", "never"]) == 0
    assert not (tmp_path / "nb" / "run.mcap").exists() and not (tmp_path / "nb" / "metadata.yaml").exists()
    out = tmp_path / "arm"
    assert main(["run", "thesis_3_7_sim1", "--out", str(out), "--no-plots", "--quiet",
                 "--set", "duration_s=0.2", "--progress", "never"]) == 0
    ts = np.load(out / "timeseries.npz")
    with BagReader(out) as r:
        counts = r.counts
        loops = sorted({t.split("/")[2] for t in counts if t.startswith("/arm/")})
        assert loops and all(counts[f"/arm/{lp}/estimate"] == 201 for lp in loops)
        own = [lp for lp in loops if f"/arm/{lp}/truth" in counts]
        assert own and all(counts[f"/arm/{lp}/hw/torque"] == 201 for lp in own)
        lp = own[0]
        te = np.array([m.msg["external_torque"] for m in r.decoded_messages(f"/arm/{lp}/estimate", as_dict=True)])
        q = np.array([m.msg["position"] for m in r.decoded_messages(f"/arm/{lp}/truth", as_dict=True)])
    np.testing.assert_allclose(te, ts[f"{lp}.est_te"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q, ts[f"{lp}.q"], rtol=0, atol=1e-12)
