"""Plant: RK4 against closed-form solutions, energy identities, ZOH and per-stage T_e."""

import math

import numpy as np
import pytest

from eaob_teleop.models import make_model
from eaob_teleop.sim.environment import Environment, SpringWall, SumEnvironment
from eaob_teleop.sim.plant import Plant


def _linear_spring(k):
    """A two-sided linear spring T_e = k q from two one-sided walls at 0."""
    return SumEnvironment([SpringWall(1, k, 0.0, direction=1), SpringWall(1, k, 0.0, direction=-1)])


def _msd_exact(t, m, c, k, q0):
    """Underdamped m q'' + c q' + k q = 0, q(0) = q0, q'(0) = 0."""
    wn = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - zeta**2)
    return q0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def _simulate_msd(dt, substeps, T=2.0, m=1.0, c=2.0, k=100.0, q0=0.1):
    model = make_model("rotary_1dof")
    # damper as viscous friction vv = c; spring as the environment (M q'' + c q' = -T_e = -k q)
    plant = Plant(model, [m], [c], [0.0], [q0], [0.0], substeps=substeps, environment=_linear_spring(k))
    N = int(round(T / dt))
    q = np.empty(N + 1)
    q[0] = q0
    for i in range(N):
        plant.step([0.0], dt, i * dt)
        q[i + 1] = plant.q[0]
    return np.arange(N + 1) * dt, q


def test_rk4_matches_mass_spring_damper_within_bound():
    # omega_n = 10 rad/s, zeta = 0.1, h = 1 ms: RK4's global error is O((omega h)^4) ~ 1e-8 of the
    # amplitude over 2 s; the bound asserted is 1e-9 rad absolute on a 0.1 rad oscillation.
    t, q = _simulate_msd(1e-3, 1)
    err = np.max(np.abs(q - _msd_exact(t, 1.0, 2.0, 100.0, 0.1)))
    assert err < 1e-9


def test_rk4_is_fourth_order():
    t1, q1 = _simulate_msd(4e-3, 1)
    t2, q2 = _simulate_msd(2e-3, 1)
    e1 = np.max(np.abs(q1 - _msd_exact(t1, 1.0, 2.0, 100.0, 0.1)))
    e2 = np.max(np.abs(q2 - _msd_exact(t2, 1.0, 2.0, 100.0, 0.1)))
    assert 12.0 < e1 / e2 < 20.0  # 2^4 = 16


def test_substeps_equal_smaller_period():
    # 2 substeps of dt/2 == 2 periods of dt/2 with the torque held
    _, qa = _simulate_msd(2e-3, 2)
    _, qb = _simulate_msd(1e-3, 1)
    np.testing.assert_allclose(qa, qb[::2], rtol=0, atol=1e-15)


def test_zero_order_hold_free_mass_exact():
    # free mass, constant torque: RK4 is exact for the quadratic q(t)
    model = make_model("rotary_1dof")
    plant = Plant(model, [2.0], [0.0], [0.0], [0.3], [0.5], substeps=3)
    q, qd = plant.step([4.0], 0.01, 0.0)
    assert q[0] == pytest.approx(0.3 + 0.5 * 0.01 + 0.5 * 2.0 * 0.01**2, abs=1e-15)
    assert qd[0] == pytest.approx(0.5 + 2.0 * 0.01, abs=1e-15)
    assert plant.qdd[0] == pytest.approx(2.0)
    assert plant.t == pytest.approx(0.01)


class _Spy(Environment):
    def __init__(self):
        super().__init__(1)
        self.times = []

    def _te(self, t, q, qd):
        self.times.append(t)
        return [0.0]


def test_environment_evaluated_at_every_rk4_stage():
    spy = _Spy()
    plant = Plant(make_model("rotary_1dof"), [1.0], [0.0], [0.0], [0.0], substeps=2, environment=spy)
    plant.step([0.0], 0.002, 1.0)
    np.testing.assert_allclose(spy.times, [1.0, 1.0005, 1.0005, 1.001, 1.001, 1.0015, 1.0015, 1.002])


