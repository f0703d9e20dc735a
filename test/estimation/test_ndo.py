"""NDO (3.38) in Chen's auxiliary-variable form: convergence to T_e with the sign of (3.9), the
continuous-time identity with the momentum observer, encoder noise, validation, shapes, reset."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline_sim as bs  # noqa: E402

from eaob_teleop.estimation import build_estimator  # noqa: E402
from eaob_teleop.estimation.momentum import MomentumObserver  # noqa: E402
from eaob_teleop.estimation.ndo import NDO  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.models.planar_2dof import Planar2Dof  # noqa: E402

L_GAIN = 500.0  # thesis 3.7.2.4 / thesis_scenarios.yaml thesis_3_7_sim1


def _make(model, vv, vc, **kw):
    return NDO(model, L=L_GAIN, vv=vv, vc=vc, **kw)


# Measured (dt = 1 ms, 3 s, see baseline_sim): settling to 0.02 N m 10 ms (rotary) / 11 ms
# (planar); max |error| over the last 0.5 s 2.4e-4 N m (rotary), [2.5e-3, 1.6e-3] (planar).
@pytest.mark.parametrize(
    "plant,settle_bound,final_bound",
    [("rotary_1dof", 0.015, [5e-4]), ("planar_2dof", 0.015, [4e-3, 3e-3])],
)
def test_converges_to_external_torque_with_sign_of_3_9(plant, settle_bound, final_bound):
    bs.check_converges(plant, _make, 0.02, settle_bound, final_bound, min_first=0.99)


def test_equals_the_momentum_observer_up_to_discretization():
    """With constant L = K0 the NDO and the momentum observer are the same continuous filter; on
    the same data (the planar closed loop) Tustin vs ZOH differ only in the transients: measured
    max difference 5.9e-4 N m (0.5 N m steps), 4.7e-6 N m away from them."""
    model = Planar2Dof()
    out = bs.run("planar_2dof", lambda m, vv, vc: NDO(m, L=100.0, vv=vv, vc=vc))
    ndo = NDO(model, L=100.0, vv=0.065, vc=0.013)
    mom = MomentumObserver(model, K0=100.0, vv=0.065, vc=0.013)
    diff = np.abs(
        [ndo.step(y, u, 1e-3).te - mom.step(y, u, 1e-3).te for y, u in zip(out["y"], out["tau_applied"])]
    )
    t = out["t"]
    assert diff.max() < 1e-3
    assert diff[(t > 0.2) & ((t < 1.0) | (t > 1.2))].max() < 1e-5
    assert diff.max() > 0.0  # two different discretizations, not one code path


@pytest.mark.parametrize("plant", ["rotary_1dof", "planar_2dof"])
def test_encoder_noise_degrades_the_estimate(plant):
    """Noise N(0, 1e-4) on y: RMSE 2.1e3 N m (rotary), [2.0e4, 9.0e3] (planar) vs 0.018 clean."""
    clean = bs.rmse(bs.run(plant, _make))
    noisy = bs.rmse(bs.run(plant, _make, noise_std=1e-2, seed=1))
    assert np.all(np.isfinite(noisy))
    assert np.all(noisy > 1e3 * clean)


def test_gravity_model_holding_still():
    """A model with gravity, held still against a constant load: T_c = g(q) + T_e gives T_e."""
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    te = np.array([0.02, -0.01, 0.03])
    tau = model.gravity(q, model.theta_nominal) + te
    obs = NDO(model, L=50.0)
    for _ in range(1000):
        e = obs.step(q, tau, 1e-3)
    np.testing.assert_allclose(e.te, te, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({"L": [500.0]}, "L"),
        ({"L": [500.0, -1.0]}, "L"),
        ({"L": [[500.0, 600.0], [600.0, 500.0]]}, "L"),  # indefinite
        ({"L": float("inf")}, "L"),
        ({"L": 500.0, "velocity_cutoff": "fast"}, "velocity_cutoff"),
        ({"L": 500.0, "theta": [1.0, np.nan]}, "theta"),
    ],
)
def test_validation_names_the_argument(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg}: "):
        NDO(Planar2Dof(), **kwargs)


def test_defaults_and_registry():
    obs = build_estimator("ndo", Planar2Dof(), L=[[300.0, 50.0], [50.0, 200.0]])
    assert isinstance(obs, NDO) and obs.name == "ndo"
    lmax = np.linalg.eigvalsh(obs.L).max()
    np.testing.assert_allclose(obs.velocity_cutoff, lmax * np.eye(2))  # default = max eig(L)
    bs.check_estimate_shapes(obs, 2, 2, 0, has_innovation=False)


def test_reset_restores_initial_behaviour():
    bs.check_reset(lambda m: NDO(m, L=L_GAIN), Planar2Dof())
