"""Operator models: the 4/(s^2 + 4 s + 4) pre-filter's exact discretization against the analytic
step response, the thesis profiles at chosen times, task-space mapping by J^T, the impedance
hand (joint and task space) and its reaction to the device, the environment sign, building."""

import math

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.models import make_model
from eaob_teleop.sim.operator import (
    CriticallyDampedFilter,
    FilteredStepForce,
    ImpedanceHand,
    RectifiedSineForce,
    SineForce,
    SumOperator,
    build_operator,
)
from eaob_teleop.sim.plant import Plant


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


def analytic(t):
    """2 N step through 4 / (s^2 + 4 s + 4): 2 (1 - e^{-2t} (1 + 2t))."""
    t = np.asarray(t, dtype=float)
    return 2.0 * (1.0 - np.exp(-2.0 * t) * (1.0 + 2.0 * t))


def test_filter_step_response_matches_the_analytic_one():
    f = CriticallyDampedFilter(omega=2.0)
    dt = 1e-3
    ys = np.array([f.step(2.0, dt)[0] for _ in range(5000)])
    t = dt * np.arange(1, 5001)
    np.testing.assert_allclose(ys, analytic(t), rtol=0, atol=1e-12)
    # exact for any step size, also a coarse one
    g = CriticallyDampedFilter(omega=2.0)
    for _ in range(10):
        g.step(2.0, 0.37)
    assert g.y[0] == pytest.approx(float(analytic(3.7)), abs=1e-12)
    # the derivative state: y' = 2 w^2 t e^{-w t} * ... for the 2 N step: 8 t e^{-2t}
    assert g.x[1, 0] == pytest.approx(8.0 * 3.7 * math.exp(-7.4), abs=1e-12)


def test_filter_discretization_matrices_are_the_matrix_exponential():
    from scipy.linalg import expm

    w, h = 2.0, 0.05
    A = np.array([[0.0, 1.0], [-w * w, -2 * w]])
    B = np.array([0.0, w * w])
    Phi, Gamma = CriticallyDampedFilter(w).matrices(h)
    np.testing.assert_allclose(Phi, expm(A * h), rtol=1e-13)
    # Gamma = A^-1 (Phi - I) B
    np.testing.assert_allclose(Gamma, np.linalg.solve(A, (Phi - np.eye(2)) @ B), rtol=1e-12)


def test_filtered_step_operator_4_3_4(planar):
    op = FilteredStepForce(planar, [2.0, 2.0], omega=2.0, space="task")
    for t in (0.0, 0.25, 1.0, 3.0):
        np.testing.assert_allclose(op.force(t), [analytic(t)] * 2, atol=1e-14)
    # T_h = J(q)^T f_h (4.6a) at a chosen pose; as environment its torque is -T_h
    q = np.array([0.4, 0.9])
    f = np.array([analytic(1.0)] * 2)
    J = planar.jacobian(q)
    np.testing.assert_allclose(op.human_torque(1.0, q, [0, 0]), J.T @ f, rtol=1e-13)
    np.testing.assert_allclose(op.torque(1.0, q, [0, 0]), -J.T @ f, rtol=1e-13)
    assert not op.in_contact(1.0, q, [0, 0]).any()
    # the thesis' start pose is singular: only f_h2 acts, T_h = [2 f2, f2]
    np.testing.assert_allclose(op.human_torque(1.0, [0, 0], [0, 0]), [2 * f[1], f[1]], atol=1e-14)


def test_sine_profiles_4_4_3_and_4_5_4(planar):
    rotary = make_model("rotary_1dof", theta=[1.0])
    s = SineForce(rotary, 0.7)
    for t in (0.0, 0.5, 2.0, 4.0):
        assert s.human_torque(t, [0.0], [0.0])[0] == pytest.approx(0.7 * math.sin(t), abs=1e-15)
    r = RectifiedSineForce(planar, [1.0, 0.5])
    for t in (0.5, 2.0, 4.0, 5.5):
        v = math.sin(t) + abs(math.sin(t))
        np.testing.assert_allclose(r.human_torque(t, [0, 0], [0, 0]), [v, 0.5 * v], atol=1e-15)
    assert np.all(r.human_torque(4.0, [0, 0], [0, 0]) == 0.0)            # negative half: 0


