"""EAOB force-position (4.8)-(4.10): master and slave torques against hand computations with the
printed (3.28) inertia, the (4.9b) integral, the task-space force recovery through J^T, the
4.3.4 closed loop reaching f_h = f_e, warnings and the safe output."""

import logging
import sys
from math import cos, sin
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bilateral_harness import make_estimate, run_bilateral  # noqa: E402

from eaob_teleop.control import EaobForcePosition, RemoteSample, build_law  # noqa: E402
from eaob_teleop.errors import ConfigError  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.sim.environment import TaskSpaceWall  # noqa: E402
from eaob_teleop.sim.operator import FilteredStepForce  # noqa: E402

# thesis_4_3_4: master (K_f, K_fi, K_v, K_p) mapped by position, slave (K_v, K_p)
MASTER_GAINS = {"Kf": 0.5, "Kfi": 1.4, "Kv": 200.0, "Kp": 5000.0}
SLAVE_GAINS = {"Kv": 40.0, "Kp": 400.0}


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


def M_printed(q2, t1=1.0, t2=2.0):
    """(3.28) / (4.13b) for l1 = l2."""
    c = cos(q2)
    return np.array([[t1 + 2 * t2 + 2 * t2 * c, t2 + t2 * c], [t2 + t2 * c, t2]])


def Vqd_printed(q2, qd, t2=2.0):
    """(4.13b) V qd = [[-2 t2 qd2 s, -t2 qd2 s], [t2 qd1 s, 0]] qd."""
    s = sin(q2)
    V = np.array([[-2 * t2 * qd[1] * s, -t2 * qd[1] * s], [t2 * qd[0] * s, 0.0]])
    return V @ qd


def test_master_torque_and_integral_by_hand(planar):
    law = EaobForcePosition(planar, "master", reflection="joint", **MASTER_GAINS)
    q, qd = np.array([0.3, 0.6]), np.array([0.1, -0.2])
    te = np.array([-0.8, -0.3])                     # J^T f_h_hat = -te = [0.8, 0.3]
    tf = np.array([0.01, -0.02])
    est = make_estimate(planar, q=q, qd=qd, te=te, tf=tf)
    packet = RemoteSample(q.copy(), np.zeros(2), np.zeros(2), np.array([0.2, 0.1]), 0.0)
    err = np.array([0.6, 0.2])                       # J^T (f_h - f_e)

    def expected(integral):
        q_f = 0.5 * err + 1.4 * integral                              # (4.9b)
        a = -200.0 * qd + 5000.0 * (q_f - q)                          # (4.9a)
        return M_printed(q[1]) @ a + Vqd_printed(q[1], qd) + tf + te  # (4.8a): -J^T f_h = +te

    np.testing.assert_allclose(law.torque(est, packet, 0.0), expected(np.zeros(2)), rtol=1e-12)
    np.testing.assert_allclose(law.torque(est, packet, 0.01), expected(0.01 * err), rtol=1e-12)
    np.testing.assert_allclose(law.integral, 0.01 * err, rtol=1e-12)
    # no packet: safe output, the integral holds still and resumes from the no-packet time
    law.torque(est, None, 0.5)
    law.torque(est, packet, 0.52)
    np.testing.assert_allclose(law.integral, 0.03 * err, rtol=1e-12)


def test_slave_torque_by_hand(planar):
    law = EaobForcePosition(planar, "slave", **SLAVE_GAINS)
    q, qd = np.array([-0.2, 0.9]), np.array([0.3, 0.1])
    est = make_estimate(planar, q=q, qd=qd, te=[0.5, -0.25], tf=[0.0, 0.01])
    packet = RemoteSample(np.array([-0.1, 0.8]), np.array([0.2, 0.3]), np.array([1.0, -2.0]),
                          np.zeros(2), 0.0)
    a = packet.qdd + 40.0 * (packet.qd - qd) + 400.0 * (packet.q - q)          # (4.10)
    expected = M_printed(q[1]) @ a + Vqd_printed(q[1], qd) + est.tf + est.te   # (4.8b)
    np.testing.assert_allclose(law.torque(est, packet, 0.0), expected, rtol=1e-12)


