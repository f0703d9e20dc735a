"""UD factorization (thesis 5.2): MWGS and Bierman against dense covariance algebra, the C
kernel against the numpy reference, and the UD-IEAOB against the standard IEAOB."""

import numpy as np
import pytest

from eaob_teleop import native
from eaob_teleop.bench import observer_data
from eaob_teleop.estimation import ud
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.models import make_model

needs_kernel = pytest.mark.skipif(ud.KERNEL != "c", reason="IEAOB kernel " + native.status()["ieaob"])


def _spd(n, rng):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def test_udu_reconstructs():
    rng = np.random.default_rng(0)
    P = _spd(9, rng)
    U, D = ud.udu(P)
    assert np.allclose(np.tril(U, -1), 0) and np.allclose(np.diag(U), 1)
    np.testing.assert_allclose((U * D) @ U.T, P, rtol=1e-13, atol=1e-12)


def test_mwgs_time_update_equals_phi_p_phi_t_plus_gqg():
    """(5.2)-(5.7): the U-D factors of W diag(D, Q) W^T reproduce Phi P Phi^T + G Q G^T."""
    rng = np.random.default_rng(1)
    n = 12
    P = _spd(n, rng)
    U, D = ud.udu(P)
    Phi = np.eye(n) + 0.01 * rng.normal(size=(n, n))
    G = 0.001 * (np.eye(n) + 0.01 * rng.normal(size=(n, n)))
    q = rng.uniform(1e-8, 1.0, n)
    Un, Dn = ud.mwgs(np.hstack([Phi @ U, G]), np.concatenate([D, q]))
    expected = Phi @ P @ Phi.T + (G * q) @ G.T
    np.testing.assert_allclose((Un * Dn) @ Un.T, expected, rtol=1e-12, atol=1e-14)


def test_bierman_equals_kalman_update():
    """(5.10)-(5.11): one scalar update equals P - K H P and x + K e."""
    rng = np.random.default_rng(2)
    n = 10
    P = _spd(n, rng)
    U, D = ud.udu(P)
    x = rng.normal(size=n)
    h = rng.normal(size=n)
    r, resid = 0.3, 0.7
    S = h @ P @ h + r
    K = P @ h / S
    alpha = ud.bierman(U, D, x_ud := x.copy(), h, r, resid)
    assert alpha == pytest.approx(S, rel=1e-13)
    np.testing.assert_allclose(x_ud, x + K * resid, rtol=1e-13)
    np.testing.assert_allclose((U * D) @ U.T, P - np.outer(K, h @ P), rtol=1e-12, atol=1e-13)


