"""Planar2Dof: thesis (3.28)-(3.29) against identities, finite differences and pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pytest
from models_checks import (
    coriolis_error,
    gravity_error,
    grid,
    inertia_dot_error,
    kinematics_errors,
    linearization_errors,
    min_inertia_eigenvalue,
    regressor_error,
    rel_err,
    rk4,
    rnea_derivative_errors,
    sample_states,
    skew_error,
)

from eaob_teleop.models.planar_2dof import Planar2Dof
from eaob_teleop.models.urdf import PLANAR_2DOF_URDF, UrdfModel

MODEL = Planar2Dof()
UNEQUAL = Planar2Dof(theta=[0.7, 1.3], link_lengths=(0.8, 0.5))


@pytest.fixture(params=["equal", "unequal"])
def model(request):
    return MODEL if request.param == "equal" else UNEQUAL


@pytest.fixture
def states(model):
    return sample_states(model, np.random.default_rng(3028), 40)


def test_defaults_and_printed_inertia_3_28():
    np.testing.assert_array_equal(MODEL.theta_nominal, [1.0, 2.0])
    q = np.array([0.3, -1.1])
    t1, t2 = 1.0, 2.0
    c2 = math.cos(-1.1)
    ref = [[t1 + 2 * t2 + 2 * t2 * c2, t2 + t2 * c2], [t2 + t2 * c2, t2]]
    np.testing.assert_allclose(MODEL.inertia(q, MODEL.theta_nominal), ref, rtol=1e-15)
    np.testing.assert_array_equal(MODEL.gravity(q, MODEL.theta_nominal), [0.0, 0.0])


def test_unequal_links_are_point_masses():
    """r = l1 / l2 form: M equals the point-mass arm m1, m2 at the tips of l1, l2."""
    l1, l2 = UNEQUAL.link_lengths
    m1, m2 = 0.7 / l1**2, 1.3 / l2**2
    q2 = 0.4
    ref11 = m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * math.cos(q2))
    ref12 = m2 * (l2**2 + l1 * l2 * math.cos(q2))
    M = UNEQUAL.inertia(np.array([0.0, q2]), UNEQUAL.theta_nominal)
    np.testing.assert_allclose(M, [[ref11, ref12], [ref12, m2 * l2**2]], rtol=1e-14)


def test_bad_link_lengths():
    with pytest.raises(ValueError, match="link_lengths"):
        Planar2Dof(link_lengths=(1.0, 0.0))


def test_inertia_positive_definite(model):
    """Over a 41 x 41 grid of [-pi, pi]^2 and theta +-20%: min eigenvalue > 0.05 kg m^2
    (measured 0.162 equal links, 0.074 unequal; det M = t1 t2 + r^2 t2^2 sin^2 q2 > 0 for any q)."""
    rng = np.random.default_rng(1)
    thetas = [model.theta_nominal * rng.uniform(0.8, 1.2, 2) for _ in range(5)]
    assert min_inertia_eigenvalue(model, thetas, grid(model, 41)) > 0.05


def test_identities(model, states):
    """Skew (1e-12), M_dot vs FD (1e-6), C qd vs Christoffel FD (1e-6), Y theta = rnea (1e-12),
    rnea derivatives vs FD (1e-6), gravity = dU/dq (0)."""
    for q, qd, qdd, _, th in states:
        assert skew_error(model, q, qd, th) < 1e-12
        assert inertia_dot_error(model, q, qd, th) < 1e-6
        assert coriolis_error(model, q, qd, th) < 1e-6
        assert regressor_error(model, q, qd, qdd, th) < 1e-12
        eq, eqd = rnea_derivative_errors(model, q, qd, qdd, th)
        assert eq < 1e-6 and eqd < 1e-6
        assert gravity_error(model, q, th) == 0.0


def test_printed_V_is_not_christoffel():
    """The printed V of (3.28) gives the same V qd as C qd but M_dot - 2V is not skew."""
    rng = np.random.default_rng(7)
    t2 = 2.0
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.normal(size=2)
        s2 = math.sin(q[1])
        V = np.array([[-2 * t2 * qd[1] * s2, -t2 * qd[1] * s2], [t2 * qd[0] * s2, 0.0]])
        C = MODEL.coriolis(q, qd, MODEL.theta_nominal)
        np.testing.assert_allclose(V @ qd, C @ qd, rtol=1e-13, atol=1e-15)
        S = MODEL.inertia_dot(q, qd, MODEL.theta_nominal) - 2 * V
        assert abs(S[0, 1] + S[1, 0]) == pytest.approx(2 * abs(t2 * s2 * qd[0]), rel=1e-12)


def test_linearization(model, states):
    """qdd vs numpy (1e-12), Minv M = I (1e-13), derivatives and Y vs FD (1e-6)."""
    for q, qd, _, tau, th in states:
        e = linearization_errors(model, q, qd, tau, th)
        assert e["qdd"] < 1e-12 and e["forward_dynamics"] < 1e-12
        assert e["Minv"] < 1e-13 and e["Minv_sym"] == 0.0
        assert e["dtau_dq"] < 1e-6 and e["dtau_dqd"] < 1e-6 and e["Y_fd"] < 1e-6
        assert e["Y_regressor"] < 1e-12


def test_kinematics(model):
    """fk as in the yaml; jacobian vs d(fk)/dq to 1e-9."""
    l1, l2 = model.link_lengths
    q = np.array([0.3, 0.9])
    np.testing.assert_allclose(
        model.fk(q),
        [l1 * math.cos(0.3) + l2 * math.cos(1.2), l1 * math.sin(0.3) + l2 * math.sin(1.2)],
    )
    for q in grid(model, 7):
        err, shape = kinematics_errors(model, q)
        assert shape == (2, 2) and err < 1e-9


def test_against_pinocchio_urdf():
    """The shipped URDF in pinocchio gives the same M, C qd (and C), g = 0 and fk: 1e-10."""
    urdf = UrdfModel(PLANAR_2DOF_URDF)
    rng = np.random.default_rng(2024)
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.normal(size=2) * 2
        qdd = rng.normal(size=2)
        ta, tu = MODEL.theta_nominal, urdf.theta_nominal
        assert np.max(np.abs(MODEL.inertia(q, ta) - urdf.inertia(q, tu))) < 1e-10
        assert (
            np.max(np.abs(MODEL.coriolis(q, qd, ta) @ qd - urdf.coriolis(q, qd, tu) @ qd)) < 1e-10
        )
        # for this arm pinocchio's C is the Christoffel matrix itself
        assert np.max(np.abs(MODEL.coriolis(q, qd, ta) - urdf.coriolis(q, qd, tu))) < 1e-10
        assert np.max(np.abs(urdf.gravity(q, tu))) < 1e-10
        assert np.max(np.abs(MODEL.rnea(q, qd, qdd, ta) - urdf.rnea(q, qd, qdd, tu))) < 1e-10
        assert np.max(np.abs(urdf.fk(q)[:2] - MODEL.fk(q))) < 1e-12 and urdf.fk(q)[2] == 0.0
        # theta1 = m1 l1^2 and theta2 = m2 l2^2 are the URDF's Izz of link1 and link2
        i_zz = [urdf.theta_names.index("link1.Izz"), urdf.theta_names.index("link2.Izz")]
        np.testing.assert_array_equal(tu[i_zz], ta)
        assert (
            rel_err(MODEL.forward_dynamics(q, qd, qdd, ta), urdf.forward_dynamics(q, qd, qdd, tu))
            < 1e-10
        )


def test_energy_conserved_by_rk4():
    """Unforced frictionless arm, RK4 dt = 1e-3 over 10 s: |E(t) - E(0)| / E(0) < 1e-9
    (E = kinetic only, g = 0; measured 5.5e-13)."""
    energies, _ = rk4(
        MODEL, np.array([0.2, 0.5]), np.array([1.0, -1.5]), MODEL.theta_nominal, 1e-3, 10_000
    )
    drift = np.max(np.abs(energies - energies[0])) / energies[0]
    print(f"planar_2dof RK4 energy drift {drift:.3e} of E0 {energies[0]:.3e} J")
    assert energies[0] > 0.5
    assert drift < 1e-9
