"""Seed 001 modal acceleration control: the common / differential decomposition against hand
computations, both inertia options, a closed loop on KFSO estimates (the anchoring damping
matters), the warnings, the safe output."""

import logging
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate, run_bilateral  # noqa: E402

from eaob_teleop.control import AccelerationBilateral, RemoteSample, build_law, delay_margin  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.estimation.kfso import KFSO  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.sim.environment import SpringWall  # noqa: E402
from eaob_teleop.sim.operator import SineForce  # noqa: E402

G = {"Kp": 25.0, "Kv": 10.0, "Kf": 12.0}


@pytest.fixture(scope="module")
def rotary():
    return make_model("rotary_1dof", theta=[1.0])


def _acc(law, est, tau):
    """Invert T = J a + C qd + g + T_f + te for a."""
    m = law.model
    M = m.inertia(est.q, est.theta)
    J = M if law.inertia == "full" else np.diag(np.diag(M))
    h = m.rnea(est.q, est.qd, np.zeros(m.n), est.theta)
    return np.linalg.solve(J, tau - h - est.tf - est.te)


def test_modes_by_hand_1dof(rotary):
    m = AccelerationBilateral(rotary, "master", **G, D=0.5)
    s = AccelerationBilateral(rotary, "slave", **G, D=0.5)
    em = make_estimate(rotary, q=[0.2], qd=[0.1], te=[-0.5], tf=[0.01])     # T_h = 0.5
    es = make_estimate(rotary, q=[0.15], qd=[0.05], te=[0.3], tf=[0.0])     # T_e = 0.3
    a_m = _acc(m, em, m.torque(em, RemoteSample(es.q, es.qd, es.qdd, es.te), 0.0))[0]
    a_s = _acc(s, es, s.torque(es, RemoteSample(em.q, em.qd, em.qdd, em.te), 0.0))[0]
    a_c = -12.0 * (-0.5 + 0.3)                      # common: -Kf (te_m + te_s) = Kf (T_h - T_e)
    a_d = -(25.0 * 0.05 + 10.0 * 0.05)              # differential: -(Kp x_d + Kv x_d')
    assert a_m == pytest.approx(0.5 * (a_c + a_d) - 0.5 * 0.1, abs=1e-12)
    assert a_s == pytest.approx(0.5 * (a_c - a_d) - 0.5 * 0.05, abs=1e-12)
    # the modes: sum = a_c - D x_c', difference = a_d - D x_d'
    assert a_m + a_s == pytest.approx(a_c - 0.5 * 0.15, abs=1e-12)
    assert a_m - a_s == pytest.approx(a_d - 0.5 * 0.05, abs=1e-12)


def test_planar_full_and_diagonal_inertia():
    planar = make_model("planar_2dof")
    est = make_estimate(planar, q=[0.3, 0.8], qd=[0.2, -0.4], te=[0.1, -0.2], tf=[0.01, 0.02])
    rem = RemoteSample(np.array([0.25, 0.7]), np.array([0.1, -0.3]), np.zeros(2),
                       np.array([0.05, 0.1]), 0.0)
    Kp, Kv, Kf = np.array([25.0, 16.0]), np.array([10.0, 8.0]), np.array([12.0, 6.0])
    a = 0.5 * (-Kf * (est.te + rem.torque) - (Kp * (est.q - rem.q) + Kv * (est.qd - rem.qd)))
    M = planar.inertia(est.q, est.theta)
    h = planar.rnea(est.q, est.qd, np.zeros(2), est.theta)
    kw = dict(Kp=[25.0, 16.0], Kv=[10.0, 8.0], Kf=[12.0, 6.0])
    full = AccelerationBilateral(planar, "slave", **kw)
    diag = AccelerationBilateral(planar, "slave", **kw, inertia="diagonal")
    np.testing.assert_allclose(full.torque(est, rem, 0.0), M @ a + h + est.tf + est.te, rtol=1e-12)
    np.testing.assert_allclose(diag.torque(est, rem, 0.0), np.diag(M) * a + h + est.tf + est.te,
                               rtol=1e-12)


def _kfso(model, vv, vc):
    return KFSO(model, Q=[1e-12, 1e-10, 1e-3], R=1e-8, P0=[1e-4, 1e-4, 1.0], vv=vv, vc=vc)


@pytest.mark.parametrize("D, rms_bound", [(5.0, 0.5), (0.0, None)])
def test_closed_loop_on_kfso_estimates(rotary, D, rms_bound):
    """4.4.3's plant (M = 1, vv = 0.08, vc = 0.015), 0.7 sin t force source, wall 20 (q_s - 0.3),
    KFSO on both sides, no delay. With anchoring D = 5 the slave stays on the wall and
    T_h ~ T_e (RMS 0.38 N m over contact); with D = 0 it bounces (RMS 2.6 N m)."""
    vv, vc = [0.08], [0.015]
    lm = AccelerationBilateral(rotary, "master", **G, D=D)
    ls = AccelerationBilateral(rotary, "slave", **G, D=D)
    r = run_bilateral(rotary, lm, ls, SineForce(rotary, 0.7), SpringWall(1, 20.0, 0.3), vv=vv,
                      vc=vc, delay=0.0, duration=4.0,
                      observers=(_kfso(rotary, vv, vc), _kfso(rotary, vv, vc)))
    assert r["t"][-1] > 3.99
    c = r["qs"][:, 0] > 0.3
    assert c.any()
    rms = np.sqrt(np.mean((r["th"][c, 0] - r["te"][c, 0]) ** 2))
    if rms_bound is not None:
        assert rms < rms_bound
        assert r["qs"][:, 0].max() < 0.45
    else:
        assert rms > 2.0


def test_warnings_with_the_numbers(rotary, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        ok = AccelerationBilateral(rotary, "master", **G, D=5.0, delay_bounds=(0.1, 0.1))
        assert ok.stability_warnings == []
        undamped = AccelerationBilateral(rotary, "master", **G)
        late = AccelerationBilateral(rotary, "slave", **G, D=1.0, delay_bounds=(0.7, 0.7))
        # D = 5: w^2 = Kp - D^2 - D Kv < 0, no delay destabilizes the coupling
        free = AccelerationBilateral(rotary, "slave", **G, D=5.0, delay_bounds=(9, 9))
        assert free.stability_warnings == []
    assert len(undamped.stability_warnings) == 1 and len(late.stability_warnings) == 1
    msgs = [r.getMessage() for r in caplog.records]
    assert "D = [0]" in msgs[0] and "undamped" in msgs[0]
    assert f"[{delay_margin(25.0, 10.0, 1.0, 0.5):.6g}] s" in msgs[1]
    assert "= 0.7 s reaches it" in msgs[1]


def test_safe_output_and_validation(rotary):
    law = AccelerationBilateral(rotary, "slave", **G, D=1.0)
    est = make_estimate(rotary, q=[0.2], qd=[0.4], te=[3.0])
    assert law.torque(est, None, 0.0)[0] == pytest.approx(-(5.0 + 1.0) * 0.4)
    with pytest.raises(ConfigError, match="inertia"):
        AccelerationBilateral(rotary, "slave", **G, inertia="lumped")
    with pytest.raises(ConfigError, match=r"controller\.D"):
        build_law({"type": "acceleration_bilateral", **G, "D": -1.0}, rotary, "master")
