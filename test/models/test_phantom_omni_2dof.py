"""PhantomOmni2Dof: thesis (5.13)-(5.14), joints 1 and 3 of the Phantom Omni."""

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
    rk4,
    rnea_derivative_errors,
    sample_states,
    skew_error,
)

from eaob_teleop.models.phantom_omni_2dof import (
    THETA_IDENTIFIED,
    THETA_SLAVE_INITIAL,
    PhantomOmni2Dof,
)
from eaob_teleop.models.phantom_omni_3dof import PhantomOmni3Dof

MODEL = PhantomOmni2Dof()


@pytest.fixture
def states():
    return sample_states(MODEL, np.random.default_rng(513), 40)


def test_defaults_and_formula_5_13():
    assert MODEL.n == 2 and MODEL.n_theta == 8
    assert MODEL.joint_names == ["joint1", "joint3"]
    np.testing.assert_array_equal(MODEL.theta_nominal, THETA_IDENTIFIED)
    assert THETA_SLAVE_INITIAL[6] == 1.25e-1
    t = np.arange(1.0, 9.0)
    q3 = 0.7
    M = MODEL.inertia(np.array([0.2, q3]), t)
    m11 = 1 + 2 * math.cos(1.4) + 3 * math.sin(1.4) + 4 * math.sin(q3) + 5 * math.cos(q3)
    np.testing.assert_allclose(M, [[m11, 0.0], [0.0, 6.0]], rtol=1e-15)
    np.testing.assert_allclose(
        MODEL.gravity(np.array([0.2, q3]), t), [0.0, 7 * math.sin(q3) + 8 * math.cos(q3)]
    )


@pytest.mark.parametrize(
    "theta, m11_bound",
    [(THETA_IDENTIFIED, 4.5e-3), (THETA_SLAVE_INITIAL, 3.5e-3)],
    ids=["identified", "slave_initial"],
)
def test_inertia_positive_definite_over_joint_limits(theta, m11_bound):
    """q1 in [-1, 1], q3 in [-0.8, 1.2], 41 x 401 grid: M11 > m11_bound (measured 4.513e-3
    identified, 3.506e-3 slave initial, at q3 = -0.8), so the smallest eigenvalue is M22 = t6
    (2.1e-3, 1.6e-3 kg m^2) > 0."""
    lo, hi = MODEL.joint_limits()
    np.testing.assert_array_equal(lo, [-1.0, -0.8])
    np.testing.assert_array_equal(hi, [1.0, 1.2])
    theta = np.array(theta)
    qs = [
        np.array([a, b])
        for a in np.linspace(lo[0], hi[0], 41)
        for b in np.linspace(lo[1], hi[1], 401)
    ]
    assert min(MODEL.inertia(q, theta)[0, 0] for q in qs) > m11_bound
    assert min_inertia_eigenvalue(MODEL, [theta], qs) == theta[5]


def test_printed_V_5_13_is_christoffel(states):
    """(5.13b)'s V (velocities written q1, q3 in the text) equals the model's C exactly."""
    for q, qd, _, _, th in states:
        t = th
        q3 = q[1]
        w1, w3 = qd
        k = (
            -t[1] * math.sin(2 * q3)
            + t[2] * math.cos(2 * q3)
            + 0.5 * t[3] * math.cos(q3)
            - 0.5 * t[4] * math.sin(q3)
        )
        V = np.array([[k * w3, k * w1], [-k * w1, 0.0]])
        np.testing.assert_allclose(MODEL.coriolis(q, qd, th), V, rtol=1e-13, atol=1e-18)


def test_identities(states):
    """Skew (1e-12), M_dot vs FD (1e-6), C qd vs Christoffel FD (1e-6), Y theta = rnea (1e-12),
    rnea derivatives vs FD (1e-6), g = dU/dq (1e-6)."""
    for q, qd, qdd, _, th in states:
        assert skew_error(MODEL, q, qd, th) < 1e-12
        assert inertia_dot_error(MODEL, q, qd, th) < 1e-6
        assert coriolis_error(MODEL, q, qd, th) < 1e-6
        assert regressor_error(MODEL, q, qd, qdd, th) < 1e-12
        eq, eqd = rnea_derivative_errors(MODEL, q, qd, qdd, th)
        assert eq < 1e-6 and eqd < 1e-6
        assert gravity_error(MODEL, q, th) < 1e-6


def test_linearization(states):
    """qdd vs numpy (1e-12), Minv M = I (1e-13), derivatives and Y vs FD (1e-6)."""
    for q, qd, _, tau, th in states:
        e = linearization_errors(MODEL, q, qd, tau, th)
        assert e["qdd"] < 1e-12 and e["forward_dynamics"] < 1e-12
        assert e["Minv"] < 1e-13 and e["Minv_sym"] == 0.0
        assert e["dtau_dq"] < 1e-6 and e["dtau_dqd"] < 1e-6 and e["Y_fd"] < 1e-6
        assert e["Y_regressor"] < 1e-12


def test_kinematics_are_3dof_at_q2_zero():
    """fk = PhantomOmni3Dof.fk at q2 = 0 (exactly); jacobian = its columns 1 and 3 and d(fk)/dq."""
    full = PhantomOmni3Dof()
    for q in grid(MODEL, 7):
        q3d = np.array([q[0], 0.0, q[1]])
        np.testing.assert_allclose(MODEL.fk(q), full.fk(q3d), rtol=0, atol=1e-16)
        np.testing.assert_allclose(
            MODEL.jacobian(q), full.jacobian(q3d)[:, [0, 2]], rtol=0, atol=1e-16
        )
        err, shape = kinematics_errors(MODEL, q)
        assert shape == (3, 2) and err < 1e-9


def test_energy_conserved_by_rk4():
    """Unforced frictionless, gravity on: RK4 dt = 1e-3 over 10 s, |E - E0| / E_scale < 1e-9
    (E_scale = max E - min U along the path; measured 4.7e-11). q3 stays in the joint range."""
    th = MODEL.theta_nominal
    energies, qs = rk4(MODEL, np.array([0.0, 0.3]), np.array([0.8, 0.5]), th, 1e-3, 10_000)
    lo, hi = MODEL.joint_limits()
    assert np.all(qs[:, 1] >= lo[1]) and np.all(qs[:, 1] <= hi[1])
    potentials = np.array([MODEL.potential(q, th) for q in qs])
    scale = energies.max() - potentials.min()
    drift = np.max(np.abs(energies - energies[0])) / scale
    print(f"phantom_omni_2dof RK4 energy drift {drift:.3e} of scale {scale:.3e} J")
    assert scale > 1e-3
    assert drift < 1e-9
