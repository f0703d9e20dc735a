"""Seed 001 PD + passivity (7.6)-(7.9) and the cascade PD (6.2): the FIR pre-filter's numbers,
both forms against hand computations, saturation, the (7.7)/(7.8) dissipation bound and its
warning, a delayed closed loop that settles, the safe output."""

import logging
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate, run_bilateral  # noqa: E402

from eaob_teleop.control import FirPrefilter, PassivityPD, RemoteSample, build_law  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.sim.environment import NoEnvironment  # noqa: E402


@pytest.fixture(scope="module")
def rotary():
    return make_model("rotary_1dof", theta=[0.5])


def test_fir_prefilter_7_9_numbers():
    f = FirPrefilter(0.9)
    xs = [1.0, 2.0, 3.0, 4.0, 5.0]
    # history starts filled with the first sample; x_f = 0.1 mean(last three) + 0.9 x
    expected = [1.0, 0.1 * 1.0 + 1.8, 0.1 * 4 / 3 + 2.7, 0.1 * 2.0 + 3.6, 0.1 * 3.0 + 4.5]
    got = [float(f(np.array([x]), t=0.001 * i)[0]) for i, x in enumerate(xs)]
    np.testing.assert_allclose(got, expected, rtol=1e-14)
    # the same sample time again does not advance the history
    assert float(f(np.array([9.0]), t=0.004)[0]) == pytest.approx(4.8)
    assert float(f(np.array([6.0]), t=0.005)[0]) == pytest.approx(0.1 * 4.0 + 5.4)


def test_direct_form_is_7_6_by_hand():
    model = make_model("phantom_omni_3dof")
    est = make_estimate(model, q=[0.1, 0.3, -0.2], qd=[0.2, -0.1, 0.05])
    rem = RemoteSample(np.array([0.15, 0.25, -0.1]), np.array([0.1, 0.0, 0.0]), np.zeros(3),
                       np.zeros(3), 0.003)
    Kp, Kd, Kdiss, P = 2.0, 0.05, 0.01, 0.002
    law = PassivityPD(model, "master", Kp, Kd, Kdiss, P, form="direct", prefilter=False)
    expected = (model.gravity(est.q, est.theta) - Kd * (est.qd - rem.qd) - Kp * (est.q - rem.q)
                - (Kdiss + P) * est.qd)
    np.testing.assert_allclose(law.torque(est, rem, 0.0), expected, rtol=1e-12)


def test_cascade_form_is_6_2_and_expands_to_7_6(rotary):
    w0, D = 20.0, 0.7
    law = PassivityPD.from_bandwidth(rotary, "slave", w0, D, Kdiss=1.0, prefilter=False)
    np.testing.assert_allclose(np.diag(law.Kv_c), [2 * D * w0])          # K~_v = 2 D w0
    np.testing.assert_allclose(np.diag(law.Kp_c), [w0 / (2 * D)])        # K~_p = w0 / (2 D)
    est = make_estimate(rotary, q=[0.2], qd=[0.4])
    rem = RemoteSample(np.array([0.25]), np.array([0.3]), np.zeros(1), np.zeros(1), 0.0)
    a = w0 ** 2 * (0.25 - 0.2) + 2 * D * w0 * (0.3 - 0.4) - 1.0 * 0.4
    assert law.torque(est, rem, 0.0)[0] == pytest.approx(0.5 * a, rel=1e-12)   # M a, g = 0
    # saturation of the velocity reference, the acceleration and the torque
    sat = PassivityPD.from_bandwidth(rotary, "slave", w0, D, Kdiss=1.0, prefilter=False,
                                     v_max=0.5, a_max=10.0, tau_max=5.0)
    v_ref = min(w0 / (2 * D) * 0.05 + 0.3, 0.5)
    a = np.clip(2 * D * w0 * (v_ref - 0.4), -10, 10) - 0.4
    assert sat.torque(est, rem, 0.0)[0] == pytest.approx(0.5 * a, rel=1e-12)
    big = RemoteSample(np.array([5.0]), np.array([3.0]), np.zeros(1), np.zeros(1), 0.0)
    assert sat.torque(est, big, 0.001)[0] == pytest.approx(0.5 * (28.0 * (0.5 - 0.4) - 0.4))
    sat.v_max = None
    assert sat.torque(est, big, 0.002)[0] == pytest.approx(0.5 * (10.0 - 0.4))
    sat.a_max = None
    assert sat.torque(est, big, 0.003)[0] == pytest.approx(5.0)           # tau_max