def test_stiff_wall_converges_with_substeps():
    # a 1e4 N m/rad wall (omega 100 rad/s) hit at 0.5 rad/s: 4 substeps vs a 64-substep reference
    model = make_model("rotary_1dof")

    def run(sub):
        p = Plant(model, [1.0], [0.0], [0.0], [-0.01], [0.5], substeps=sub,
                  environment=SpringWall(1, 1e4, 0.0))
        for i in range(100):
            p.step([0.0], 1e-3, i * 1e-3)
        return p.q[0], p.qd[0]

    ref = run(64)
    got = run(4)
    assert abs(got[0] - ref[0]) < 1e-6 and abs(got[1] - ref[1]) < 1e-4
    # the wall pushed the mass back out: it bounced
    assert ref[1] < 0.0


def test_passive_energy_conserved_without_friction():
    model = make_model("planar_2dof")
    plant = Plant(model, [1.0, 2.0], [0.0, 0.0], [0.0, 0.0], [0.2, -0.4], [1.0, -2.0], substeps=2)
    e0 = plant.energy()
    for i in range(2000):
        plant.step([0.0, 0.0], 1e-3, i * 1e-3)
    assert abs(plant.energy() - e0) < 1e-9 * e0


@pytest.mark.parametrize("name", ["planar_2dof", "phantom_omni_3dof"])
def test_energy_dissipation_with_friction_is_monotone(name):
    model = make_model(name)
    n = model.n
    vv = np.full(n, 0.05 if name == "planar_2dof" else 2e-3)
    vc = np.full(n, 0.01 if name == "planar_2dof" else 1e-3)
    rng = np.random.default_rng(3)
    plant = Plant(model, model.theta_nominal, vv, vc, rng.uniform(-0.3, 0.3, n), rng.uniform(-1, 1, n))
    energies = [plant.energy()]
    for i in range(3000):
        plant.step(np.zeros(n), 1e-3, i * 1e-3)
        energies.append(plant.energy())
    e = np.array(energies)
    # with T_c = 0 and T_e = 0: dE/dt = -qd^T T_f = -(vv qd^2 + vc |qd|) <= 0
    assert np.all(np.diff(e) <= 1e-12 * abs(e[0]))
    assert e[-1] < e[0]


def test_truth_attributes_consistent():
    model = make_model("planar_2dof")
    wall = SpringWall(2, [5.0, 10.0], [0.0, 0.0])
    plant = Plant(model, [1.0, 2.0], [0.065, 0.065], [0.013, 0.013], [0.1, 0.2], [0.5, -0.5], environment=wall)
    plant.step([0.3, 0.1], 1e-3, 0.0)
    np.testing.assert_allclose(plant.te, wall.torque(plant.t, plant.q, plant.qd))
    np.testing.assert_allclose(plant.tf, 0.013 * np.sign(plant.qd) + 0.065 * plant.qd)
    tau = np.array([0.3, 0.1]) - plant.te - plant.tf
    np.testing.assert_allclose(plant.qdd, model.forward_dynamics(plant.q, plant.qd, tau, [1.0, 2.0]), rtol=1e-12)
    np.testing.assert_array_equal(plant.in_contact(), [True, True])


def test_arguments_validated():
    model = make_model("planar_2dof")
    with pytest.raises(ValueError, match="q0"):
        Plant(model, [1.0, 2.0], 0.0, 0.0, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="substeps"):
        Plant(model, [1.0, 2.0], 0.0, 0.0, [0.0, 0.0], substeps=0)
    with pytest.raises(ValueError, match="theta"):
        Plant(model, [1.0], 0.0, 0.0, [0.0, 0.0])
    p = Plant(model, [1.0, 2.0], 0.0, 0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="tau_c"):
        p.step([1.0], 1e-3)
