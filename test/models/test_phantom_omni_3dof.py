"""PhantomOmni3Dof: thesis (3.40)-(3.44) against independent computations and identities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from models_checks import (
    christoffel_cqd,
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

from eaob_teleop.models.phantom_omni_3dof import (
    FRICTION_CONVERGED,
    FRICTION_TABLE_5_1,
    L1,
    L2,
    L3,
    L4,
    THETA_CONVERGED,
    THETA_TABLE_5_1,
    PhantomOmni3Dof,
)

MODEL = PhantomOmni3Dof()


@pytest.fixture
def states():
    return sample_states(MODEL, np.random.default_rng(3040), 40)


def test_constants_from_thesis_tables():
    assert MODEL.n == 3 and MODEL.n_theta == 10
    np.testing.assert_array_equal(MODEL.theta_nominal, THETA_CONVERGED)
    assert THETA_TABLE_5_1[7] == pytest.approx(131.566e-3)
    assert THETA_CONVERGED[9] == pytest.approx(117.294e-3)
    assert FRICTION_TABLE_5_1["vc"] == (2.4e-3, 1.5e-3, -6.5e-3)
    assert FRICTION_CONVERGED["vv"] == (-1.55e-3, -1.7e-3, -0.7e-3)
    assert (L1, L2, L3, L4) == (0.13335, 0.13335, 0.02335, 0.16835)


def test_inertia_formula_3_40():
    q = np.array([0.3, 0.2, -0.4])
    t = np.arange(1.0, 11.0)
    M = MODEL.inertia(q, t)
    m11 = 1 + 2 * math.cos(0.4) + 3 * math.cos(-0.8) + 4 * math.cos(0.2) * math.sin(-0.4)
    m23 = -0.5 * 4 * math.sin(0.2 + 0.4)
    ref = [[m11, 5 * math.sin(0.2), 0], [5 * math.sin(0.2), 6, m23], [0, m23, 7]]
    np.testing.assert_allclose(M, ref, rtol=1e-15, atol=1e-15)
    g = MODEL.gravity(q, t)
    np.testing.assert_allclose(
        g, [0, 8 * math.cos(0.2) + 10 * (0.2 - math.pi / 2), 9 * math.sin(-0.4)]
    )


@pytest.mark.parametrize(
    "theta", [THETA_CONVERGED, THETA_TABLE_5_1], ids=["converged", "table_5_1"]
)
def test_inertia_positive_definite_over_joint_limits(theta):
    """Smallest eigenvalue of M over a 41 x 41 (q2, q3) grid of the box (M is q1-free) > 6e-5.

    Measured: 9.17e-5 (converged), 7.37e-5 (Table 5.1) kg m^2, at the box corners |q2 - q3| = 1.
    """
    lo, hi = MODEL.joint_limits()
    np.testing.assert_array_equal(lo, [-1.0, -0.5, -0.5])
    np.testing.assert_array_equal(hi, [1.0, 0.5, 0.5])
    qs = [
        np.array([0.0, a, b])
        for a in np.linspace(lo[1], hi[1], 41)
        for b in np.linspace(lo[2], hi[2], 41)
    ]
    worst = min_inertia_eigenvalue(MODEL, [np.array(theta)], qs)
    assert worst > 6e-5


def test_inertia_indefinite_outside_the_stated_band():
    """Documented limitation: at q2 = 0.82, q3 = -0.8 (|q2 - q3| = 1.62) M of (3.40) has the
    eigenvalue -1.04e-4 kg m^2."""
    M = MODEL.inertia(np.array([0.0, 0.82, -0.8]), MODEL.theta_nominal)
    assert np.linalg.eigvalsh(M)[0] < -1.0e-4


def test_inertia_positive_definite_random_theta():
    """theta_i scaled by U(0.95, 1.05), 2000 random q in the box: min eigenvalue > 2e-5
    (measured 3.6e-5 over 20 000 samples; with +-10% it can turn negative, see the docstring)."""
    states = sample_states(MODEL, np.random.default_rng(95), 2000, theta_spread=0.05)
    worst = min(np.linalg.eigvalsh(MODEL.inertia(q, th))[0] for q, _, _, _, th in states)
    assert worst > 2e-5


def test_skew_symmetry_and_inertia_dot(states):
    """M_dot - 2C skew to 1e-12 (relative to |M|); M_dot vs central difference along qd to 1e-6."""
    for q, qd, _, _, th in states:
        assert skew_error(MODEL, q, qd, th) < 1e-12
        assert inertia_dot_error(MODEL, q, qd, th) < 1e-6


def test_coriolis_is_christoffel(states):
    """C qd against Christoffel symbols of finite-difference dM/dq: 1e-6 relative."""
    for q, qd, _, _, th in states:
        assert coriolis_error(MODEL, q, qd, th) < 1e-6


def test_regressor_times_theta_is_rnea(states):
    """Y(q, qd, qdd) theta == M qdd + C qd + g to 1e-12 relative; also == model.rnea."""
    for q, qd, qdd, _, th in states:
        assert regressor_error(MODEL, q, qd, qdd, th) < 1e-12
        ref = MODEL.inertia(q, th) @ qdd + MODEL.coriolis(q, qd, th) @ qd + MODEL.gravity(q, th)
        assert rel_err(MODEL.rnea(q, qd, qdd, th), ref) < 1e-12


def test_rnea_derivatives(states):
    """Analytic d tau/dq, d tau/dqd against central differences: 1e-6 relative."""
    for q, qd, qdd, _, th in states:
        eq, eqd = rnea_derivative_errors(MODEL, q, qd, qdd, th)
        assert eq < 1e-6 and eqd < 1e-6


def test_linearization_fields(states):
    """qdd and forward_dynamics vs numpy solve (1e-12), Minv M = I (1e-12), derivatives and Y
    vs central differences (1e-6), Y vs regressor at numpy's qdd (1e-12)."""
    for q, qd, _, tau, th in states:
        e = linearization_errors(MODEL, q, qd, tau, th)
        assert e["qdd"] < 1e-12 and e["forward_dynamics"] < 1e-12
        assert e["Minv"] < 1e-12 and e["Minv_sym"] == 0.0
        assert e["dtau_dq"] < 1e-6 and e["dtau_dqd"] < 1e-6 and e["Y_fd"] < 1e-6
        assert e["Y_regressor"] < 1e-12