@needs_kernel
@pytest.mark.parametrize("full_noise", [False, True])
def test_c_kernel_equals_numpy_reference(full_noise):
    rng = np.random.default_rng(3)
    nx, nz = 25, 3
    H = np.zeros((nz, nx))
    H[:, :nz] = np.eye(nz)
    P = _spd(nx, rng) * 1e-3
    Phi = np.eye(nx) + 1e-3 * rng.normal(size=(nx, nx))
    G = 1e-3 * np.eye(nx)
    Q = np.diag(rng.uniform(1e-9, 1e-3, nx))
    R = np.diag(rng.uniform(1e-6, 1e-4, nz))
    if full_noise:
        Q = Q + 1e-6 * np.ones((nx, nx))
        R = R + 1e-7 * np.ones((nz, nz))
    x = rng.normal(size=nx)
    y = x[:nz] + rng.normal(0, 1e-2, nz)
    out = []
    for kernel in ("c", "numpy"):
        s = ud.UDStep(nx, nz, H, kernel=kernel)
        s.set_P(P)
        xs, S_diag, nis = s.step(x, Phi, G, Q, R, y)
        out.append((xs, S_diag, nis, s.P))
    for a, b in zip(out[0], out[1]):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-16)
    # and both equal the dense Kalman step
    Pp = Phi @ P @ Phi.T + G @ Q @ G.T
    S = H @ Pp @ H.T + R
    K = Pp @ H.T @ np.linalg.inv(S)
    e = y - H @ x
    np.testing.assert_allclose(out[0][0], x + K @ e, rtol=1e-10)
    np.testing.assert_allclose(out[0][3], Pp - K @ H @ Pp, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(out[0][1], np.diag(S), rtol=1e-12)
    assert out[0][2] == pytest.approx(e @ np.linalg.solve(S, e), rel=1e-10)


def test_kernel_choice_errors():
    with pytest.raises(ValueError, match="kernel"):
        ud.UDStep(3, 1, np.zeros((1, 3)), kernel="fortran")


@pytest.mark.parametrize("kernel", ["numpy", pytest.param("c", marks=needs_kernel)])
def test_ud_ieaob_equals_standard_on_phantom(kernel):
    """UD-IEAOB and IEAOB on the same data: equal to 1e-9 relative (short run; the whole
    thesis_5_3 scenario comparison is in test/sim)."""
    model = make_model("phantom_omni_3dof")
    theta0 = 0.8 * model.theta_nominal
    P0 = np.r_[[1e-4] * 6, (0.3 * theta0) ** 2, [1e-6] * 6, [1e-4] * 3]
    kw = dict(R=[1e-4] * 3, Q=[1e-7] * 3 + [1e-4] * 3 + [1e-7] * 10 + [1e-8] * 6 + [5e-7] * 3,
              P0=P0, theta=theta0)
    a = IEAOB(model, kernel="numpy", **kw)
    b = IEAOB(model, form="ud", kernel=kernel, **kw)
    steps = 400 if kernel == "numpy" else 3000
    Y, TAU = observer_data(steps, noise_std=1e-2)
    for k in range(steps):
        ea, eb = a.step(Y[k], TAU[k], 1e-3), b.step(Y[k], TAU[k], 1e-3)
    scale = np.abs(a.x) + 1e-12
    assert np.max(np.abs(a.x - b.x) / scale) < 1e-9
    np.testing.assert_allclose(b.covariance, a.P, rtol=1e-7, atol=1e-9 * np.abs(a.P).max())
    assert ea.nis == pytest.approx(eb.nis, rel=1e-8)


def test_agee_turner_rank_one_update():
    rng = np.random.default_rng(9)
    P = _spd(8, rng)
    U, D = ud.udu(P)
    a = rng.normal(size=8)
    ud.agee_turner(U, D, 0.7, a)
    np.testing.assert_allclose((U * D) @ U.T, P + 0.7 * np.outer(a, a), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kernel", ["numpy", pytest.param("c", marks=needs_kernel)])
def test_frozen_parameters_schmidt_update_all_paths_agree(kernel):
    """Contact-aware IEAOB in permanent contact (nis_threshold 0): the parameter states are never
    corrected, and the standard and UD forms, numpy and C, give the same Schmidt update."""
    model = make_model("planar_2dof")
    contact = {"q_te_free": 1e-6, "q_te_contact": 50.0, "nis_threshold": 0.0,
               "te_threshold": [1e9, 1e9], "confirm_timeout_s": 1e9}
    kw = dict(R=[1e-4] * 2, theta=[1.1, 2.2], vv=[0.07] * 2, vc=[0.014] * 2, contact=contact)
    obs = {(f, k): IEAOB(model, form=f, kernel=k, **kw) for f in ("standard", "ud") for k in ("numpy", kernel)}
    rng = np.random.default_rng(4)
    for k in range(300):
        t = k * 1e-3
        y = np.array([0.3 * np.sin(t), 0.2 * np.cos(t)]) + rng.normal(0, 1e-2, 2)
        tau = np.array([np.sin(3 * t), 0.5])
        for o in obs.values():
            o.step(y, tau, 1e-3)
    ref = obs[("standard", "numpy")]
    assert ref.contact.in_contact
    L = ref.layout
    np.testing.assert_array_equal(ref.x[L.params], ref.x0[L.params])   # never corrected
    for o in obs.values():
        np.testing.assert_allclose(o.x, ref.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(o.covariance, ref.P, rtol=1e-8, atol=1e-12)
    # the parameters' own covariance only grows by their Q (not reduced by the updates)
    assert np.all(np.diag(ref.P)[L.params] >= np.diag(ref.P0)[L.params])
