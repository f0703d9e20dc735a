"""IEAOB-N: structure of F against finite differences, one step against filterpy's EKF,
variants, run-time Q/R, validation."""

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from eaob_teleop.estimation import build_estimator
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.models import make_model


def _random_state(obs: IEAOB, rng) -> np.ndarray:
    L = obs.layout
    x = obs.x0.copy()
    x[L.q] = rng.uniform(-0.5, 0.5, obs.n)
    x[L.qd] = rng.uniform(0.2, 1.0, obs.n) * rng.choice([-1, 1], obs.n)  # away from sign(0)
    x[L.theta] *= rng.uniform(0.8, 1.2, L.theta.stop - L.theta.start)
    x[L.vv] = rng.uniform(0.01, 0.1, L.vv.stop - L.vv.start)
    x[L.vc] = rng.uniform(0.001, 0.02, L.vc.stop - L.vc.start)
    x[L.te_chain] = rng.normal(0.0, 0.5, L.te_chain.stop - L.te_chain.start)
    return x


def _f_continuous(obs: IEAOB, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """f(X, T_c) of (3.17a) evaluated independently through the model's forward dynamics."""
    L = obs.layout
    q, qd, theta, vv, vc, te = obs._parts(x)
    qdd = obs.model.forward_dynamics(q, qd, tau - vc * np.sign(qd) - vv * qd - te, theta)
    return obs.f(x, qdd)


@pytest.mark.parametrize("model_name", ["planar_2dof", "phantom_omni_3dof", "phantom_omni_2dof"])
@pytest.mark.parametrize("order,theta,friction", [(1, True, True), (2, True, True), (3, False, False),
                                                  (1, True, False)])
def test_jacobian_matches_finite_differences(model_name, order, theta, friction):
    model = make_model(model_name)
    obs = IEAOB(model, order=order, estimate_theta=theta, estimate_friction=friction)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = _random_state(obs, rng)
        tau = rng.normal(0.0, 0.05, model.n)
        lin, Fqd = obs.jacobian(x, tau)
        Phi, _ = obs.transition(Fqd, 1.0)
        F = Phi - np.eye(obs.nx)  # F = (Phi - I) / dt at dt = 1
        F_fd = np.zeros_like(F)
        for j in range(obs.nx):
            h = 1e-4 * max(abs(x[j]), 1e-3)  # relative step: theta entries are ~1e-3
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            F_fd[:, j] = (_f_continuous(obs, xp, tau) - _f_continuous(obs, xm, tau)) / (2 * h)
        scale = np.abs(F_fd).max()
        assert np.abs(F - F_fd).max() <= 1e-6 * scale
        # and the drift uses the model's forward dynamics
        np.testing.assert_allclose(obs.f(x, lin.qdd), _f_continuous(obs, x, tau), rtol=1e-12, atol=1e-12)


def test_one_step_equals_filterpy_ekf():
    """One predict/update of the IEAOB equals filterpy's EKF given the same Phi, Gamma, Q, H, R, data."""
    model = make_model("planar_2dof")
    Q = [1e-10] * 4 + [0.0025] * 2 + [1e-10] * 4 + [0.5] * 2
    P0 = [1e-4] * 4 + [1e-2] * 6 + [0.5] * 2
    obs = IEAOB(model, Q=Q, R=[1e-4, 1e-4], P0=P0, theta=[1.1, 2.2], vv=[0.071] * 2, vc=[0.014] * 2)
    rng = np.random.default_rng(7)
    dt = 1e-3
    obs.step(np.array([0.01, -0.02]), np.zeros(2), dt)  # initialize from the measurement
    for k in range(5):  # a few steps so P is no longer diagonal
        obs.step(np.array([0.01, -0.02]) + rng.normal(0, 1e-3, 2), rng.normal(0, 1, 2), dt)
    x_before, P_before = obs.x.copy(), obs.P.copy()
    y, tau = np.array([0.015, -0.018]), np.array([0.7, -0.3])

    lin, Fqd = obs.jacobian(x_before, tau)
    Phi, Gamma = (a.copy() for a in obs.transition(Fqd, dt))
    x_pred = x_before + obs.f(x_before, lin.qdd) * dt
    H = np.zeros((2, obs.nx))
    H[:, :2] = np.eye(2)

    ekf = ExtendedKalmanFilter(dim_x=obs.nx, dim_z=2)
    ekf.x = x_before.copy()
    ekf.P = P_before.copy()
    ekf.F = Phi
    ekf.Q = Gamma @ obs.Q @ Gamma.T
    ekf.R = obs.R.copy()
    ekf.predict_x = lambda u=0: setattr(ekf, "x", x_pred.copy())  # (3.27a), the nonlinear prediction
    ekf.predict()
    ekf.update(y, HJacobian=lambda x: H, Hx=lambda x: H @ x)

    obs.step(y, tau, dt)
    np.testing.assert_allclose(obs.x, ekf.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(obs.P, ekf.P, rtol=1e-10, atol=1e-10 * np.abs(ekf.P).max())


def test_layout_sizes_and_names():
    model = make_model("phantom_omni_3dof")
    assert IEAOB(model).nx == 25                            # 5.3: 25 states
    assert IEAOB(model, estimate_friction=False).nx == 19   # EAOB
    assert IEAOB(model, order=3, estimate_theta=False, estimate_friction=False).nx == 15
    obs = IEAOB(make_model("planar_2dof"), order=2)
    assert obs.layout.names() == ["q1", "q2", "qd1", "qd2", "theta1", "theta2", "vv1", "vv2",
                                  "vc1", "vc2", "Te1", "Te2", "Te1'", "Te2'"]
    assert obs.name == "ieaob2"
    assert IEAOB(model, form="ud").name == "ud_ieaob1"
    assert IEAOB(model, estimate_friction=False).name == "eaob"


def test_build_estimator_and_errors():
    model = make_model("planar_2dof")
    obs = build_estimator("ieaob", model, order=2)
    assert isinstance(obs, IEAOB) and obs.order == 2
    with pytest.raises(ValueError, match="unknown estimator kind 'kalman'"):
        build_estimator("kalman", model)
    with pytest.raises(ValueError, match=r"Q: expected 12 diagonal entries"):
        IEAOB(model, Q=[1.0] * 11)
    with pytest.raises(ValueError, match=r"R: non-finite"):
        IEAOB(model, R=[1e-4, float("nan")])
    with pytest.raises(ValueError, match=r"P0: negative variance -0.1 at index 3"):
        IEAOB(model, P0=[1e-4, 1e-4, 1e-4, -0.1] + [1e-4] * 8)
    with pytest.raises(ValueError, match=r"R: variance must be > 0"):
        IEAOB(model, R=[0.0, 1e-4])
    with pytest.raises(ValueError, match=r"order"):
        IEAOB(model, order=0)
    with pytest.raises(ValueError, match=r"form"):
        IEAOB(model, form="square-root")
    with pytest.raises(ValueError, match=r"x0: expected 12 values"):
        IEAOB(model, x0=[0.0] * 3)


def _drive(obs, steps=300, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(steps):
        y = np.array([0.2 * np.sin(k * 1e-3), 0.1]) + rng.normal(0, 1e-3, 2)
        out.append(obs.step(y, np.array([np.sin(k * 2e-3), 0.5]), 1e-3).te.copy())
    return np.array(out)


def test_set_noise_takes_effect_next_step_and_rejects_bad_values():
    model = make_model("planar_2dof")
    a, b = IEAOB(model, R=[1e-4] * 2), IEAOB(model, R=[1e-4] * 2)
    ta, tb = _drive(a, 100), _drive(b, 100)
    np.testing.assert_array_equal(ta, tb)
    Q_before = b.Q.copy()
    with pytest.raises(ValueError):
        b.set_noise(Q=[1e-10] * 10 + [-1.0, 0.5])
    np.testing.assert_array_equal(b.Q, Q_before)     # nothing changed
    Q_new = np.diag(Q_before).copy()
    Q_new[-2:] = 50.0
    b.set_noise(Q=Q_new)
    ya = a.step(np.array([0.0, 0.1]), np.zeros(2), 1e-3)
    yb = b.step(np.array([0.0, 0.1]), np.zeros(2), 1e-3)
    # the very next step uses it: P~ of T_e grew by Ts^2 (50 - 0.5) (its gain, which needs the
    # T_e-q cross-covariance that Q builds, moves T_e from the step after)
    assert yb.p_diag[-1] - ya.p_diag[-1] > 1e-5
    # and over the following steps the faster T_e random walk follows the data much closer
    ta, tb = _drive(a, 200, seed=2), _drive(b, 200, seed=2)
    assert np.max(np.abs(ta - tb)) > 1e-2


def test_reset_restores_initial_behaviour_and_set_initial_waits_for_reset():
    model = make_model("planar_2dof")
    obs = IEAOB(model)
    first = _drive(obs)
    obs.set_initial(x0=np.r_[np.zeros(4), [1.5, 2.5], np.zeros(6)])
    second = _drive(obs)                              # continues; no reset yet
    obs.reset()
    third = _drive(obs)
    assert not np.allclose(first, third)              # the new x0 is in use after reset
    obs.set_initial(x0=IEAOB(model).x0)
    obs.reset()
    np.testing.assert_array_equal(_drive(obs), first)
    assert second.shape == first.shape
