"""(4.27) and its P+d readings: hand computations, packet-only remote data, the printed law's
standstill under a force-source operator versus the default reaching the 0.3 rad wall, and the
stability warnings (Theorem 4.2 and the sampled-data damping bound)."""

import logging
import sys
from pathlib import Path

import math

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate, run_bilateral  # noqa: E402

from eaob_teleop.control import DelayedForcePosition, RemoteSample, build_law  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.sim.environment import NoEnvironment, SpringWall  # noqa: E402
from eaob_teleop.sim.operator import RectifiedSineForce  # noqa: E402

# thesis 4.5.4 (shared/reference/thesis_scenarios.yaml, teleoperation.thesis_4_5_4)
SMALL = {"K": [0.9, 0.9], "P": [1.4, 0.9], "bounds": (0.35, 0.35)}
LARGE = {"K": [2.2, 2.2], "P": [2.4, 2.0], "bounds": (1.0, 1.0)}
HIGH = {"K": [200.0, 200.0], "P": [2.4, 2.0], "bounds": (1.0, 1.0)}
VV, VC = [0.065, 0.065], [0.013, 0.013]


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


# --- hand computations --------------------------------------------------------------------
MASTER = dict(q=[0.2, -0.1], qd=[0.3, -0.4], te=[-1.0, -0.5], tf=[0.02, -0.03])  # T_h_hat = [1, .5]
PACKET_FROM_SLAVE = RemoteSample(q=np.array([0.1, 0.05]), qd=np.array([0.2, 0.0]),
                                 qdd=np.zeros(2), torque=np.array([0.4, 0.0]), age_s=0.2)


@pytest.mark.parametrize("variant, expected", [
    # -K qd - P (q - q_s(t - t2)) + T_f
    ("pd", [-0.27 - 1.4 * 0.1 + 0.02, 0.36 + 0.9 * 0.15 - 0.03]),
    # ... - T_e_hat(t - t2)
    ("pd_reflection", [-0.27 - 1.4 * 0.1 + 0.02 - 0.4, 0.36 + 0.9 * 0.15 - 0.03]),
    # -K qd - P (q - q_s) - [sgn(qd) + eps] ||T_h - T_e||^2 - T_h, ||[0.6, 0.5]||^2 = 0.61
    ("printed", [-0.27 - 0.14 - 1.001 * 0.61 - 1.0, 0.36 + 0.135 + 0.999 * 0.61 - 0.5]),
])
def test_master_torque_by_hand(planar, variant, expected):
    law = DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"], variant=variant, eps=1e-3)
    tau = law.torque(make_estimate(planar, **MASTER), PACKET_FROM_SLAVE, 1.0)
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("variant, add_tf, add_te", [
    ("pd", True, False), ("pd_reflection", True, True), ("printed", False, True)])
def test_slave_torque_by_hand(planar, variant, add_tf, add_te):
    est = make_estimate(planar, q=[0.35, 0.1], qd=[0.05, 0.1], te=[1.0, 0.0], tf=[0.015, 0.02])
    packet = RemoteSample(q=np.array([0.5, 0.2]), qd=np.zeros(2), qdd=np.zeros(2),
                          torque=np.array([-1.2, -0.6]), age_s=0.1)
    law = DelayedForcePosition(planar, "slave", SMALL["K"], SMALL["P"], variant=variant)
    expected = -0.9 * est.qd - np.array([1.4, 0.9]) * (est.q - packet.q)
    expected = expected + (est.tf if add_tf else 0) + (est.te if add_te else 0)
    np.testing.assert_allclose(law.torque(est, packet, 2.0), expected, rtol=0, atol=1e-12)


def test_gravity_is_compensated_with_the_estimated_theta():
    model = make_model("phantom_omni_3dof")
    theta = model.theta_nominal * 1.1
    est = make_estimate(model, q=[0.1, 0.4, -0.3], qd=[0.0, 0.0, 0.0], theta=theta)
    packet = RemoteSample(est.q.copy(), np.zeros(3), np.zeros(3), np.zeros(3))
    law = DelayedForcePosition(model, "slave", 0.8, 2.0)
    np.testing.assert_allclose(law.torque(est, packet, 0.0), model.gravity(est.q, theta),
                               rtol=1e-12, atol=1e-14)


