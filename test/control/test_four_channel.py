"""IEAOB four-channel (4.21)-(4.23): torques against hand computations, the action-reaction sign,
the delay margin (closed form, a root on the imaginary axis, and a delayed closed loop that
decays below it and grows above it), warnings, the safe output."""

import logging
import math
import sys
from math import cos, sin
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate, run_bilateral  # noqa: E402

from eaob_teleop.control import IeaobFourChannel, RemoteSample, build_law, delay_margin  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.sim.environment import NoEnvironment  # noqa: E402

GAINS_4_4_3 = {"Kp": 25.0, "Kv": 10.0, "Kf": 12.0}


@pytest.fixture(scope="module")
def rotary():
    return make_model("rotary_1dof", theta=[1.0])        # the 4.4.3 plant, M = 1


def test_master_and_slave_torque_1dof_by_hand(rotary):
    m = IeaobFourChannel(rotary, "master", **GAINS_4_4_3)
    s = IeaobFourChannel(rotary, "slave", **GAINS_4_4_3)
    est_m = make_estimate(rotary, q=[0.2], qd=[0.1], te=[-0.5], tf=[0.01])    # T_h_hat = 0.5
    est_s = make_estimate(rotary, q=[0.15], qd=[0.05], te=[0.3], tf=[-0.02])  # T_e_hat = 0.3
    to_m = RemoteSample(est_s.q, est_s.qd, est_s.qdd, est_s.te)
    to_s = RemoteSample(est_m.q, est_m.qd, est_m.qdd, est_m.te)
    # (4.23a): qdd_m = -(Kv s + Kp)(q_m - q_s) - Kf (te_m + te_s) = -0.5 - 1.25 + 2.4
    a_m = -10 * 0.05 - 25 * 0.05 - 12 * (-0.5 + 0.3)
    # (4.23b): qdd_s = +(Kv s + Kp)(q_m - q_s) - Kf (te_m + te_s)
    a_s = 10 * 0.05 + 25 * 0.05 - 12 * (-0.5 + 0.3)
    # T = M a + T_f_hat + te_hat (disturbances rejected, DOB form), M = 1
    assert m.torque(est_m, to_m, 0.0)[0] == pytest.approx(a_m + 0.01 - 0.5, abs=1e-12)
    assert s.torque(est_s, to_s, 0.0)[0] == pytest.approx(a_s - 0.02 + 0.3, abs=1e-12)
    # the operator's push accelerates the master along +q (action-reaction sign)
    assert a_m > 0 and a_m == pytest.approx(0.65)


def test_planar_torque_uses_M_a_plus_C_qd_and_the_options():
    planar = make_model("planar_2dof")
    q, qd = np.array([0.4, -0.7]), np.array([0.2, 0.5])
    est = make_estimate(planar, q=q, qd=qd, te=[-0.3, 0.1], tf=[0.02, 0.01])
    rem = RemoteSample(np.array([0.35, -0.6]), np.array([0.1, 0.4]), np.zeros(2),
                       np.array([0.2, 0.05]), 0.0)
    Kp, Kv, Kf = np.array([25.0, 16.0]), np.array([10.0, 8.0]), np.array([12.0, 6.0])
    a = -Kv * (qd - rem.qd) - Kp * (q - rem.q) - Kf * (est.te + rem.torque)
    c, s2 = cos(q[1]), sin(q[1])
    M = np.array([[1 + 4 + 4 * c, 2 + 2 * c], [2 + 2 * c, 2.0]])          # (3.28)
    Cqd = np.array([-2 * 2 * qd[1] * s2 * qd[0] - 2 * qd[1] * s2 * qd[1], 2 * qd[0] * s2 * qd[0]])
    law = IeaobFourChannel(planar, "master", Kp=Kp, Kv=Kv, Kf=Kf)
    np.testing.assert_allclose(law.torque(est, rem, 0.0), M @ a + Cqd + est.tf + est.te,
                               rtol=1e-12)
    law = IeaobFourChannel(planar, "master", Kp=Kp, Kv=Kv, Kf=Kf, gains="torque",
                           compensate_external=False, compensate_friction=False)
    np.testing.assert_allclose(law.torque(est, rem, 0.0), a + Cqd, rtol=1e-12)


@pytest.mark.parametrize("kp, kv, d, a", [(25.0, 10.0, 0.0, 1.0), (0.9, 0.6, 0.0, 1.0),
                                          (25.0, 10.0, 1.0, 0.5), (400.0, 5.0, 2.0, 1.0)])
