"""RTOB (3.37): convergence to T_e with the sign of (3.9), the matched torque filter, encoder
noise, validation, Estimate shapes, reset."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline_sim as bs  # noqa: E402

from eaob_teleop.estimation import build_estimator  # noqa: E402
from eaob_teleop.estimation.rtob import RTOB  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.models.planar_2dof import Planar2Dof  # noqa: E402
from eaob_teleop.models.rotary_1dof import Rotary1Dof  # noqa: E402

CUTOFF = 500.0  # rad/s, thesis 3.7.2.3 / thesis_scenarios.yaml thesis_3_7_sim1


def _make(model, vv, vc, **kw):
    return RTOB(model, cutoff=CUTOFF, vv=vv, vc=vc, **kw)


# Measured (dt = 1 ms, 3 s, see baseline_sim): settling to 0.05 N m 8 ms (rotary) / 9 ms
# (planar), to 0.02 N m 10 / 11 ms; max |error| over the last 0.5 s 2.5e-4 N m (rotary),
# [2.3e-3, 1.7e-3] (planar: Coulomb friction at the velocity zero crossings, M(q) lag).
@pytest.mark.parametrize(
    "plant,settle_bound,final_bound",
    [("rotary_1dof", 0.015, [5e-4]), ("planar_2dof", 0.015, [4e-3, 3e-3])],
)
def test_converges_to_external_torque_with_sign_of_3_9(plant, settle_bound, final_bound):
    bs.check_converges(plant, _make, 0.02, settle_bound, final_bound, min_first=0.99)


def test_matched_torque_filter_removes_the_velocity_lag_bias():
    """Without it the bias is about dT_c/dt / velocity_cutoff: 1.2e-2 N m vs 2.3e-3 measured."""
    plain = bs.final_error(bs.run("planar_2dof", lambda m, vv, vc: _make(m, vv, vc, matched_torque_filter=False)))
    matched = bs.final_error(bs.run("planar_2dof", _make))
    assert plain[0] > 3.0 * matched[0]
    assert plain[0] > 8e-3


@pytest.mark.parametrize("plant", ["rotary_1dof", "planar_2dof"])
def test_encoder_noise_degrades_the_estimate(plant):
    """Noise N(0, 1e-4) on y: RMSE 2.1e3 N m (rotary), [1.9e4, 8.8e3] (planar) vs 0.018 clean:
    the pseudo-acceleration amplifies the encoder noise by ~ g_v / dt."""
    clean = bs.rmse(bs.run(plant, _make))
    noisy = bs.rmse(bs.run(plant, _make, noise_std=1e-2, seed=1))
    assert np.all(np.isfinite(noisy))
    assert np.all(noisy > 1e3 * clean)


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({"cutoff": [500.0, 500.0, 500.0]}, "cutoff"),
        ({"cutoff": -500.0}, "cutoff"),
        ({"cutoff": float("nan")}, "cutoff"),
        ({"cutoff": 500.0, "velocity_cutoff": [100.0]}, "velocity_cutoff"),
        ({"cutoff": 500.0, "velocity_cutoff": 0.0}, "velocity_cutoff"),
        ({"cutoff": 500.0, "vc": [0.0, float("nan")]}, "vc"),
    ],
)
def test_validation_names_the_argument(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg}: "):
        RTOB(Planar2Dof(), **kwargs)


def test_defaults_and_registry():
    obs = build_estimator("rtob", Planar2Dof(), cutoff=[500.0, 400.0])
    assert isinstance(obs, RTOB) and obs.name == "rtob"
    np.testing.assert_array_equal(obs.velocity_cutoff, np.diag([500.0, 400.0]))  # default = cutoff
    bs.check_estimate_shapes(obs, 2, 2, 0, has_innovation=False)


def test_first_order_response_to_a_step_load():
    """T_c = 0 and a constant load on the exact 1-DOF plant (M = 1, no friction): the estimate is
    g_r/(s+g_r) g_v/(s+g_v) T_e, exact in steady state, 63 % after 7 ms (5 + 1 ms time constants
    plus the half sample of the backward difference)."""
    m = Rotary1Dof(theta=[1.0])
    obs = RTOB(m, cutoff=200.0, velocity_cutoff=1000.0)
    dt, te = 1e-3, 0.5
    q, qd, tau = 0.0, 0.0, np.zeros(1)
    hist = []
    for k in range(300):
        hist.append(obs.step([q], tau, dt).te[0])
        # exact motion under the constant load (M = 1, no friction): qdd = -te
        q, qd = q + qd * dt - 0.5 * te * dt * dt, qd - te * dt
    hist = np.array(hist)
    assert abs(hist[-1] - te) < 1e-9  # exact for a constant load after the transient
    k63 = int(np.argmax(hist > 0.632 * te))
    assert 5 <= k63 <= 8


def test_gravity_model_holding_still():
    """A model with gravity held still against a constant load: T_c = g(q) + T_e gives T_e
    (the g-hat term of T_int)."""
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    te = np.array([0.02, -0.01, 0.03])
    tau = model.gravity(q, model.theta_nominal) + te
    obs = RTOB(model, cutoff=100.0)
    for _ in range(3000):
        e = obs.step(q, tau, 1e-3)
    np.testing.assert_allclose(e.te, te, atol=1e-9)


def test_reset_restores_initial_behaviour():
    bs.check_reset(lambda m: RTOB(m, cutoff=CUTOFF), Planar2Dof())