def test_law_reads_the_packet_not_the_true_remote_state(planar):
    # the slave is truly at q_true, but the latest packet says q_packet: only the packet counts
    q_true = np.array([0.30, 0.25])
    q_packet = np.array([0.10, 0.05])
    law = DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"])
    est = make_estimate(planar, q=[0.2, 0.1], qd=[0.0, 0.0])
    tau = law.torque(est, RemoteSample(q_packet, np.zeros(2), np.zeros(2), np.zeros(2), 0.3), 1.0)
    np.testing.assert_allclose(tau, -np.array([1.4, 0.9]) * (est.q - q_packet), atol=1e-12)
    assert not np.allclose(tau, -np.array([1.4, 0.9]) * (est.q - q_true))


def test_closed_loop_slave_uses_the_master_position_one_delay_ago(planar):
    # In the harness the slave's torque at step k must use q_m of step k - D, not step k.
    dt, delay = 1e-3, 0.05
    D = int(round(delay / dt))
    lm = DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"])
    ls = DelayedForcePosition(planar, "slave", SMALL["K"], SMALL["P"], compensate_friction=False)
    r = run_bilateral(planar, lm, ls, RectifiedSineForce(planar, [1.0, 0.5]), NoEnvironment(2),
                      vv=[0, 0], vc=[0, 0], delay=delay, duration=2.0, dt=dt)
    k = np.arange(D + 1, len(r["t"]), 97)
    qs = r["qs"]
    qd_s = np.gradient(qs, dt, axis=0)  # only to separate the P term below
    P = np.array([1.4, 0.9])
    # tau_s + K qd_s = -P (q_s - q_m(t - T)): compare the P term with the delayed and current q_m
    p_term = r["tau_s"][k] + 0.9 * qd_s[k]
    delayed = -P * (qs[k] - r["qm"][k - D])
    current = -P * (qs[k] - r["qm"][k])
    assert np.max(np.abs(p_term - delayed)) < 1e-5
    assert np.max(np.abs(p_term - current)) > 1e-4


# --- closed loop: printed vs default (the finding of issue 3) ------------------------------
def _loop(planar, variant, duration, **kw):
    lm = DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"], variant=variant)
    ls = DelayedForcePosition(planar, "slave", SMALL["K"], SMALL["P"], variant=variant)
    op = RectifiedSineForce(planar, [1.0, 0.5])         # T_h1 = sin t + |sin t|, T_h2 = half
    wall = SpringWall(2, 20.0, 0.3)                     # T_e = 20 (q_s - 0.3), one-sided
    return run_bilateral(planar, lm, ls, op, wall, vv=VV, vc=VC, delay=0.2, duration=duration, **kw)


def test_printed_law_master_never_moves_under_a_force_source_operator(planar):
    """Documented finding: (4.27a) as printed cancels T_h (-T_h_hat) and brakes with
    [sgn(qd_m) + eps] ||T_h - T_e||^2, so the master stays put, contrary to Fig. 4.27."""
    r = _loop(planar, "printed", 10.0)
    assert r["t"][-1] > 9.99
    assert np.abs(r["th"][:, 0]).max() > 1.99           # the operator does push (peak 2 N m)
    assert np.abs(r["qm"]).max() < 1e-3
    assert np.abs(r["qs"]).max() < 1e-3                 # the slave never approaches the wall


