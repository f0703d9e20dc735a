"""Rotary1Dof: thesis (3.45) / (4.20), M qdd + T_f = T_c - T_e."""

from __future__ import annotations

import numpy as np
import pytest
from models_checks import (
    coriolis_error,
    gravity_error,
    inertia_dot_error,
    linearization_errors,
    regressor_error,
    rnea_derivative_errors,
    sample_states,
    skew_error,
)

from eaob_teleop.models.rotary_1dof import PHANTOM_JOINT1, SIM_4_4_3, Rotary1Dof

MODEL = Rotary1Dof()


def test_defaults():
    assert MODEL.n == 1 and MODEL.n_theta == 1 and MODEL.theta_names == ["M"]
    np.testing.assert_array_equal(MODEL.theta_nominal, [5.0e-3])
    np.testing.assert_array_equal(Rotary1Dof(theta=SIM_4_4_3["theta"]).theta_nominal, [1.0])
    assert PHANTOM_JOINT1["vv"] == (-1.5e-3,) and PHANTOM_JOINT1["vc"] == (1.0e-3,)
    with pytest.raises(ValueError, match="1 entries"):
        Rotary1Dof(theta=[1.0, 2.0])


def test_dynamics_3_45():
    """M qdd = tau exactly; C = 0, g = 0, U = 0; linearization fields exact."""
    q, qd, tau, th = np.array([0.4]), np.array([-2.0]), np.array([0.03]), np.array([5.0e-3])
    np.testing.assert_array_equal(MODEL.forward_dynamics(q, qd, tau, th), [6.0])
    lin = MODEL.linearization(q, qd, tau, th)
    np.testing.assert_array_equal(lin.qdd, [6.0])
    np.testing.assert_array_equal(lin.Minv, [[200.0]])
    np.testing.assert_array_equal(lin.dtau_dq, [[0.0]])
    np.testing.assert_array_equal(lin.dtau_dqd, [[0.0]])
    np.testing.assert_array_equal(lin.Y, [[6.0]])
    assert MODEL.potential(q, th) == 0.0
    assert MODEL.energy(q, qd, th) == pytest.approx(0.5 * 5.0e-3 * 4.0, rel=1e-15)
    np.testing.assert_array_equal(MODEL.fk(q), q)
    np.testing.assert_array_equal(MODEL.jacobian(q), [[1.0]])


def test_identities():
    """The shared identity battery on 30 random states; errors are exactly 0 or < 1e-12."""
    for q, qd, qdd, tau, th in sample_states(MODEL, np.random.default_rng(345), 30):
        assert MODEL.inertia(q, th)[0, 0] > 0
        assert skew_error(MODEL, q, qd, th) == 0.0
        assert inertia_dot_error(MODEL, q, qd, th) == 0.0
        assert coriolis_error(MODEL, q, qd, th) == 0.0
        assert regressor_error(MODEL, q, qd, qdd, th) < 1e-15
        assert rnea_derivative_errors(MODEL, q, qd, qdd, th) == (0.0, 0.0)
        assert gravity_error(MODEL, q, th) == 0.0
        e = linearization_errors(MODEL, q, qd, tau, th)
        assert e["qdd"] < 1e-15 and e["Minv"] < 1e-15
        assert e["dtau_dq"] == 0.0 and e["dtau_dqd"] == 0.0 and e["Y_fd"] < 1e-6