def test_delay_margin_is_a_root_on_the_imaginary_axis(kp, kv, d, a):
    T = delay_margin(kp, kv, d, a)
    w = math.sqrt(2 * a * kp - d * d - 2 * a * d * kv)
    s = 1j * w
    P = kv * s + kp
    char = (s * s + d * s + a * P) ** 2 - (a * P) ** 2 * np.exp(-2 * s * T)   # round trip 2 T
    assert abs(char) < 1e-9 * abs(a * P) ** 2
    if d == 0.0 and a == 1.0:   # closed form 2 atan(kv sqrt(2 / kp)) / sqrt(2 kp)
        assert T == pytest.approx(2 * math.atan(kv * math.sqrt(2 / kp)) / math.sqrt(2 * kp))
    # no crossing frequency: no delay destabilizes
    assert delay_margin(1.0, 10.0, 1.0, 1.0) == math.inf


@pytest.mark.parametrize("factor, decays", [(0.8, True), (1.25, False)])
def test_delayed_coupling_decays_below_the_margin_and_grows_above(rotary, factor, decays):
    T_star = delay_margin(25.0, 10.0)                    # 0.348 s for the 4.4.3 gains
    lm = IeaobFourChannel(rotary, "master", **GAINS_4_4_3)
    ls = IeaobFourChannel(rotary, "slave", **GAINS_4_4_3)
    r = run_bilateral(rotary, lm, ls, NoEnvironment(1), NoEnvironment(1), vv=[0], vc=[0],
                      delay=factor * T_star, duration=12.0, q0_m=[0.1], q0_s=[0.0])
    e = np.abs(r["qm"][:, 0] - r["qs"][:, 0])
    late = e[-2000:].max()
    if decays:
        assert late < 0.01
    else:
        assert late > 0.1


def test_stability_warnings_with_the_numbers(rotary, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        ok = IeaobFourChannel(rotary, "master", **GAINS_4_4_3, D=1.0, delay_bounds=(0.3, 0.3))
        assert ok.stability_warnings == []
        bad = IeaobFourChannel(rotary, "slave", **GAINS_4_4_3, D=1e-9, delay_bounds=(0.4, 0.4))
        zero = IeaobFourChannel(rotary, "slave", Kp=25.0, Kv=0.0, Kf=0.0)
        thesis = IeaobFourChannel(rotary, "slave", **GAINS_4_4_3)
    assert len(bad.stability_warnings) == 1 and len(zero.stability_warnings) == 1
    msgs = [r.getMessage() for r in caplog.records]
    assert f"[{delay_margin(25.0, 10.0, 1e-9):.6g}] s" in msgs[0] and "= 0.4 s" in msgs[0]
    assert delay_margin(25.0, 10.0) == pytest.approx(0.34817, abs=1e-5)
    assert "Kv positive definite" in msgs[1]
    # the thesis' (4.23) has no common-mode damping: warned about, not refused
    assert len(thesis.stability_warnings) == 1 and "undamped" in msgs[2] and "D = [0]" in msgs[2]


def test_anchoring_damping_enters_the_acceleration(rotary):
    law = IeaobFourChannel(rotary, "master", **GAINS_4_4_3, D=2.0, compensate_friction=False,
                           compensate_external=False)
    est = make_estimate(rotary, q=[0.0], qd=[0.5])
    rem = RemoteSample(np.zeros(1), np.array([0.5]), np.zeros(1), np.zeros(1), 0.0)
    assert law.torque(est, rem, 0.0)[0] == pytest.approx(-2.0 * 0.5)


def test_safe_output_and_validation(rotary):
    law = IeaobFourChannel(rotary, "slave", **GAINS_4_4_3)
    est = make_estimate(rotary, q=[0.2], qd=[0.3], te=[1.0])
    assert law.torque(est, None, 0.0)[0] == pytest.approx(-10.0 * 0.3)       # -M Kv qd
    with pytest.raises(ConfigError, match="Kf"):
        IeaobFourChannel(rotary, "slave", Kp=25.0, Kv=10.0, Kf=-1.0)
    with pytest.raises(ConfigError, match="gains"):
        IeaobFourChannel(rotary, "slave", **GAINS_4_4_3, gains="velocity")
    with pytest.raises(ConfigError, match=r"controller\.Kf"):
        build_law({"type": "four_channel", "Kp": 25, "Kv": 10}, rotary, "master")
    law = build_law({"type": "four_channel", **GAINS_4_4_3}, rotary, "master")
    assert isinstance(law, IeaobFourChannel)