def test_default_variant_moves_and_the_slave_reaches_and_stops_at_the_wall(planar):
    r = _loop(planar, "pd", 10.0)
    qs = r["qs"]
    assert r["qm"][:, 0].max() > 0.6
    assert qs[:, 0].max() > 0.3                          # Fig. 4.27: reaches the 0.3 rad wall
    t_contact = r["t"][np.argmax(qs[:, 0] > 0.3)]
    assert 4.0 < t_contact < 7.0                         # 5.44 s in this harness
    assert qs[:, 0].max() < 0.5                          # ... and is stopped there
    # In contact the master leads by the coupling's deflection and T_h, T_e are of one size
    # (statically P (q_m - q_s) = T_e = T_h); the thesis' low gains (M_11 = 9, P = 1.4) make
    # the free-motion tracking loose: the slave lags the delayed master by up to ~0.55 rad here.
    c = qs[:, 0] > 0.3
    assert np.all(r["qm"][c, 0] > qs[c, 0])
    assert 0.3 < r["te"][c, 0].max() / r["th"][c, 0].max() < 3.0


def test_reflection_variant_lets_the_slave_follow_the_master_through_the_wall(planar):
    # Evidence against "pd_reflection" as the default: compensating T_e on the slave makes it
    # a position servo through the 20 N m/rad wall.
    r = _loop(planar, "pd_reflection", 10.0)
    assert r["qs"][:, 0].max() > 0.8


def test_high_gain_diverges_only_with_a_lagging_velocity(planar):
    """The sampled-data bound behind the thesis' high-gain divergence (about 0.28 s): K = 200,
    a = K dt / lambda_min(M) = 1.08 > 1."""
    def run(K, lag):
        lm = DelayedForcePosition(planar, "master", K, HIGH["P"])
        ls = DelayedForcePosition(planar, "slave", K, HIGH["P"])
        return run_bilateral(planar, lm, ls, RectifiedSineForce(planar, [1.0, 0.5]),
                             SpringWall(2, 20.0, 0.3), vv=VV, vc=VC, delay=0.55, duration=1.0,
                             qd_lag=lag)
    assert np.abs(run(200.0, 0)["qm"]).max() < 0.01      # exact velocity: still
    assert np.abs(run(200.0, 1)["qm"]).max() > 0.05      # one sample old: oscillates out
    assert np.abs(run(150.0, 1)["qm"]).max() < 0.05      # a = 0.81 < 1: still