def test_impedance_hand_joint_space_by_hand(planar):
    intended = [{"offset": 0.1, "sines": [{"amp": 0.5, "freq": 1.0}]},
                {"offset": 0.0, "sines": [{"amp": 0.2, "freq": 2.0}]}]
    hand = ImpedanceHand(planar, [50.0, 20.0], [2.0, 1.0], intended)
    t, q, qd = 0.7, np.array([0.3, -0.1]), np.array([0.2, 0.4])
    q_int = np.array([0.1 + 0.5 * math.sin(0.7), 0.2 * math.sin(1.4)])
    qd_int = np.array([0.5 * math.cos(0.7), 0.4 * math.cos(1.4)])
    want = np.array([50.0, 20.0]) * (q_int - q) + np.array([2.0, 1.0]) * (qd_int - qd)
    np.testing.assert_allclose(hand.human_torque(t, q, qd), want, rtol=1e-13)
    limited = ImpedanceHand(planar, [50.0, 20.0], [2.0, 1.0], intended, force_limit=1.0)
    np.testing.assert_allclose(limited.human_torque(t, q, qd), np.clip(want, -1, 1), rtol=1e-13)


def test_impedance_hand_task_space_by_hand(planar):
    intended = [{"offset": 1.2}, {"offset": 0.8}]          # hold the tool at (1.2, 0.8)
    hand = ImpedanceHand(planar, 100.0, 5.0, intended, space="task")
    q, qd = np.array([0.5, 0.7]), np.array([0.1, -0.3])
    x, J = planar.fk(q), planar.jacobian(q)
    f = 100.0 * (np.array([1.2, 0.8]) - x) + 5.0 * (0.0 - J @ qd)
    np.testing.assert_allclose(hand.human_torque(0.0, q, qd), J.T @ f, rtol=1e-13)


def test_impedance_hand_reacts_to_the_device():
    """A 1-DOF master held by the hand: pushed back by a constant 1 N m (force feedback), it
    settles where K_h (q_int - q) = 1, i.e. 1 / K_h short of the intended position."""
    rotary = make_model("rotary_1dof", theta=[0.01])
    hand = ImpedanceHand(rotary, 20.0, 1.0, [{"offset": 0.5}])
    plant = Plant(rotary, [0.01], [0.0], [0.0], [0.0], substeps=2, environment=hand)
    for _ in range(5000):
        plant.step([-1.0], 1e-3)                             # the controller resists
    assert plant.q[0] == pytest.approx(0.5 - 1.0 / 20.0, abs=1e-6)
    assert hand.human_torque(plant.t, plant.q, plant.qd)[0] == pytest.approx(1.0, abs=1e-5)


def test_build_operator_and_validation(planar):
    op = build_operator({"type": "rectified_sine", "amplitude": [1.0, 0.5]}, planar)
    assert isinstance(op, RectifiedSineForce)
    both = build_operator([{"type": "sine", "amplitude": 0.7},
                           {"type": "filtered_step", "amplitude": 2.0}], planar)
    assert isinstance(both, SumOperator)
    np.testing.assert_allclose(both.human_torque(1.0, [0, 0], [0, 0]),
                               [0.7 * math.sin(1.0) + analytic(1.0)] * 2, atol=1e-14)
    hand = build_operator({"type": "impedance_hand", "stiffness": 10, "damping": 1,
                           "intended": [{"offset": 0.1}, {"offset": 0.2}]}, planar)
    np.testing.assert_allclose(hand.human_torque(0.0, [0, 0], [0, 0]), [1.0, 2.0])
    with pytest.raises(ConfigError, match=r"operator\.type"):
        build_operator({"type": "push"}, planar)
    with pytest.raises(ConfigError, match=r"operator\.amplitude"):
        build_operator({"type": "sine", "amplitude": [1, 2, 3]}, planar)
    with pytest.raises(ConfigError, match="operator"):
        build_operator({"type": "sine", "amplitude": 1, "frequency": 2}, planar)
    with pytest.raises(ConfigError, match=r"operator\.space"):
        build_operator({"type": "sine", "amplitude": 1, "space": "cartesian"}, planar)
    with pytest.raises(ConfigError, match=r"operator\.1\.type"):
        build_operator([{"type": "sine", "amplitude": 1}, {"amplitude": 1}], planar)