def test_linearization_accepts_lists():
    lin = MODEL.linearization(
        [0.1, 0.2, 0.3], [0.0, 1.0, 0.0], [0.01, 0.0, 0.0], list(THETA_CONVERGED)
    )
    ref = MODEL.linearization(np.array([0.1, 0.2, 0.3]), np.array([0.0, 1.0, 0.0]),
                              np.array([0.01, 0.0, 0.0]), np.array(THETA_CONVERGED))  # fmt: skip
    np.testing.assert_array_equal(lin.Y, ref.Y)
    np.testing.assert_array_equal(lin.qdd, ref.qdd)


def test_gravity_is_potential_gradient(states):
    """g = dU/dq by central differences: 1e-6 relative."""
    for q, _, _, _, th in states:
        assert gravity_error(MODEL, q, th) < 1e-6


def test_fk_3_41_and_jacobian():
    """fk (3.41)-(3.43) at home and a hand-computed point; jacobian vs d(fk)/dq to 1e-9 m/rad."""
    np.testing.assert_allclose(MODEL.fk(np.zeros(3)), [0.0, -L2 + L3, L1 - L4], atol=1e-15)
    q = np.array([0.4, -0.3, 0.7])
    x = -math.sin(0.4) * (L2 * math.sin(0.7) + L1 * math.cos(-0.3))
    y = -L2 * math.cos(0.7) + L1 * math.sin(-0.3) + L3
    z = L2 * math.cos(0.4) * math.sin(0.7) + L1 * math.cos(0.4) * math.cos(-0.3) - L4
    np.testing.assert_allclose(MODEL.fk(q), [x, y, z], rtol=1e-15)
    for q in grid(MODEL, 5):
        err, shape = kinematics_errors(MODEL, q)
        assert shape == (3, 3) and err < 1e-9


def printed_jacobian_3_44(q):
    q1, q2, q3 = q
    s1, c1, s2, c2, s3, c3 = (math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2),
                              math.sin(q3), math.cos(q3))  # fmt: skip
    return np.array(
        [
            [-(L1 * c1 * c2 + L2 * s3 * c1), L1 * s1 * s2, -L1 * c3 * s1],
            [0.0, L1 * c2, L2 * s3],
            [-(L1 * c2 * s1 + L2 * s3 * s1), -L1 * s2 * c1, L2 * s3 * c1],
        ]
    )