# --- stability checks -----------------------------------------------------------------------
@pytest.mark.parametrize("case", [SMALL, LARGE])
def test_thesis_cases_satisfy_theorem_4_2(planar, case, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        for side in ("master", "slave"):
            law = DelayedForcePosition(planar, side, case["K"], case["P"],
                                       delay_bounds=case["bounds"])
            assert law.stability_warnings == []
    assert caplog.records == []


def test_violated_theorem_4_2_is_a_warning_with_the_numbers(planar, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        law = DelayedForcePosition(planar, "master", [0.5, 0.9], SMALL["P"],
                                   delay_bounds=(0.35, 0.35))
    assert len(law.stability_warnings) == 1
    msg = caplog.records[0].getMessage()
    assert caplog.records[0].levelno == logging.WARNING
    assert "Km - (t1max + t2max) I" in msg and "0.7" in msg and "-0.2" in msg
    assert "[0.5, 0.9]" in msg


def test_high_gain_case_warns_with_the_sampled_data_bound(planar, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        law = DelayedForcePosition(planar, "slave", HIGH["K"], HIGH["P"],
                                   delay_bounds=HIGH["bounds"], dt=1e-3)
    assert len(law.stability_warnings) == 1                # Theorem 4.2 holds (200 > 2)
    msg = caplog.records[0].getMessage()
    a = 200.0 * 1e-3 / np.linalg.eigvalsh(planar.inertia(np.zeros(2), planar.theta_nominal))[0]
    assert a == pytest.approx(1.0815, abs=1e-3)
    assert "Ks dt / lambda_min(M)" in msg and f"{a:.4g}" in msg


# --- safety and validation ---------------------------------------------------------------------
def test_safe_output_without_a_packet_is_gravity_plus_damping():
    model = make_model("phantom_omni_3dof")
    est = make_estimate(model, q=[0.1, 0.4, -0.3], qd=[0.2, -0.1, 0.3], te=[1.0, 1.0, 1.0])
    law = DelayedForcePosition(model, "master", [0.8, 0.8, 0.8], 2.0)
    expected = model.gravity(est.q, est.theta) - 0.8 * est.qd
    np.testing.assert_allclose(law.torque(est, None, 0.0), expected, rtol=1e-12, atol=1e-15)
    old = RemoteSample(np.ones(3), np.zeros(3), np.zeros(3), np.zeros(3), age_s=0.6)
    stale = DelayedForcePosition(model, "master", 0.8, 2.0, max_age_s=0.5)
    np.testing.assert_allclose(stale.torque(est, old, 0.0), expected, rtol=1e-12, atol=1e-15)


def test_validation_names_the_side_specific_key(planar):
    with pytest.raises(ConfigError, match="Km"):
        DelayedForcePosition(planar, "master", [-0.9, 0.9], SMALL["P"])
    with pytest.raises(ConfigError, match="Ps"):
        DelayedForcePosition(planar, "slave", SMALL["K"], [1.4, 0.9, 1.0])
    with pytest.raises(ConfigError, match="variant"):
        DelayedForcePosition(planar, "slave", SMALL["K"], SMALL["P"], variant="as_printed")
    with pytest.raises(ConfigError, match="side"):
        DelayedForcePosition(planar, "operator", SMALL["K"], SMALL["P"])


def test_build_law_reads_the_thesis_flat_gain_names(planar):
    spec = {"type": "delayed_force_position", "Km": [0.9, 0.9], "Pm": [1.4, 0.9],
            "Ks": [2.2, 2.2], "Ps": [2.4, 2.0]}
    m = build_law(spec, planar, "master", {"forward": (0.05, 0.35), "backward": (0.05, 0.35)})
    s = build_law(spec, planar, "slave", (0.35, 0.35))
    np.testing.assert_array_equal(np.diag(m.K), [0.9, 0.9])
    np.testing.assert_array_equal(np.diag(s.P), [2.4, 2.0])
    assert (m.t1max, m.t2max) == (0.35, 0.35) and m.variant == "pd"
    with pytest.raises(ConfigError, match=r"controller\.Ps"):
        build_law({"type": "delayed_force_position", "Ks": 1.0}, planar, "slave")
    with pytest.raises(ConfigError, match=r"controller\.Kq"):
        build_law(dict(spec, Kq=1.0), planar, "slave")


def test_velocity_delay_steps_reads_the_previous_velocity_estimate(planar):
    # controller.velocity_delay_steps = 1 (thesis_4_5_4*): torque k damps the qd estimate of
    # sample k - 1 (zero at the first sample); the friction compensation uses the same qd
    law = DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"], velocity_delay_steps=1)
    law.engage_max_step = math.inf            # the equation, not the engagement ramp
    e1 = make_estimate(planar, q=[0.2, -0.1], qd=[0.3, -0.4], tf=[0.0, 0.0])
    e2 = make_estimate(planar, q=[0.2, -0.1], qd=[-0.5, 0.1], tf=[0.0, 0.0])
    np.testing.assert_allclose(law.torque(e1, None, 0.0), [0.0, 0.0], atol=1e-15)
    tf1 = e2.vc * np.sign(e1.qd) + e2.vv * e1.qd
    np.testing.assert_allclose(law.torque(e2, PACKET_FROM_SLAVE, 1e-3),
                               -0.9 * e1.qd - np.array([1.4, 0.9]) * (e2.q - PACKET_FROM_SLAVE.q)
                               + tf1, rtol=0, atol=1e-12)
    law.reset()
    np.testing.assert_allclose(law.torque(e2, None, 0.0), [0.0, 0.0], atol=1e-15)
    with pytest.raises(ConfigError, match="velocity_delay_steps"):
        DelayedForcePosition(planar, "master", SMALL["K"], SMALL["P"], velocity_delay_steps=0.5)
