"""Seed-001 KFSO (8.1)-(8.8) + DOB: convergence to T_e with the sign of (3.9), the DOB on the
per-joint inertia mismatch, a one-step check against an independent Kalman filter, encoder
noise (and R tuned to it), validation, Estimate shapes, reset."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline_sim as bs  # noqa: E402

from eaob_teleop.estimation import build_estimator  # noqa: E402
from eaob_teleop.estimation.kfso import KFSO  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.models.planar_2dof import Planar2Dof  # noqa: E402
from eaob_teleop.models.rotary_1dof import Rotary1Dof  # noqa: E402

#: per-step process noise (q, qd, tau_ext), encoder variance, initial covariance
ROTARY = {"Q": [1e-12, 1e-10, 1e-3], "R": 1e-8, "P0": [1e-4, 1e-4, 1.0]}
#: the planar arm's lumped torque carries the coupling (M - diag M) qdd: more process noise, DOB
PLANAR = {"Q": [1e-12, 1e-10, 1.0], "R": 1e-8, "P0": [1e-4, 1e-4, 1.0], "dob_cutoff": 100.0}
CFG = {"rotary_1dof": ROTARY, "planar_2dof": PLANAR}


def _maker(plant, **over):
    return lambda model, vv, vc: KFSO(model, vv=vv, vc=vc, **{**CFG[plant], **over})


# Measured (dt = 1 ms, 3 s, see baseline_sim): settling to 0.05 N m 49 ms (rotary) / 629 ms
# (planar: the tail is the Coulomb-friction transient at the velocity zero crossing at 1.61 s,
# 0.08 N m peak; to 0.1 N m it settles in 345 ms); max |error| over the last 0.5 s 1.2e-5 N m
# (rotary), [1.1e-2, 2.6e-3] (planar).
@pytest.mark.parametrize(
    "plant,tol,settle_bound,final_bound",
    [("rotary_1dof", 0.05, 0.06, [3e-5]), ("planar_2dof", 0.1, 0.4, [1.5e-2, 4e-3])],
)
def test_converges_to_external_torque_with_sign_of_3_9(plant, tol, settle_bound, final_bound):
    out = bs.run(plant, _maker(plant))
    assert bs.settling_time(out, tol) < settle_bound
    np.testing.assert_array_less(bs.final_error(out), final_bound)
    last = out["te_hat"][-500:].mean(axis=0)
    np.testing.assert_allclose(last, out["te_true"][-1], atol=final_bound[0])
    assert last[0] > 0.98


def test_dob_removes_the_coupling_torque_of_the_per_joint_model():
    """Without the DOB the lumped torque holds (M - diag M) qdd: final error [0.80, 1.22] N m."""
    off = bs.final_error(bs.run("planar_2dof", _maker("planar_2dof", dob_cutoff=None)))
    on = bs.final_error(bs.run("planar_2dof", _maker("planar_2dof")))
    assert np.all(off > 0.5)
    assert np.all(on < 0.05 * off)


def test_one_step_matches_an_independent_kalman_filter():
    """Prediction/update of one joint against the textbook KF written out here (3x3)."""
    model = Rotary1Dof(theta=[2.0])
    Q, R, P0 = [1e-6, 1e-4, 1e-2], 1e-5, [1e-3, 1e-2, 1.0]
    obs = KFSO(model, Q=Q, R=R, P0=P0, vv=0.1, vc=0.02)
    dt, J = 1e-3, 2.0
    obs.step([0.1], [0.0], dt)  # initialize: x = [0.1, 0, 0]
    x = np.array([0.1, 0.0, 0.0])
    P = np.diag(P0)
    for y, tau in [(0.1002, 0.5), (0.1005, 0.4), (0.1011, -0.2)]:
        e = obs.step([y], [tau], dt)
        u = tau - 0.02 * np.sign(x[1]) - 0.1 * x[1]
        A = np.array([[1, dt, -dt**2 / (2 * J)], [0, 1, -dt / J], [0, 0, 1]])
        B = np.array([dt**2 / (2 * J), dt / J, 0.0])
        xp = A @ x + B * u
        Pp = A @ P @ A.T + np.diag(Q)
        H = np.array([[1.0, 0.0, 0.0]])
        S = float((H @ Pp @ H.T)[0, 0]) + R
        K = (Pp @ H.T / S).ravel()
        x = xp + K * (y - xp[0])
        P = (np.eye(3) - np.outer(K, H)) @ Pp  # simple form: equals Joseph for the optimal K
        np.testing.assert_allclose([e.q[0], e.qd[0], e.te[0]], x, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(e.p_diag, np.diag(P), rtol=1e-8)
        np.testing.assert_allclose(e.innovation, [y - xp[0]], rtol=1e-12)
        assert e.nis == pytest.approx((y - xp[0]) ** 2 / S, rel=1e-10)


def test_gravity_model_holding_still():
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    te = np.array([0.02, -0.01, 0.03])
    tau = model.gravity(q, model.theta_nominal) + te
    obs = KFSO(model, Q=[1e-12, 1e-10, 1e-8], R=1e-6, P0=[1e-8, 1e-4, 1e-2], dob_cutoff=50.0)
    for _ in range(3000):
        e = obs.step(q, tau, 1e-3)
    np.testing.assert_allclose(e.te, te, atol=1e-6)


@pytest.mark.parametrize("plant", ["rotary_1dof", "planar_2dof"])
def test_encoder_noise_degrades_the_estimate(plant):
    """Noise N(0, 1e-4) on y with the clean-data tuning: RMSE 7.0 N m (rotary), [350, 195]
    (planar) vs 0.05 / [0.17, 0.05] clean; with R = 1e-4 (the true noise variance) the filter
    recovers part of it: 0.19 N m (rotary), [20, 8.6] (planar)."""
    clean = bs.rmse(bs.run(plant, _maker(plant)))
    noisy = bs.rmse(bs.run(plant, _maker(plant), noise_std=1e-2, seed=1))
    tuned = bs.rmse(bs.run(plant, _maker(plant, R=1e-4), noise_std=1e-2, seed=1))
    assert np.all(np.isfinite(noisy))
    assert np.all(noisy > 20.0 * clean)
    assert np.all(tuned < 0.2 * noisy)
    assert np.all(tuned > clean)


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({**ROTARY, "Q": [1e-12, 1e-10]}, "Q"),
        ({**ROTARY, "Q": [1e-12, -1e-10, 1e-3]}, "Q"),
        ({**ROTARY, "R": 0.0}, "R"),
        ({**ROTARY, "R": [1e-8, 1e-8, 1e-8]}, "R"),
        ({**ROTARY, "P0": [1e-4, np.nan, 1.0]}, "P0"),
        ({**ROTARY, "P0": [[1e-4, 1e-4, 1.0]] * 3}, "P0"),
        ({**ROTARY, "dob_cutoff": -1.0}, "dob_cutoff"),
    ],
)
def test_validation_names_the_argument(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg}: "):
        KFSO(Planar2Dof(), **kwargs)


def test_per_joint_lists_and_registry():
    obs = build_estimator(
        "kfso", Planar2Dof(), Q=[[1e-12, 1e-10, 1e-3], [1e-12, 1e-10, 2e-3]], R=[1e-8, 2e-8],
        P0=[1e-4, 1e-4, 1.0],
    )
    assert isinstance(obs, KFSO) and obs.name == "kfso"
    np.testing.assert_array_equal(obs.Q[:, 2], [1e-3, 2e-3])
    np.testing.assert_array_equal(obs.R, [1e-8, 2e-8])
    bs.check_estimate_shapes(obs, 2, 2, 6, has_innovation=True)
    e = obs.step(np.zeros(2), np.zeros(2), 1e-3)
    assert e.p_diag.shape == (6,) and np.all(e.p_diag > 0.0)


def test_reset_restores_initial_behaviour():
    bs.check_reset(lambda m: KFSO(m, **PLANAR), Planar2Dof())
