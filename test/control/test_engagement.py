"""Engagement of the bilateral laws (BilateralLaw.torque): the coupling engages at once only when
it does not step the torque, else it ramps in; a dead link disengages it (liveness)."""

import math

import numpy as np
import pytest

from eaob_teleop.scenario import load_scenario
from eaob_teleop.control import RemoteSample, _common, build_law
from eaob_teleop.estimation.base import Estimate
from eaob_teleop.run.bilateral import run_bilateral

BASE = ["duration_s=1.2"]
#: the slave starts 0.3 rad away from the master on joint 1 (its observer knows it)
MISALIGNED = BASE + ["plant.slave.q0=[0.3, 0.0]", "estimators.slave.x0.0=0.3"]


def _engage_steps(overrides, monkeypatch, max_step=None):
    if max_step is not None:
        monkeypatch.setattr(_common, "ENGAGE_MAX_STEP", max_step)
    r = run_bilateral(load_scenario("thesis_5_4_3", overrides=overrides), progress=False)
    assert r.stable, r.failure
    tau = r.loops["slave"].arrays["tau"]
    age = r.loops["slave"].arrays["remote_age"]
    k0 = int(np.flatnonzero(np.isfinite(age))[0])          # the first packet: engage
    steps = np.max(np.abs(np.diff(tau, axis=0)), axis=1)
    return tau, k0, steps


def test_an_aligned_start_engages_at_once(monkeypatch):
    tau, k0, steps = _engage_steps(BASE, monkeypatch)
    # the published start: the coupling is on at the first packet (0.19 s), no ramp
    assert 150 < k0 < 250 and float(steps[k0 - 1]) < 0.01


def test_a_misaligned_start_ramps_in_without_a_torque_step(monkeypatch):
    _, k0, ramped = _engage_steps(MISALIGNED, monkeypatch)
    _, k1, jump = _engage_steps(MISALIGNED, monkeypatch, max_step=math.inf)    # no ramp: the old law
    assert k0 == k1
    # without the ramp the slave's torque jumps by Ps * 0.3 rad ~ 0.6 N m at the first packet
    assert float(jump[k1 - 1]) > 0.3
    # with it every step around the engage stays below 10 % of the devices' 1 N m limit
    assert float(np.max(ramped[k0 - 5:k0 + 1100])) < 0.1


def _est(q, qd=(0.0, 0.0), healthy=True):
    n = len(q)
    z = np.zeros(n)
    return Estimate(q=np.asarray(q, float), qd=np.asarray(qd, float), qdd=z, te=z, tf=z,
                    theta=np.array([5e-3, -2.2e-3, -3.2e-3, 3.5e-3, 2.2e-3, 2.1e-3, 0.16, -5.5e-3]),
                    vv=z, vc=z, nis=0.0, contact=False, healthy=healthy)


def _law():
    cfg = load_scenario("thesis_5_4_3")
    return build_law(cfg.data["controller"], cfg.build_model(), "slave",
                     delay_bounds=((0.04, 0.2), (0.04, 0.2)))


def test_a_dead_link_disengages_after_the_link_timeout_and_says_so():
    law = _law()
    assert law.max_age_s is None and law.link_timeout_s == pytest.approx(0.4)   # 2 x 0.2 s
    est = _est([0.0, 0.0])
    r = RemoteSample(np.array([0.01, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2), 0.1)
    law.torque(est, None, 0.0)
    law.torque(est, r, 0.001)
    assert law.engaged
    stale = RemoteSample(r.q, r.qd, r.qdd, r.torque, 0.41)
    np.testing.assert_array_equal(law.torque(est, stale, 0.3), law.safe_torque(est))
    assert not law.engaged


def test_an_unhealthy_estimate_gives_the_safe_torque():
    law = _law()
    r = RemoteSample(np.array([0.01, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2), 0.1)
    law.torque(_est([0.0, 0.0]), None, 0.0)
    law.torque(_est([0.0, 0.0]), r, 0.001)
    bad = _est([0.0, 0.0], healthy=False)
    np.testing.assert_array_equal(law.torque(bad, r, 0.002), law.safe_torque(bad))
    assert not law.engaged


def test_the_ramp_is_linear_over_engage_ramp_s():
    law = _law()
    law.engage_ramp_s = 0.1
    est = _est([0.0, 0.0])
    far = RemoteSample(np.array([0.5, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2), 0.05)
    law.torque(est, None, 0.0)                       # not engaged at the first call
    out = [law.torque(est, far, 0.001 * k) for k in range(1, 150)]
    safe, full = law.safe_torque(est), out[-1]
    assert law.ramped_engagements == 1 and law.blend == 1.0
    np.testing.assert_allclose(out[0], safe)         # a = 0 at the engage
    np.testing.assert_allclose(out[50], safe + 0.5 * (full - safe), rtol=1e-9)
    np.testing.assert_allclose(out[100], full)