@pytest.mark.parametrize("q_m, q_s", [([0.3, 0.6], [0.3, 0.6]),      # same pose
                                      ([0.3, 0.6], [0.1, 1.2]),      # different poses
                                      ([0.0, 0.0], [0.0, 0.0])])     # singular start pose
def test_task_space_reflection_is_J_m_transpose_of_the_slave_force(planar, q_m, q_s):
    law = EaobForcePosition(planar, "master", **MASTER_GAINS)
    f_e = np.array([1.5, -0.7])
    Te_slave = planar.jacobian(np.array(q_s)).T @ f_e             # what the slave estimates
    packet = RemoteSample(np.array(q_s), np.zeros(2), np.zeros(2), Te_slave, 0.0)
    got = law.reflected_torque(np.array(q_m), packet)
    if np.linalg.matrix_rank(planar.jacobian(np.array(q_s))) == 2:
        want = planar.jacobian(np.array(q_m)).T @ f_e
    else:   # only the part J^T f can carry: with J_m = J_s it is T_e itself
        want = Te_slave
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


def test_closed_loop_4_3_4_reaches_force_balance(planar):
    """4.3.4 without observers or delay: a 2 N task-space step through 4/(s^2 + 4 s + 4) on the
    master, walls f_e = 5 (Z_s - 1) per axis on the slave. The integral action brings
    f_h = f_e, i.e. Z_s = (1.4, 1.4), with the slave on the master (e -> 0). Near the stretched
    pose the approach is slow (Z_s = (1.391, 1.390) at 10 s, (1.394, 1.393) at 12 s)."""
    lm = EaobForcePosition(planar, "master", **MASTER_GAINS)
    ls = EaobForcePosition(planar, "slave", **SLAVE_GAINS)
    op = FilteredStepForce(planar, [2.0, 2.0], omega=2.0, space="task")
    env = TaskSpaceWall(planar, [1, 0], [1, 0], 5.0) + TaskSpaceWall(planar, [0, 1], [0, 1], 5.0)
    r = run_bilateral(planar, lm, ls, op, env, vv=[0, 0], vc=[0, 0], delay=0.0, duration=12.0)
    assert r["t"][-1] > 11.99
    Z = planar.fk(r["qs"][-1])
    np.testing.assert_allclose(Z, [1.4, 1.4], atol=1e-2)
    np.testing.assert_allclose(r["qm"][-1], r["qs"][-1], atol=1e-3)
    np.testing.assert_allclose(r["th"][-1], r["te"][-1], atol=2e-2)


def test_stability_warnings(planar, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        law = EaobForcePosition(planar, "master", **MASTER_GAINS)
        assert law.stability_warnings == []
        law = EaobForcePosition(planar, "master", **dict(MASTER_GAINS, Kfi=0.0),
                                delay_bounds=(0.05, 0.1))
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 2
    assert any("Kfi positive definite" in m and "0" in m for m in msgs)
    assert any("t1max=0.05 s, t2max=0.1 s" in m for m in msgs)


def test_safe_output_and_validation(planar):
    law = EaobForcePosition(planar, "slave", **SLAVE_GAINS)
    est = make_estimate(planar, q=[0.1, 0.2], qd=[0.5, -0.5])
    M0 = M_printed(0.0)
    np.testing.assert_allclose(law.torque(est, None, 0.0), -(M0 * 40.0) @ est.qd, rtol=1e-12)
    with pytest.raises(ConfigError, match="Kfi"):
        EaobForcePosition(planar, "master", Kv=200, Kp=5000, Kf=0.5)
    with pytest.raises(ConfigError, match="reflection"):
        EaobForcePosition(planar, "master", reflection="cartesian", **MASTER_GAINS)
    spec = {"type": "force_position", "master": MASTER_GAINS, "slave": SLAVE_GAINS}
    assert np.diag(build_law(spec, planar, "slave").Kp).tolist() == [400.0, 400.0]
    assert np.diag(build_law(spec, planar, "master").Kfi).tolist() == [1.4, 1.4]
    with pytest.raises(ConfigError, match=r"controller\.Kfi"):
        build_law({"type": "force_position", "Kv": 1, "Kp": 1, "Kf": 1}, planar, "master")
