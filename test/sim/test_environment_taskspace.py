"""Hunt-Crossley walls (joint space) and plane walls in task space: forces against hand
computations, the J^T mapping, one-sidedness, energy of an elastic impact, building with and
without the model."""

import math

import numpy as np
import pytest

from eaob_teleop.models import make_model
from eaob_teleop.sim.environment import (
    ENVIRONMENT_TYPES,
    HuntCrossleyWall,
    SpringWall,
    SumEnvironment,
    TaskSpaceWall,
    build_environment,
)
from eaob_teleop.sim.plant import Plant


@pytest.fixture(scope="module")
def planar():
    return make_model("planar_2dof")


def test_hunt_crossley_force_by_hand():
    wall = HuntCrossleyWall(2, [400.0, 50.0], [0.3, -0.1], exponent=[1.5, 1.0],
                            damping=[30.0, 2.0], direction=[1, -1])
    q, qd = np.array([0.34, -0.15]), np.array([0.2, -0.5])
    x1, xd1 = 0.04, 0.2                          # penetration and its rate, joint 1
    x2, xd2 = 0.05, 0.5                          # joint 2: wall on the negative side
    f1 = 400.0 * x1 ** 1.5 + 30.0 * x1 ** 1.5 * xd1
    f2 = 50.0 * x2 + 2.0 * x2 * xd2
    np.testing.assert_allclose(wall.torque(0.0, q, qd), [f1, -f2], rtol=1e-14)
    np.testing.assert_array_equal(wall.in_contact(0.0, q, qd), [True, True])
    # leaving fast: k x^e + lambda x^e xd < 0 would pull; clipped to 0
    assert wall.torque(0.0, [0.34, 0.0], [-20.0, 0.0])[0] == 0.0
    # outside: nothing
    np.testing.assert_array_equal(wall.torque(0.0, [0.2, 0.0], [1.0, 1.0]), [0.0, 0.0])
    with pytest.raises(ValueError, match="exponent"):
        HuntCrossleyWall(1, 1.0, 0.0, exponent=0.0)


def test_hunt_crossley_elastic_impact_conserves_energy():
    """Undamped HC wall: 0.5 M qd^2 + k x^(e+1) / (e+1) is conserved through the impact, and the
    arm leaves with the speed it came in; with lambda > 0 it leaves slower."""
    rotary = make_model("rotary_1dof", theta=[0.02])
    k, e = 500.0, 1.5

    def impact(lam):
        wall = HuntCrossleyWall(1, k, 0.0, exponent=e, damping=lam)
        plant = Plant(rotary, [0.02], [0.0], [0.0], [-0.05], qd0=[1.0], substeps=4,
                      environment=wall)
        energies = []
        for _ in range(600):
            plant.step([0.0], 1e-3)
            x = max(plant.q[0], 0.0)
            energies.append(0.5 * 0.02 * plant.qd[0] ** 2 + k * x ** (e + 1) / (e + 1))
        return plant.qd[0], np.array(energies)

    v_out, E = impact(0.0)
    assert v_out == pytest.approx(-1.0, abs=1e-6)
    assert np.ptp(E) < 1e-6 * E[0]
    v_damped, _ = impact(20.0)
    assert -1.0 < v_damped < -0.1


def test_task_space_wall_J_transpose_mapping_by_hand(planar):
    # the 4.3.4 wall f_e1 = 5 (Z_s1 - 1.0), one-sided
    wall = TaskSpaceWall(planar, normal=[1.0, 0.0], point=[1.0, 0.0], stiffness=5.0)
    q = np.array([0.3, 0.6])
    Z = np.array([math.cos(0.3) + math.cos(0.9), math.sin(0.3) + math.sin(0.9)])   # (4.14)
    J = np.array([[-math.sin(0.3) - math.sin(0.9), -math.sin(0.9)],
                  [math.cos(0.3) + math.cos(0.9), math.cos(0.9)]])                   # (4.13b)
    f_e = np.array([5.0 * (Z[0] - 1.0), 0.0])
    np.testing.assert_allclose(wall.force(0.0, q, [0, 0]), f_e, rtol=1e-13)
    np.testing.assert_allclose(wall.torque(0.0, q, [0, 0]), J.T @ f_e, rtol=1e-13)   # (4.6b)
    np.testing.assert_array_equal(wall.in_contact(0.0, q, [0, 0]), [True, True])
    # outside the wall (Z1 < 1): nothing
    far = np.array([1.2, 1.5])
    assert planar.fk(far)[0] < 1.0
    np.testing.assert_array_equal(wall.torque(0.0, far, [1, 1]), [0.0, 0.0])
    assert not wall.in_contact(0.0, far, [0, 0]).any()