def test_prefilter_acts_on_the_remote_position(rotary):
    law = PassivityPD(rotary, "master", 100.0, 10.0, Kdiss=0.0, form="direct")
    est = make_estimate(rotary, q=[0.0], qd=[0.0])
    r0 = RemoteSample(np.array([0.0]), np.zeros(1), np.zeros(1), np.zeros(1), 0.0)
    r1 = RemoteSample(np.array([1.0]), np.zeros(1), np.zeros(1), np.zeros(1), 0.0)
    law.torque(est, r0, 0.0)
    # a jump 0 -> 1 reaches the law as 0.9 (k x + (1 - k) mean of the last three = 0)
    assert law.torque(est, r1, 0.001)[0] == pytest.approx(100.0 * 0.9)


def test_kdiss_7_8_default_and_7_7_warning(rotary, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        law = PassivityPD(rotary, "master", 400.0, 40.0, delay_bounds=(0.002, 0.004))
        assert law.stability_warnings == []
        np.testing.assert_allclose(np.diag(law.Kdiss), [0.006 / 2 * 400.0])    # (7.8): 1.2
        seed = PassivityPD(rotary, "master", 400.0, 40.0)                      # tau_rt 0.006
        np.testing.assert_allclose(np.diag(seed.Kdiss), [1.2])
        low = PassivityPD(rotary, "slave", 400.0, 40.0, Kdiss=0.6, delay_bounds=(0.002, 0.004))
    assert len(low.stability_warnings) == 1
    msg = caplog.records[0].getMessage()
    # (7.7): 0.6 - (0.003)^2 400^2 / 0.6 = 0.6 - 2.4 = -1.8
    assert "-1.8" in msg and "Kdiss = [1.2]" in msg and "t1max + t2max = 0.006 s" in msg


def test_7_7_supremum_is_at_w_to_zero():
    tau = 0.35
    w = np.linspace(1e-4, 200.0, 200001)
    sup = np.max((np.sin(w * tau) / (2 * w)) ** 2)
    assert sup == pytest.approx((tau / 2) ** 2, rel=1e-6)


def test_delayed_closed_loop_with_dissipation_settles(rotary):
    # constant delay 0.1 s both ways, (7.8) with tau_rt = 0.2: the position error decays
    kw = dict(Kp=4.0, Kd=1.0, delay_bounds=(0.1, 0.1), form="direct")
    lm = PassivityPD(rotary, "master", **kw)
    ls = PassivityPD(rotary, "slave", **kw)
    assert lm.stability_warnings == [] and np.diag(lm.Kdiss)[0] == pytest.approx(0.4)
    r = run_bilateral(rotary, lm, ls, NoEnvironment(1), NoEnvironment(1), vv=[0], vc=[0],
                      delay=0.1, duration=15.0, q0_m=[0.2], q0_s=[0.0])
    e = r["qm"][:, 0] - r["qs"][:, 0]
    assert np.abs(e[-1000:]).max() < 1e-3
    assert abs(r["qm"][-1, 0] - 0.1) < 0.1       # met in between, then held by the dissipation


def test_safe_output_and_validation(rotary):
    law = PassivityPD(rotary, "master", 400.0, 40.0, form="direct")
    est = make_estimate(rotary, q=[0.1], qd=[0.5])
    assert law.torque(est, None, 0.0)[0] == pytest.approx(-(40.0 + 1.2) * 0.5)
    with pytest.raises(ConfigError, match="Kd"):
        PassivityPD(rotary, "master", 400.0, 0.0)               # cascade: K~p = Kp / Kd
    with pytest.raises(ConfigError, match="prefilter_k"):
        PassivityPD(rotary, "master", 400.0, 40.0, prefilter_k=1.5)
    with pytest.raises(ConfigError, match="form"):
        PassivityPD(rotary, "master", 400.0, 40.0, form="parallel")
    law = build_law({"type": "passivity_pd", "Kp": 400.0, "Kd": 40.0, "v_max": 1.0}, rotary,
                    "slave", (0.003, 0.003))
    assert law.form == "cascade" and np.diag(law.Kdiss)[0] == pytest.approx(1.2)