def test_printed_jacobian_3_44_mismatch_documented():
    """Printed (3.44): J33 = L2 sin q3 cos q1 is wrong (d z/d q3 = L2 cos q3 cos q1); the other
    eight entries equal d(fk)/dq here (J13 only because L1 = L2)."""
    q = np.array([0.4, -0.3, 0.2])
    diff = np.abs(printed_jacobian_3_44(q) - MODEL.jacobian(q))
    assert diff[2, 2] == pytest.approx(L2 * math.cos(0.4) * abs(math.sin(0.2) - math.cos(0.2)))
    assert diff[2, 2] > 1e-2
    diff[2, 2] = 0.0
    assert diff.max() < 1e-15


def printed_V_3_40(q, qd, t):
    """The Coriolis matrix V exactly as printed in (3.40) (t = theta, 0-based)."""
    _, q2, q3 = q
    w1, w2, w3 = qd
    s2, c2, s3, c3 = math.sin(q2), math.cos(q2), math.sin(q3), math.cos(q3)
    return np.array(
        [
            [
                -t[1] * w2 * math.sin(2 * q2) - t[2] * w3 * math.sin(2 * q3)
                - 0.5 * t[3] * w2 * s2 * s3 + 0.5 * t[3] * w3 * c2 * c3,
                -t[1] * w1 * math.sin(2 * q2) + t[4] * w2 * c2 - 0.5 * t[3] * w1 * s2 * s3,
                -t[2] * w1 * math.sin(2 * q2) + 0.5 * t[3] * w1 * c2 * c3,
            ],
            [
                t[1] * w1 * math.sin(2 * q2) + 0.5 * t[3] * w1 * s2 * s3,
                0.0,
                0.5 * t[3] * w3 * math.cos(q2 - q3),
            ],
            [
                t[2] * w1 * math.sin(2 * q3) + 0.5 * t[3] * w1 * c2 * c3,
                -0.5 * t[3] * w2 * math.cos(q2 - q3),
                0.0,
            ],
        ]
    )  # fmt: skip


def test_printed_V_is_not_christoffel_but_model_C_is(states):
    """The finding of the module docstring: M_dot - 2V is not skew (relative asymmetry > 1e-2 at
    every sampled state) and V qd misses the Christoffel C qd by exactly the yaml's row errors,
    while the model's C is skew to 1e-12."""
    t = np.array(THETA_CONVERGED)
    for q, qd, _, _, _ in states:
        V = printed_V_3_40(q, qd, t)
        S = MODEL.inertia_dot(q, qd, t) - 2.0 * V
        asym = np.max(np.abs(S + S.T)) / np.max(np.abs(MODEL.inertia_dot(q, qd, t)))
        assert asym > 1e-2
        assert skew_error(MODEL, q, qd, t) < 1e-12
        _, q2, q3 = q
        w1, _, w3 = qd
        expected = np.array(
            [
                w1 * w3 * t[2] * (math.sin(2 * q2) - math.sin(2 * q3)),
                0.0,
                -w1 * w1 * t[3] * math.cos(q2) * math.cos(q3),
            ]
        )
        diff = christoffel_cqd(MODEL, q, qd, t) - V @ qd
        np.testing.assert_allclose(diff, expected, atol=1e-9)


def test_energy_conserved_by_rk4():
    """Unforced, frictionless, with gravity (and the t10 spring): RK4 dt = 1e-3 over 10 s keeps
    |E(t) - E(0)| / E_scale < 1e-9, E_scale = max kinetic energy + max |U - U_min| seen along
    the path (measured: 1.8e-10). q2 and q3 stay inside the joint-limit box (q1, on which M
    does not depend, turns freely)."""
    th = MODEL.theta_nominal
    q0 = np.array([0.1, 0.3, 0.1])
    qd0 = np.array([0.6, -0.4, 0.5])
    energies, qs = rk4(MODEL, q0, qd0, th, 1e-3, 10_000)
    lo, hi = MODEL.joint_limits()
    assert np.all(qs[:, 1:] >= lo[1:]) and np.all(qs[:, 1:] <= hi[1:])
    potentials = np.array([MODEL.potential(q, th) for q in qs[::50]])
    scale = energies.max() - potentials.min()
    drift = np.max(np.abs(energies - energies[0])) / scale
    assert scale > 1e-3  # the motion is not trivial
    print(f"phantom_omni_3dof RK4 energy drift {drift:.3e} of scale {scale:.3e} J")
    assert drift < 1e-9
