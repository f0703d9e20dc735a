"""The fused IEAOB kernel step (``ieaob_fused_step``: the closed-form model's linearization in C,
then the standard covariance step): its linearization is bit-for-bit the Python model's, its
estimates are bit-for-bit the kernel step with the Python linearization, and it agrees with the
numpy reference to 1e-9 (the same tolerance as the other kernel tests). No timing here."""

import numpy as np
import pytest

from eaob_teleop.bench import observer_data
from eaob_teleop import native
from eaob_teleop.estimation import ieaob_native
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.models import make_model
from eaob_teleop.models.phantom_omni_3dof import FRICTION_TABLE_5_1, THETA_TABLE_5_1

needs_fused = pytest.mark.skipif(ieaob_native.LIB is None,
                                 reason="IEAOB kernel " + native.status()["ieaob"])

MODEL = make_model("phantom_omni_3dof")
Q = [1e-7] * 3 + [1e-4] * 3 + [1e-7] * 10 + [1e-8] * 6 + [5e-7] * 3
CONTACT = {"q_te_free": 1e-6, "q_te_contact": 1000.0, "param_q_scale_contact": 0.0,
           "nis_threshold": 4.0, "nis_tau_s": 0.02, "te_threshold": [0.01] * 3, "hold_s": 0.05,
           "min_contact_s": 0.05, "confirm_timeout_s": 0.3, "freeze_params": True}


def _observer(kernel="c", fused=True, contact=None, **variant):
    theta0 = np.asarray(THETA_TABLE_5_1)
    est_theta = variant.get("estimate_theta", True)
    est_fric = variant.get("estimate_friction", True)
    order = variant.get("order", 1)
    q = Q[:6] + (Q[6:16] if est_theta else []) + (Q[16:22] if est_fric else []) + Q[22:] * order
    p0 = ([1e-4] * 6 + (list((0.25 * theta0) ** 2) if est_theta else [])
          + ([4e-6] * 6 if est_fric else []) + [1e-4] * (3 * order))
    o = IEAOB(MODEL, R=[1e-4] * 3, Q=q, P0=p0, theta=theta0, vv=FRICTION_TABLE_5_1["vv"],
              vc=FRICTION_TABLE_5_1["vc"], kernel=kernel, contact=contact, **variant)
    if not fused:
        o._backend.fused = 0
    return o


def _data(steps, push=False):
    y, tau = observer_data(steps, seed=3, noise_std=1e-3)
    if push:   # a displacement the model does not explain from 0.4 s on (the contact detector fires)
        y = y.copy()
        y[400:] += 0.05 * np.array([1.0, -0.5, 0.7])
    return y, tau


FIELDS = ("q", "qd", "qdd", "te", "tf", "theta", "vv", "vc", "te_derivs", "p_diag", "innovation")


@needs_fused
def test_c_linearization_equals_python_model_bit_for_bit():
    o = _observer()
    assert o._backend.fused == ieaob_native.MODEL_IDS["phantom_omni_3dof"]
    rng = np.random.default_rng(7)
    lin = np.zeros_like(o._backend._lin)
    for _ in range(500):
        x = o.x0.copy()
        x[:3] = rng.uniform([-1, -0.5, -0.5], [1, 0.5, 0.5])
        x[3:6] = rng.normal(0.0, 1.0, 3) * rng.integers(0, 2, 3)       # some exact zeros (sign)
        x[6:16] *= rng.uniform(0.8, 1.2, 10)
        x[16:22] = rng.normal(0.0, 2e-3, 6)
        x[22:25] = rng.normal(0.0, 0.05, 3)
        tau = rng.normal(0.0, 0.1, 3)
        b = o._backend
        ok = ieaob_native.LIB.ieaob_model_lin(b.fused, b._lay.ctypes.data, x.ctypes.data,
                                              tau.ctypes.data, b._theta_buf.ctypes.data,
                                              b._fixed.ctypes.data, lin.ctypes.data)
        assert ok == 1
        assert lin.tolist() == o._linearize(x, tau).flat.tolist()


@needs_fused
@pytest.mark.parametrize("variant", [{}, {"estimate_friction": False}, {"estimate_theta": False},
                                     {"estimate_theta": False, "estimate_friction": False},
                                     {"order": 2}])