def test_task_space_wall_oblique_normal_damping_and_hunt_crossley(planar):
    nu = np.array([1.0, 1.0]) / math.sqrt(2.0)
    p = np.array([0.9, 0.9])
    q, qd = np.array([0.4, 0.5]), np.array([0.3, -0.2])
    x, J = planar.fk(q), planar.jacobian(q)
    delta = float(nu @ (x - p))
    rate = float(nu @ (J @ qd))
    assert delta > 0
    lin = TaskSpaceWall(planar, [2.0, 2.0], p, stiffness=50.0, damping=3.0)  # normal normalized
    f = 50.0 * delta + 3.0 * rate
    np.testing.assert_allclose(lin.torque(0.0, q, qd), J.T @ (f * nu), rtol=1e-12)
    hc = TaskSpaceWall(planar, nu, p, stiffness=50.0, damping=3.0, contact_model="hunt_crossley",
                       exponent=1.5)
    f = 50.0 * delta ** 1.5 + 3.0 * delta ** 1.5 * rate
    np.testing.assert_allclose(hc.torque(0.0, q, qd), J.T @ (f * nu), rtol=1e-12)
    # the damper never pulls
    assert not np.any(lin.torque(0.0, q, -200.0 * qd / np.linalg.norm(qd)))
    with pytest.raises(ValueError, match="normal"):
        TaskSpaceWall(planar, [0.0, 0.0], p, 1.0)
    with pytest.raises(ValueError, match="contact_model"):
        TaskSpaceWall(planar, nu, p, 1.0, contact_model="kelvin")


def test_task_space_wall_on_the_phantom_3d():
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    x = np.asarray(model.fk(q))
    wall = TaskSpaceWall(model, [0.0, 0.0, 1.0], x - np.array([0.0, 0.0, 0.01]), stiffness=800.0)
    np.testing.assert_allclose(wall.torque(0.0, q, np.zeros(3)),
                               model.jacobian(q).T @ np.array([0.0, 0.0, 8.0]), rtol=1e-10)


def test_build_environment_with_and_without_the_model(planar):
    specs = [{"type": "task_space_wall", "normal": [1, 0], "point": [1, 0], "stiffness": 5.0},
             {"type": "task_space_wall", "normal": [0, 1], "point": [0, 1], "stiffness": 5.0}]
    env = build_environment(specs, 2, model=planar)
    assert isinstance(env, SumEnvironment)
    q = np.array([0.3, 0.6])
    Z = planar.fk(q)
    f = 5.0 * np.maximum(Z - 1.0, 0.0)
    np.testing.assert_allclose(env.torque(0.0, q, [0, 0]), planar.jacobian(q).T @ f, rtol=1e-13)
    with pytest.raises(ValueError, match="model"):
        build_environment(specs, 2)
    # backwards compatible: joint-space types with n only, the same objects as before
    old = build_environment([{"type": "spring_wall", "stiffness": 20.0, "position": 0.3}], 2)
    assert isinstance(old, SpringWall)
    hc = build_environment([{"type": "hunt_crossley", "stiffness": 20.0, "position": 0.3,
                             "exponent": 1.0}], 2)
    np.testing.assert_allclose(hc.torque(0.0, [0.4, 0.2], [0, 0]), [2.0, 0.0])
    assert "hunt_crossley" in ENVIRONMENT_TYPES and "task_space_wall" not in ENVIRONMENT_TYPES
