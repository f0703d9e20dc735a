"""Time-domain passivity (PO + PC) on the P+d law: no damping while the observed energy covers
the output, the variable damper that brings the observer back to zero, the remote energy
integrated over the packets' stamps, validation and registration."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate  # noqa: E402

from eaob_teleop.control import (LAW_TYPES, DelayedForcePosition, RemoteSample,  # noqa: E402
                                 TimeDomainPassivity, build_law)
from eaob_teleop.control._ports import remote_control_torque  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402

DT = 1e-3


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


def _remote(q, qd, qdd, te, age):
    return RemoteSample(np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float),
                        np.asarray(te, float), age)


def test_no_damping_while_the_observer_energy_is_positive(planar):
    law = TimeDomainPassivity(planar, "slave", 0.9, 1.4)
    core = DelayedForcePosition(planar, "slave", 0.9, 1.4)
    # remote packets whose port takes energy in: qd_r . (tau_r + K qd_r) < 0
    r = lambda k: _remote([0.0, 0.0], [0.5, 0.5], [-20.0, -20.0], [0.0, 0.0], 0.1)  # noqa: E731
    est = make_estimate(planar, q=[0.0, 0.0], qd=[0.01, 0.01])
    for k in range(200):
        tau = law.torque(est, r(k), k * DT)
        assert law.alpha == 0.0
        np.testing.assert_allclose(tau, core.torque(est, r(k), k * DT), rtol=1e-12, atol=1e-15)
    assert law.energy > 0.0 and law.pc_steps == 0 and law.dissipated == 0.0
    assert law.e_remote_in > 0.0


def test_the_pc_dissipates_the_observed_excess(planar):
    law = TimeDomainPassivity(planar, "slave", 0.9, 1.4, alpha_max=1e6)
    # the slave lags the master: the P term pulls it along (output energy), nothing came in
    rem = _remote([0.3, 0.3], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 0.1)
    est = make_estimate(planar, q=[0.0, 0.0], qd=[0.2, 0.1])
    for k in range(50):
        tau = law.torque(est, rem, k * DT)
        assert law.energy >= -1e-15
    tau0 = DelayedForcePosition(planar, "slave", 0.9, 1.4).torque(est, rem, 0.0)
    p0 = float((1.4 * (rem.q - est.q)) @ est.qd)                 # the coupling's output power
    assert law.alpha == pytest.approx(p0 / float(est.qd @ est.qd))
    np.testing.assert_allclose(tau, tau0 - law.alpha * est.qd, rtol=1e-12)
    assert law.dissipated == pytest.approx(50 * p0 * DT)
    # with a cap, the deficit is carried: the observer may be negative, the damper at its cap
    capped = TimeDomainPassivity(planar, "slave", 0.9, 1.4, alpha_max=0.5)
    for k in range(50):
        capped.torque(est, rem, k * DT)
    assert capped.alpha == 0.5 and capped.energy < 0.0


def test_remote_energy_is_integrated_over_the_send_stamps(planar):
    law = TimeDomainPassivity(planar, "master", 0.9, 1.4, remote_K=0.0)
    est = make_estimate(planar, q=[0.0, 0.0], qd=[0.0, 0.0])
    rem = _remote([0.1, 0.2], [0.4, -0.3], [-3.0, 1.0], [0.2, 0.1], 0.0)
    p = float(rem.qd @ remote_control_torque(planar, rem))
    assert p < 0.0
    stamps = [0.0, 0.001, 0.002, 0.002, 0.005, 0.004]    # a repeat, a gap (lost), an older one
    for k, s in enumerate(stamps):
        t = 0.1 + k * DT
        law.torque(est, RemoteSample(rem.q, rem.qd, rem.qdd, rem.torque, t - s), t)
    assert law.e_remote_in == pytest.approx(-p * 0.005, rel=1e-9)
    assert law.e_remote_out == 0.0


def test_validation_and_registration(planar):
    assert LAW_TYPES["tdpa"] is TimeDomainPassivity
    law = build_law({"type": "tdpa", "K": 0.9, "P": [1.4, 0.9], "variant": "pd_reflection"},
                    planar, "master", delay_bounds=(0.35, 0.35))
    assert law.stability_warnings == []            # no Theorem 4.2 bound: the PC enforces it
    assert law.alpha_max > 0.0
    with pytest.raises(ConfigError, match="variant"):
        TimeDomainPassivity(planar, "master", 0.9, 1.4, variant="printed")
    assert any("sampled-data" in m for m in
               TimeDomainPassivity(planar, "master", 0.9, 1.4, alpha_max=1e4).stability_warnings)