@pytest.mark.parametrize("contact", [None, CONTACT])
def test_fused_step_equals_kernel_step_with_python_linearization(variant, contact):
    a = _observer(contact=contact, **variant)
    b = _observer(fused=False, contact=contact, **variant)
    assert a._backend.fused and not b._backend.fused
    y, tau = _data(1500, push=contact is not None)
    froze = 0
    for k in range(len(y)):
        ea, eb = a.step(y[k], tau[k], 1e-3), b.step(y[k], tau[k], 1e-3)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(ea, f), getattr(eb, f), err_msg=f"{f} at {k}")
        assert (ea.nis, ea.contact, ea.healthy) == (eb.nis, eb.contact, eb.healthy)
        froze += bool(contact is not None and a.contact.frozen())
    np.testing.assert_array_equal(a.P, b.P)
    if contact is not None:
        assert froze > 0              # the Schmidt (frozen parameters) update ran


@needs_fused
@pytest.mark.parametrize("contact", [None, CONTACT])
def test_fused_step_equals_numpy_reference(contact):
    a = _observer(contact=contact)
    r = _observer(kernel="numpy", contact=contact)
    y, tau = _data(600, push=contact is not None)
    for k in range(len(y)):
        ea, er = a.step(y[k], tau[k], 1e-3), r.step(y[k], tau[k], 1e-3)
        assert ea.contact == er.contact
    scale = np.abs(r.x) + 1e-12
    assert np.max(np.abs(a.x - r.x) / scale) < 1e-9
    np.testing.assert_allclose(a.P, r.P, rtol=1e-7, atol=1e-12 * np.abs(r.P).max())
    assert ea.nis == pytest.approx(er.nis, rel=1e-8)


@needs_fused
def test_fused_estimate_owns_its_arrays():
    """Every step returns new arrays (a later step does not change an earlier estimate)."""
    o = _observer()
    y, tau = _data(5)
    o.step(y[0], tau[0], 1e-3)
    e1 = o.step(y[1], tau[1], 1e-3)
    snap = {f: np.array(getattr(e1, f)) for f in FIELDS}
    o.step(y[2], tau[2], 1e-3)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(e1, f), snap[f])


@needs_fused
@pytest.mark.parametrize("contact", [None, CONTACT])
def test_fused_ud_step_equals_ud_kernel_step_with_python_linearization(contact):
    a = _observer(form="ud", contact=contact)
    b = _observer(form="ud", fused=False, contact=contact)
    assert a._backend.fused and not b._backend.fused
    y, tau = _data(1500, push=contact is not None)
    for k in range(len(y)):
        ea, eb = a.step(y[k], tau[k], 1e-3), b.step(y[k], tau[k], 1e-3)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(ea, f), getattr(eb, f), err_msg=f"{f} at {k}")
        assert (ea.nis, ea.contact, ea.healthy) == (eb.nis, eb.contact, eb.healthy)
    np.testing.assert_array_equal(a._ud.U, b._ud.U)
    np.testing.assert_array_equal(a._ud.D, b._ud.D)


@needs_fused
def test_not_fused_for_other_models_or_numpy():
    assert _observer(kernel="numpy")._backend is None
    assert _observer(form="ud", kernel="numpy")._backend is None
    assert IEAOB(make_model("planar_2dof"), kernel="c")._backend.fused == 0


@needs_fused
def test_full_q_at_run_time_leaves_the_fused_step():
    """set_noise with a full Q: the numpy path (as the kernel path does); back on a diagonal Q."""
    a, r = _observer(), _observer(fused=False)
    y, tau = _data(60)
    for k in range(60):
        if k == 20:
            Qf = np.diag(a._Q_diag) + 1e-9 * np.ones((25, 25))
            a.set_noise(Q=Qf)
            r.set_noise(Q=Qf)
        if k == 40:
            a.set_noise(Q=Q)
            r.set_noise(Q=Q)
        ea, er = a.step(y[k], tau[k], 1e-3), r.step(y[k], tau[k], 1e-3)
        np.testing.assert_array_equal(ea.q, er.q)
    np.testing.assert_array_equal(a.P, r.P)


@needs_fused
def test_kernel_sum_is_numpys_pairwise_sum():
    """The UD health test sums x in C as numpy does (bit for bit), so it fails exactly where the
    kernel path's ``isfinite(x.sum())`` does (overflowing partial sums included)."""
    rng = np.random.default_rng(5)
    for n in (1, 5, 7, 8, 9, 16, 25, 31, 64, 128, 129, 200, 300):
        for _ in range(300):
            x = rng.normal(size=n) * 10.0 ** rng.uniform(-12, 12, n)
            assert ieaob_native.LIB.ieaob_np_sum(x.ctypes.data, n) == float(x.sum())
    x = np.full(25, 1e308)
    x[1::2] = -1e308
    with np.errstate(over="ignore", invalid="ignore"):
        assert np.isfinite(ieaob_native.LIB.ieaob_np_sum(x.ctypes.data, 25)) == np.isfinite(x.sum())
