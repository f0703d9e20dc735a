"""Wave variables (Niemeyer & Slotine): the wave transformation's power identity, the
closed-form coupling with no delay, the wave filter, the slave's rebuilt master wave (3.9),
validation and registration."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate  # noqa: E402

from eaob_teleop.control import LAW_TYPES, RemoteSample, WaveVariables, build_law  # noqa: E402
from eaob_teleop.control._ports import WaveFilter, remote_control_torque  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


def test_power_identity_of_the_transformation():
    rng = np.random.default_rng(1)
    for _ in range(20):
        b, qd, F = rng.uniform(0.1, 5.0), rng.normal(), rng.normal()
        u, v = (b * qd + F) / np.sqrt(2 * b), (b * qd - F) / np.sqrt(2 * b)
        assert F * qd == pytest.approx(0.5 * (u * u - v * v), rel=1e-12, abs=1e-14)   # (NS 2)


def test_no_delay_master_feels_a_damper_plus_the_environment(planar):
    b = np.array([2.0, 1.5])
    law = WaveVariables(planar, "master", b)
    est = make_estimate(planar, q=[0.1, -0.2], qd=[0.3, -0.4], tf=[0.01, 0.02])
    slave = RemoteSample(np.array([0.05, -0.1]), np.array([0.1, 0.2]), np.zeros(2),
                         np.array([0.7, -0.3]), 0.0)
    want = (planar.gravity(est.q, est.theta) + est.tf
            - (b * (est.qd - slave.qd) + slave.torque))          # F_m = b (qd_m - qd_s) + T_e
    np.testing.assert_allclose(law.torque(est, slave, 0.0), want, rtol=1e-12, atol=1e-14)


def test_no_delay_slave_velocity_command_closed_form(planar):
    b, Kv = np.array([2.0, 1.5]), np.array([3.0, 2.0])
    law = WaveVariables(planar, "slave", b, Kv=Kv, Kp=5.0)
    est = make_estimate(planar, q=[0.2, 0.1], qd=[0.1, 0.0], te=[0.4, 0.1])
    master = RemoteSample(np.array([0.25, 0.1]), np.array([0.3, -0.1]), np.array([1.0, -2.0]),
                          np.array([-0.5, 0.2]), 0.0)
    F_m = -remote_control_torque(planar, master)                  # (3.9) of the packet
    th = planar.theta_nominal
    np.testing.assert_allclose(
        -F_m, planar.rnea(master.q, master.qd, master.qdd, th) - planar.gravity(master.q, th)
        + master.torque, rtol=1e-12)
    qd_sd = (b * master.qd + F_m - est.te) / b
    want = planar.gravity(est.q, est.theta) + Kv * (qd_sd - est.qd)   # q_sd = q_s at engagement
    np.testing.assert_allclose(law.torque(est, master, 0.0), want, rtol=1e-12)
    # one step later the position command has integrated qd_sd over dt
    law2 = WaveVariables(planar, "slave", b, Kv=Kv, Kp=5.0)
    law2.torque(est, master, 0.0)
    tau = law2.torque(est, master, 0.001)
    np.testing.assert_allclose(tau, want + 5.0 * qd_sd * 0.001, rtol=1e-12)
    # "hand": the quasi-static master force -te_m
    hand = WaveVariables(planar, "slave", b, Kv=Kv, remote_force="hand")
    qd_h = (b * master.qd - master.torque - est.te) / b
    np.testing.assert_allclose(hand.torque(est, master, 0.0),
                               planar.gravity(est.q, est.theta) + Kv * (qd_h - est.qd), rtol=1e-12)


def test_the_wave_filter_is_first_order_zoh_and_holds_a_repeated_sample():
    f = WaveFilter(10.0, 0.01)
    a = np.exp(-0.1)
    assert f(np.array([1.0]), 0.0)[0] == 1.0
    assert f(np.array([0.0]), 0.01)[0] == pytest.approx(a)
    assert f(np.array([5.0]), 0.01)[0] == pytest.approx(a)          # same t: no advance
    assert f(np.array([0.0]), 0.02)[0] == pytest.approx(a * a)
    assert WaveFilter(None, 0.01)(np.array([3.0]), 0.0)[0] == 3.0


def test_validation_registration_and_the_sampled_data_warning(planar):
    assert LAW_TYPES["wave_variables"] is WaveVariables
    law = build_law({"type": "wave_variables", "b": 1.0, "wave_cutoff": 50.0,
                     "slave": {"Kv": 2.0}}, planar, "slave")
    assert np.diag(law.Kv).tolist() == [2.0, 2.0] and law.wave_cutoff == 50.0
    with pytest.raises(ConfigError, match="b"):
        WaveVariables(planar, "master", -1.0)
    with pytest.raises(ConfigError, match="remote_force"):
        WaveVariables(planar, "slave", 1.0, remote_force="sensor")
    assert WaveVariables(planar, "master", 1.0).stability_warnings == []
    assert any("sampled-data" in m for m in WaveVariables(planar, "master", 500.0).stability_warnings)
    # no packet: gravity compensation plus damping b
    est = make_estimate(planar, q=[0.1, 0.2], qd=[0.5, -0.5])
    np.testing.assert_allclose(WaveVariables(planar, "master", 2.0).torque(est, None, 0.0),
                               planar.gravity(est.q, est.theta) - 2.0 * est.qd)
