"""Generalized-momentum observer (De Luca): convergence to T_e = -r, the matched torque filter,
gravity, encoder noise, validation, Estimate shapes, reset."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline_sim as bs  # noqa: E402

from eaob_teleop.estimation import build_estimator  # noqa: E402
from eaob_teleop.estimation.momentum import MomentumObserver  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.models.planar_2dof import Planar2Dof  # noqa: E402

K0 = 50.0  # 1/s


def _make(model, vv, vc, **kw):
    return MomentumObserver(model, K0=K0, vv=vv, vc=vc, **kw)


# Measured (dt = 1 ms, 3 s, see baseline_sim): settling to 0.02 N m 99 ms (rotary) / 117 ms
# (planar); max |error| over the last 0.5 s 2.4e-4 N m (rotary), [3.6e-3, 4.7e-3] (planar).
@pytest.mark.parametrize(
    "plant,settle_bound,final_bound",
    [("rotary_1dof", 0.12, [5e-4]), ("planar_2dof", 0.14, [6e-3, 6e-3])],
)
def test_converges_to_external_torque_with_sign_of_3_9(plant, settle_bound, final_bound):
    bs.check_converges(plant, _make, 0.02, settle_bound, final_bound, min_first=0.99)


def test_residual_is_minus_te():
    model = Planar2Dof()
    obs = MomentumObserver(model, K0=K0)
    for k in range(50):
        e = obs.step(np.full(2, 1e-4 * k), np.array([0.3, -0.2]), 1e-3)
    np.testing.assert_array_equal(obs.residual, -e.te)


def test_matched_torque_filter_removes_the_velocity_lag_bias():
    """Default velocity_cutoff = K0 = 50 rad/s: without the matched filter the bias is 0.12 N m."""
    plain = bs.final_error(bs.run("planar_2dof", lambda m, vv, vc: _make(m, vv, vc, matched_torque_filter=False)))
    matched = bs.final_error(bs.run("planar_2dof", _make))
    assert plain[0] > 0.08
    assert plain[0] > 10.0 * matched[0]


def test_gravity_model_holding_still():
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    te = np.array([0.02, -0.01, 0.03])
    tau = model.gravity(q, model.theta_nominal) + te
    obs = MomentumObserver(model, K0=[40.0, 50.0, 60.0])
    for _ in range(1000):
        e = obs.step(q, tau, 1e-3)
    np.testing.assert_allclose(e.te, te, atol=1e-12)
    np.testing.assert_allclose(e.qdd, 0.0, atol=1e-12)


def test_variable_dt_keeps_the_exact_steady_state():
    """The incremental ZOH form keeps the steady state for a jittering dt (realtime mode): the
    only residue is the pseudo-differentiator's jitter on a velocity ramp, 7e-9 of 1e-3 N m."""
    model = make_model("rotary_1dof")
    rng = np.random.default_rng(2)
    obs = MomentumObserver(model, K0=50.0)
    te, M = 1e-3, model.theta_nominal[0]
    q = qd = 0.0
    for _ in range(2000):
        dt = rng.uniform(0.5e-3, 1.5e-3)
        q, qd = q + qd * dt - 0.5 * te / M * dt * dt, qd - te / M * dt  # T_c = 0, exact
        e = obs.step([q], [0.0], dt)
    assert abs(e.te[0] - te) < 2e-8


@pytest.mark.parametrize("plant", ["rotary_1dof", "planar_2dof"])
def test_encoder_noise_degrades_the_estimate(plant):
    """Noise N(0, 1e-4) on y: RMSE 25 N m (rotary), [234, 107] (planar) vs 0.05 clean."""
    clean = bs.rmse(bs.run(plant, _make))
    noisy = bs.rmse(bs.run(plant, _make, noise_std=1e-2, seed=1))
    assert np.all(np.isfinite(noisy))
    assert np.all(noisy > 100.0 * clean)


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({"K0": [50.0, 50.0, 50.0]}, "K0"),
        ({"K0": -50.0}, "K0"),
        ({"K0": [50.0, float("nan")]}, "K0"),
        ({"K0": 50.0, "velocity_cutoff": -1.0}, "velocity_cutoff"),
        ({"K0": 50.0, "vv": [0.1, 0.1, 0.1]}, "vv"),
    ],
)
def test_validation_names_the_argument(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg}: "):
        MomentumObserver(Planar2Dof(), **kwargs)


def test_defaults_and_registry():
    obs = build_estimator("momentum", Planar2Dof(), K0=[50.0, 80.0])
    assert isinstance(obs, MomentumObserver) and obs.name == "momentum"
    np.testing.assert_allclose(obs.velocity_cutoff, 80.0 * np.eye(2))  # default = max eig(K0)
    bs.check_estimate_shapes(obs, 2, 2, 0, has_innovation=False)


def test_reset_restores_initial_behaviour():
    bs.check_reset(lambda m: MomentumObserver(m, K0=K0), Planar2Dof())
