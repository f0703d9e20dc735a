"""Nicosia observer (3.35)-(3.36): convergence to T_e with the sign of (3.9), the printed sign of
(3.36), degradation with encoder noise, validation, Estimate shapes, reset."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import baseline_sim as bs  # noqa: E402

from eaob_teleop.estimation import build_estimator  # noqa: E402
from eaob_teleop.estimation.nicosia import NicosiaObserver  # noqa: E402
from eaob_teleop.models import make_model  # noqa: E402
from eaob_teleop.models.planar_2dof import Planar2Dof  # noqa: E402
from eaob_teleop.models.rotary_1dof import Rotary1Dof  # noqa: E402

GAINS = {"K1": 20.0, "K2": 500.0}  # thesis 3.7.2.2 / thesis_scenarios.yaml thesis_3_7_sim1


def _make(model, vv, vc):
    return NicosiaObserver(model, vv=vv, vc=vc, **GAINS)


# Measured (dt = 1 ms, 3 s, T_e = te0 then + te_step at 1 s, see baseline_sim):
#   rotary_1dof: settling to 0.05 N m 0.211 s, to 0.02 N m 0.696 s; max |error| over the last
#                0.5 s 3.2e-3 N m (the known Nicosia bias: velocity error K1 e = K1 T_e / K2 times
#                the viscous coefficient, 20 * 1 / 500 * 0.08 = 3.2e-3).
#   planar_2dof: settling to 0.05 N m 1.133 s (slow mode of s^2 + K1 s + eig(M^-1 K2): the heavy
#                direction has eig 46 -> pole at -2.65 rad/s); last 0.5 s error [3.1e-2, 7.7e-3].
@pytest.mark.parametrize(
    "plant,settle_bound,final_bound",
    [("rotary_1dof", 0.25, [4e-3]), ("planar_2dof", 1.3, [4e-2, 1e-2])],
)
def test_converges_to_external_torque_with_sign_of_3_9(plant, settle_bound, final_bound):
    bs.check_converges(plant, _make, 0.05, settle_bound, final_bound, min_first=0.9)


def test_printed_3_36_has_the_opposite_sign():
    """K2 (X1 - X1_hat) -> -T_e: the module reports -K2 e (e = innovation)."""
    out = bs.run("rotary_1dof", _make, duration=1.5)
    e = out["estimates"][-1]
    np.testing.assert_allclose(e.te, -GAINS["K2"] * e.innovation, rtol=1e-12)
    assert GAINS["K2"] * e.innovation[0] < -0.9  # the printed (3.36) would give about -1.0


@pytest.mark.parametrize("plant", ["rotary_1dof", "planar_2dof"])
def test_encoder_noise_degrades_the_estimate(plant):
    """Noise N(0, 1e-4) on y: RMSE 5.1 N m (rotary), [5.06, 5.14] (planar) vs 0.07 / 0.2 clean."""
    clean = bs.rmse(bs.run(plant, _make))
    noisy = bs.rmse(bs.run(plant, _make, noise_std=1e-2, seed=1))
    assert np.all(np.isfinite(noisy))
    assert np.all(noisy > 10.0 * clean)
    assert np.all(noisy > 2.0)


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({"K1": [20.0, 20.0, 20.0], "K2": 500.0}, "K1"),
        ({"K1": 20.0, "K2": -500.0}, "K2"),
        ({"K1": float("nan"), "K2": 500.0}, "K1"),
        ({"K1": 20.0, "K2": [[500.0, 1.0], [2.0, 500.0]]}, "K2"),  # not symmetric
        ({"K1": 20.0, "K2": [500.0, 0.0]}, "K2"),
        ({"K1": 20.0, "K2": 500.0, "theta": [1.0]}, "theta"),
        ({"K1": 20.0, "K2": 500.0, "vv": [0.1, np.inf]}, "vv"),
    ],
)
def test_validation_names_the_argument(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg}: "):
        NicosiaObserver(Planar2Dof(), **kwargs)


def test_gain_forms_scalar_list_matrix_agree():
    m = Planar2Dof()
    a = NicosiaObserver(m, K1=20.0, K2=500.0)
    b = NicosiaObserver(m, K1=[20.0, 20.0], K2=[500.0, 500.0])
    c = NicosiaObserver(m, K1=20.0 * np.eye(2), K2=[[500.0, 0.0], [0.0, 500.0]])
    for obs in (a, b, c):
        np.testing.assert_array_equal(obs.K1, 20.0 * np.eye(2))
        np.testing.assert_array_equal(obs.K2, 500.0 * np.eye(2))


def test_estimate_fields_and_registry():
    m = Planar2Dof()
    obs = build_estimator("nicosia", m, **GAINS)
    assert isinstance(obs, NicosiaObserver) and obs.name == "nicosia"
    bs.check_estimate_shapes(obs, 2, 2, 0, has_innovation=True)
    e = obs.step(np.array([0.01, 0.02]), np.zeros(2), 1e-3)
    np.testing.assert_array_equal(e.theta, m.theta_nominal)
    np.testing.assert_array_equal(e.vv, 0.0)
    # assumed values are reported, and tf is (3.18) at the estimated velocity
    obs = NicosiaObserver(m, vv=[0.065, 0.05], vc=[0.013, 0.01], theta=[1.1, 2.2], **GAINS)
    obs.step(np.zeros(2), np.zeros(2), 1e-3)
    e = obs.step(np.array([1e-3, -1e-3]), np.array([1.0, -1.0]), 1e-3)
    np.testing.assert_array_equal(e.theta, [1.1, 2.2])
    np.testing.assert_allclose(e.tf, [0.013, 0.01] * np.sign(e.qd) + [0.065, 0.05] * e.qd)


def test_non_finite_input_is_unhealthy_not_an_exception():
    obs = NicosiaObserver(Rotary1Dof(), **GAINS)
    obs.step([0.0], [0.0], 1e-3)
    assert not obs.step([np.nan], [0.0], 1e-3).healthy
    with pytest.raises(ValueError, match="dt"):
        obs.step([0.0], [0.0], 0.0)


def test_gravity_model_holding_still():
    """A model with gravity held still against a constant load: T_c = g(q) + T_e gives T_e
    (the g-hat term added to (3.35b)). Up to the Nicosia bias: g is evaluated at X1_hat, which
    sits e = -T_e / K2 (6e-4 rad here) from y, so T_e_hat is off by dg/dq e: 5.5e-5 N m measured."""
    model = make_model("phantom_omni_3dof")
    q = np.array([0.1, 0.3, -0.2])
    te = np.array([0.02, -0.01, 0.03])
    tau = model.gravity(q, model.theta_nominal) + te
    obs = NicosiaObserver(model, K1=10.0, K2=50.0)  # thesis 3.8.2 gains
    for _ in range(3000):
        e = obs.step(q, tau, 1e-3)
    np.testing.assert_allclose(e.te, te, atol=1e-4)
    assert np.abs(e.te - te).max() > 1e-6  # the bias is real (X1_hat != y)


def test_reset_restores_initial_behaviour():
    bs.check_reset(lambda m: NicosiaObserver(m, **GAINS), Planar2Dof())
