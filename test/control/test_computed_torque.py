"""Computed torque (3.39)/(3.46)/(5.12): exact tracking on the true model with exact estimates."""

import math

import numpy as np
import pytest

from eaob_teleop.control import ComputedTorque
from eaob_teleop.estimation.base import Estimate
from eaob_teleop.models import make_model
from eaob_teleop.sim.plant import Plant
from eaob_teleop.sim.trajectory import SumOfSines


def _truth_estimate(plant, model):
    """An Estimate that is exactly the plant's truth (the ideal observer)."""
    n = model.n
    return Estimate(q=plant.q.copy(), qd=plant.qd.copy(), qdd=np.zeros(n), te=np.zeros(n),
                    tf=plant.friction(plant.qd), theta=plant.theta.copy(), vv=plant.vv.copy(),
                    vc=plant.vc.copy())


def _track(name, dt, T=3.0, offset=None):
    model = make_model(name)
    n = model.n
    traj = SumOfSines(np.full((n, 1), 0.5), np.ones((n, 1)), np.zeros((n, 1)), np.zeros(n))
    q0, qd0, _ = traj.evaluate(0.0)
    if offset is not None:
        q0 = q0 + offset
    # friction is compensated from the estimate at the sample; a Coulomb step inside a held
    # period is not (ZOH). On the Phantom (M33 ~ 6e-4 kg m^2) a Coulomb term much larger than the
    # inertial torque then dominates at velocity reversals, so it is left out there.
    vv = np.full(n, 0.05 if name == "planar_2dof" else 2e-3)
    vc = np.full(n, 0.01 if name == "planar_2dof" else 0.0)
    plant = Plant(model, model.theta_nominal, vv, vc, q0, qd0, substeps=2)
    Kp = np.full(n, 49.0)
    Kd = np.full(n, 14.0)
    ctrl = ComputedTorque(model, Kp, Kd)
    N = int(round(T / dt))
    err = np.empty((N + 1, n))
    for k in range(N + 1):
        t = k * dt
        qd_, qdd_, qddd_ = traj.evaluate(t)
        err[k] = qd_ - plant.q
        tau = ctrl.torque(_truth_estimate(plant, model), qd_, qdd_, qddd_)
        plant.step(tau, dt, t)
    return np.arange(N + 1) * dt, err


@pytest.mark.parametrize("name", ["planar_2dof", "phantom_omni_3dof"])
def test_exact_tracking_error_vanishes_with_dt(name):
    _, e1 = _track(name, 2e-3)
    _, e2 = _track(name, 5e-4)
    m1, m2 = np.max(np.abs(e1)), np.max(np.abs(e2))
    # only the zero-order hold of T_c is left: an O(dt) error that goes to 0 with dt
    assert m1 < (1e-4 if name == "planar_2dof" else 2e-3)
    assert m2 < m1 / 3.0


def test_error_dynamics_are_the_pd_closed_loop():
    # with exact model and estimates, e = q_d - q obeys e'' + Kd e' + Kp e = 0 (poles -7, -7)
    dt = 2.5e-4
    e0 = np.array([0.05, -0.03])
    t, err = _track("planar_2dof", dt, T=1.5, offset=-e0)   # q(0) = q_d(0) - e0
    # critically damped: e(t) = e0 (1 + 7 t) exp(-7 t) for e'(0) = 0
    expected = e0[None, :] * ((1 + 7 * t) * np.exp(-7 * t))[:, None]
    assert np.max(np.abs(err - expected)) < 2e-3 * np.max(np.abs(e0))


def test_law_numbers_rotary():
    model = make_model("rotary_1dof")
    ctrl = ComputedTorque(model, Kp=1600.0, Kd=80.0)
    est = Estimate(q=np.array([0.1]), qd=np.array([0.2]), qdd=np.zeros(1), te=np.array([9.9]),
                   tf=np.array([0.004]), theta=np.array([5e-3]), vv=np.zeros(1), vc=np.zeros(1))
    tau = ctrl.torque(est, np.array([0.15]), np.array([0.1]), np.array([-0.3]))
    a = -0.3 + 80.0 * (0.1 - 0.2) + 1600.0 * (0.15 - 0.1)
    assert tau[0] == pytest.approx(5e-3 * a + 0.004, rel=1e-12)   # T_e is not compensated
    # the controller uses the estimate's theta (not the model's nominal one)
    est.theta = np.array([1e-2])
    assert ctrl.torque(est, np.array([0.15]), np.array([0.1]), np.array([-0.3]))[0] == pytest.approx(1e-2 * a + 0.004)


def test_gravity_compensated_on_phantom():
    model = make_model("phantom_omni_3dof")
    th = model.theta_nominal
    ctrl = ComputedTorque(model, Kp=0.0, Kd=0.0, compensate_friction=False)
    q = np.array([0.1, 0.2, -0.3])
    est = Estimate(q=q, qd=np.zeros(3), qdd=np.zeros(3), te=np.zeros(3), tf=np.ones(3),
                   theta=th, vv=np.zeros(3), vc=np.zeros(3))
    np.testing.assert_allclose(ctrl.torque(est, q, np.zeros(3), np.zeros(3)), model.gravity(q, th), rtol=1e-12)


def test_saturation_and_gain_validation():
    model = make_model("planar_2dof")
    ctrl = ComputedTorque(model, [49, 49], [14, 14], tau_max=[1.0, 0.5])
    est = Estimate(q=np.zeros(2), qd=np.zeros(2), qdd=np.zeros(2), te=np.zeros(2), tf=np.zeros(2),
                   theta=np.array([1.0, 2.0]), vv=np.zeros(2), vc=np.zeros(2))
    q_d = np.array([1.0, -1.0])
    free = ComputedTorque(model, [49, 49], [14, 14]).torque(est, q_d, np.zeros(2), np.zeros(2))
    tau = ctrl.torque(est, q_d, np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(tau, np.clip(free, [-1.0, -0.5], [1.0, 0.5]))
    assert np.all(np.abs(free) > [1.0, 0.5])
    assert ctrl.saturated.all()
    with pytest.raises(ValueError, match="Kp"):
        ComputedTorque(model, [-1.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="Kd"):
        ComputedTorque(model, 1.0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="tau_max"):
        ComputedTorque(model, 1.0, 1.0, tau_max=[0.0, 1.0])
    full = ComputedTorque(model, [[49.0, 0.0], [0.0, 49.0]], np.diag([14.0, 14.0]))
    np.testing.assert_allclose(full.torque(est, np.array([0.1, 0.2]), np.zeros(2), np.zeros(2)),
                               ComputedTorque(model, 49.0, 14.0).torque(est, np.array([0.1, 0.2]), np.zeros(2), np.zeros(2)))
