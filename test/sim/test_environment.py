"""Environments: exact values at chosen times and states, contact flags, building from specs."""

import math

import numpy as np
import pytest

from eaob_teleop.sim.environment import (
    NoEnvironment,
    PulseTrain,
    RaisedCosine,
    SpringWall,
    SquareWave,
    SumEnvironment,
    build_environment,
)


def test_spring_wall_positive_side_exact():
    wall = SpringWall(2, [5.0, 10.0], [0.3, 0.3])       # thesis 3.7: Te = 5 (q1 - 0.3), 10 (q2 - 0.3)
    q = np.array([0.5, 0.25])
    np.testing.assert_array_equal(wall.torque(0.0, q, [0.0, 0.0]), [5.0 * (0.5 - 0.3), 0.0])
    np.testing.assert_array_equal(wall.in_contact(0.0, q, [0.0, 0.0]), [True, False])
    # exactly at the wall: no contact, no torque
    np.testing.assert_array_equal(wall.torque(0.0, [0.3, 0.3], [1.0, 1.0]), [0.0, 0.0])
    np.testing.assert_array_equal(wall.in_contact(0.0, [0.3, 0.3], [0.0, 0.0]), [False, False])


def test_spring_wall_negative_side():
    wall = SpringWall(1, 20.0, -0.1, direction=-1)
    assert wall.torque(0.0, [-0.15], [0.0])[0] == pytest.approx(20.0 * (-0.05))
    assert wall.torque(0.0, [-0.05], [0.0])[0] == 0.0
    assert wall.in_contact(0.0, [-0.15], [0.0])[0]
    assert not wall.in_contact(0.0, [0.0], [0.0])[0]


def test_spring_wall_damping_never_pulls():
    wall = SpringWall(1, 100.0, 0.0, damping=2.0)
    # moving in: spring + damper
    assert wall.torque(0.0, [0.01], [0.5])[0] == pytest.approx(100.0 * 0.01 + 2.0 * 0.5)
    # moving out fast: the damper would pull; clipped to 0
    assert wall.torque(0.0, [0.01], [-1.0])[0] == 0.0
    assert wall.torque(0.0, [0.01], [-0.2])[0] == pytest.approx(1.0 - 0.4)
    neg = SpringWall(1, 100.0, 0.0, damping=2.0, direction=-1)
    assert neg.torque(0.0, [-0.01], [1.0])[0] == 0.0


def test_spring_wall_zero_stiffness_is_no_wall():
    wall = SpringWall(3, [0.0, 35.0, 0.0], [0.0, -0.1, 0.0], direction=[1, -1, 1])
    q = np.array([1.0, -0.2, 1.0])
    np.testing.assert_allclose(wall.torque(0.0, q, np.zeros(3)), [0.0, 35.0 * -0.1, 0.0])
    np.testing.assert_array_equal(wall.in_contact(0.0, q, np.zeros(3)), [False, True, False])


def test_pulse_train_exact_at_chosen_times():
    p = PulseTrain(2, [3.0, 3.0], period=10.0, duty=0.5, start=2.5)   # 3.7 sim 2 as configured
    on = [2.5, 3.0, 7.49, 12.5, 17.0]
    off = [0.0, 2.49, 7.5, 8.0, 12.49, 17.5, 19.9]
    for t in on:
        np.testing.assert_array_equal(p.torque(t, [0, 0], [0, 0]), [3.0, 3.0])
        assert p.in_contact(t, [0, 0], [0, 0]).all()
    for t in off:
        np.testing.assert_array_equal(p.torque(t, [0, 0], [0, 0]), [0.0, 0.0])
        assert not p.in_contact(t, [0, 0], [0, 0]).any()


def test_square_wave_exact_at_chosen_times():
    s = SquareWave(1, level=0.8, duty=0.6, period=5.0, start=2.0)       # 3.8.4 as configured
    assert s.torque(1.9, [0], [0])[0] == 0.0     # before start
    assert s.torque(2.0, [0], [0])[0] == 0.8
    assert s.torque(4.99, [0], [0])[0] == 0.8
    assert s.torque(5.0, [0], [0])[0] == 0.0     # 60 % of 5 s after 2 s
    assert s.torque(6.99, [0], [0])[0] == 0.0
    assert s.torque(7.0, [0], [0])[0] == 0.8
    low = SquareWave(1, level=1.0, duty=0.25, period=4.0, low=-0.5)
    assert low.torque(0.5, [0], [0])[0] == 1.0 and low.torque(2.0, [0], [0])[0] == -0.5
    assert low.in_contact(2.0, [0], [0])[0]      # |T_e| > 0


def test_raised_cosine_exact():
    rc = RaisedCosine(2, [3.0, 1.0], period=10.0)
    np.testing.assert_allclose(rc.torque(0.0, [0, 0], [0, 0]), [0.0, 0.0], atol=0)
    np.testing.assert_allclose(rc.torque(5.0, [0, 0], [0, 0]), [3.0, 1.0], rtol=1e-15)
    np.testing.assert_allclose(rc.torque(2.5, [0, 0], [0, 0]), [1.5, 0.5], rtol=1e-15)
    t = 1.234
    np.testing.assert_allclose(rc.torque(t, [0, 0], [0, 0])[0], 1.5 * (1 - math.cos(2 * math.pi * t / 10.0)))
    thr = RaisedCosine(1, 3.0, period=10.0, contact_threshold=0.05)
    assert not thr.in_contact(0.01, [0], [0])[0] and thr.in_contact(5.0, [0], [0])[0]


def test_sum_of_environments():
    env = SumEnvironment([SpringWall(1, 10.0, 0.0), PulseTrain(1, 1.0, period=2.0, duty=0.5)])
    assert env.torque(0.5, [0.1], [0.0])[0] == pytest.approx(1.0 + 1.0)
    assert env.torque(1.5, [0.1], [0.0])[0] == pytest.approx(1.0)
    assert env.in_contact(1.5, [-0.1], [0.0])[0] == False  # noqa: E712
    assert env.in_contact(0.5, [-0.1], [0.0])[0]
    both = SpringWall(1, 10.0, 0.0) + SpringWall(1, 10.0, 0.0, direction=-1)
    assert both.torque(0.0, [-0.2], [0.0])[0] == pytest.approx(-2.0)


def test_build_environment_and_validation():
    env = build_environment([{"type": "spring_wall", "stiffness": 5.0, "position": 0.3},
                             {"type": "pulse", "peak": 1.0, "period": 2.0}], 2)
    assert isinstance(env, SumEnvironment) and env.n == 2
    assert isinstance(build_environment([], 2), NoEnvironment)
    with pytest.raises(ValueError, match="stiffness"):
        SpringWall(1, -1.0, 0.0)
    with pytest.raises(ValueError, match="direction"):
        SpringWall(1, 1.0, 0.0, direction=0)
    with pytest.raises(ValueError, match="duty"):
        PulseTrain(1, 1.0, period=1.0, duty=1.5)
    with pytest.raises(ValueError, match="period"):
        RaisedCosine(1, 1.0, period=0.0)
    with pytest.raises(ValueError, match="peak"):
        PulseTrain(2, [1.0, 2.0, 3.0], period=1.0)
