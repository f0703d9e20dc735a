"""eaob_teleop.replay.session: a recorded session as per-side numpy series.

Checked against an independent answer: a bag written from an offline bilateral run (whose
arrays are the truth of what the lockstep graph records), and the generic mcap_ros2 decoder for
the fast CDR path. Plus the committed sample bag (bags/sample/, a lockstep recording).
"""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.bag import BagReader
from eaob_teleop.replay.session import (MissingTopicError, _decode_fast, load_session,
                                     resolve_estimator, resolve_scenario)
from eaob_teleop.errors import ConfigError

from replay_data import ROOT, SAMPLE, write_session

SIDES = ("master", "slave")




def test_series_equal_the_run_sample_by_sample(offline, session):
    cfg, result, kept = offline
    T = result.t.size                                   # 301 samples
    assert T == 301
    for side in SIDES:
        a, sd = result.loops[side].arrays, session.sides[side]
        assert np.array_equal(sd.truth["stamp_ns"], np.arange(T) * 1_000_000)
        assert np.array_equal(sd.truth["position"], a["q"])
        assert np.array_equal(sd.truth["velocity"], a["qd"])
        assert np.array_equal(sd.truth["effort"], a["te"])
        assert np.array_equal(sd.joint_states["position"], a["y"])
        # joint_states effort = the torque applied over the interval ending at the sample
        assert np.array_equal(sd.joint_states["effort"][1:], a["tau"][:-1])
        assert np.all(sd.joint_states["effort"][0] == 0.0)
        assert np.array_equal(sd.torque["effort"], a["tau"])
        assert np.array_equal(sd.estimate["external_torque"], np.array([e.te for e in kept[side]]))
        assert np.array_equal(sd.estimate["covariance_diagonal"], np.array([e.p_diag for e in kept[side]]))
        assert sd.estimate["estimator"] == "ieaob1" and sd.estimate["role"] == side
        assert np.array_equal(sd.outbound["seq"], np.arange(T))
        assert sd.n == 2
    assert session.t0_ns == 0 and session.sample_dt() == pytest.approx(1e-3, abs=1e-15)
    assert session.notes == ["topic /relay/stats is not in the bag"]


def test_fast_decoder_equals_the_generic_one(bag):
    with BagReader(bag) as r:
        expected = r.message_count - r.counts["/clock"]
        raw = {(m.topic, m.t_ns): m for m in r.messages()}
        checked = 0
        for dm in r.decoded_messages(as_dict=True):
            fast = _decode_fast(dm.type, raw[(dm.topic, dm.t_ns)].data)
            assert fast is not None, dm.type
            ref = dm.msg
            if "clock" in ref:
                assert (fast.clock.sec, fast.clock.nanosec) == (ref["clock"]["sec"], ref["clock"]["nanosec"])
                continue
            assert fast.header.stamp.nanosec == ref["header"]["stamp"]["nanosec"]
            assert fast.header.frame_id == ref["header"]["frame_id"]
            for k, v in ref.items():
                if k == "header":
                    continue
                got = getattr(fast, k)
                if k == "send_stamp":
                    got = {"sec": got.sec, "nanosec": got.nanosec}
                assert (list(got) if isinstance(v, list) else got) == v, (dm.topic, k)
            checked += 1
    assert checked == expected and expected > 14 * 301    # 7 per-step topics a side + deliveries


def test_missing_topics_are_notes_and_a_named_error(offline, tmp_path):
    cfg, result, kept = offline
    path = write_session(tmp_path / "partial", cfg, result, kept,
                         drop=("/slave/estimate", "/slave/joint_states"))
    s = load_session(path)
    assert s.sides["slave"].estimate is None and s.sides["slave"].joint_states is None
    assert "topic /slave/joint_states is not in the bag" in s.notes
    assert s.sides["master"].joint_states["stamp_ns"].size == 301
    with pytest.raises(MissingTopicError, match=r"/slave/joint_states is not in the bag"):
        s.require("slave", "joint_states")


def test_scenario_and_estimator_resolution(session, bag, tmp_path):
    cfg, src = resolve_scenario(session)
    assert cfg.name == "thesis_5_4_3" and src.endswith("scenario.yaml")   # the name, not the stem
    assert cfg.data["environment"][0]["point"] == [0.0, -0.011, 0.015]
    setup = resolve_estimator(session, "slave")
    assert setup.name == "slave_ieaob1" and setup.estimator.nx == 18 and setup.estimates_theta
    over = resolve_estimator(session, "slave", None, ["estimators.slave.R=[1e-3,1e-3]"])
    assert np.allclose(np.diag(over.estimator.R), 1e-3)
    # an observer parameter file without a scenario: the node's explicit parameters
    node = resolve_estimator(session, "slave", ROOT / "config/nodes/observer_slave.yaml", ["R=[2e-4,2e-4,2e-4]"])
    assert node.model.name == "phantom_omni_3dof" and node.estimator.nx == 25
    assert np.allclose(np.diag(node.estimator.R), 2e-4)
    # a node file naming a scenario, with an explicit Q on top (applied as the node does)
    f = tmp_path / "obs.yaml"
    f.write_text("/slave/observer:\n  ros__parameters:\n    role: slave\n    scenario: thesis_5_4_3\n"
                 f"    Q: [{', '.join(['1e-7'] * 16 + ['5.0', '5.0'])}]\n")
    withq = resolve_estimator(session, "slave", f)
    assert withq.scenario.name == "thesis_5_4_3" and np.diag(withq.estimator.Q)[-1] == 5.0
    with pytest.raises(ConfigError, match="no observer entry for side 'master'"):
        resolve_estimator(session, "master", _one_node(tmp_path))
    (bag / "scenario.yaml").rename(bag / "scenario.bak")
    try:
        with pytest.raises(ConfigError, match=r"scenario.yaml does not exist"):
            resolve_estimator(bag, "slave")
        assert resolve_scenario(bag) == (None, "")
    finally:
        (bag / "scenario.bak").rename(bag / "scenario.yaml")


def _one_node(tmp_path):
    f = tmp_path / "two.yaml"
    f.write_text("/slave/observer:\n  ros__parameters: {role: slave}\n"
                 "/other/observer:\n  ros__parameters: {role: arm}\n")
    return f


@pytest.mark.skipif(not (SAMPLE / "metadata.yaml").is_file(),
                    reason="bags/sample/ (the committed lockstep sample session) is not there yet")
def test_sample_bag_is_a_lossless_lockstep_session():
    s = load_session(SAMPLE)
    js = s.require("slave", "joint_states")
    T = js["stamp_ns"].size
    assert T > 1000
    for side in SIDES:
        for slot in ("joint_states", "truth", "estimate", "torque", "encoder"):
            st = s.require(side, slot)["stamp_ns"]
            assert np.array_equal(st, np.arange(T) * 1_000_000), (side, slot)
    assert set(s.relay_stats) == {"master_to_slave", "slave_to_master"}
    assert resolve_scenario(s)[0] is not None
