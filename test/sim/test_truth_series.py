"""The truth a runner records after the run (``Plant.env_series``) equals the environment's own
``_te`` / ``_contact`` evaluated per sample: on the Python path exactly (==), on the compiled path
to 1e-12 (the task-space J^T f can differ in the last bit where numpy's BLAS rounds a product
differently from the kernel's fused multiply-adds) with the contact flags equal; the encoder's
reading is unchanged by its in-place form (bytes, signed zeros included)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from eaob_teleop.sim import plant_native
from eaob_teleop.sim.sensors import Encoder

sys.path.insert(0, str(Path(__file__).parent))
from test_plant_kernel import MODEL, _environments3 as _environments, _pair  # noqa: E402


def _trajectory(ref, steps=600, seed=0):
    """(t, q, qd) of a PD-driven arm that crosses the walls (as test_plant_kernel's)."""
    rng = np.random.default_rng(seed)
    dt = 1e-3
    t, q, qd = [], [], []
    for k in range(steps):
        target = 0.08 * np.sin(np.array([1.0, 1.7, 2.3]) * k * dt * 6.0)
        tau = (0.4 * (target - ref.q) - 0.01 * ref.qd + MODEL.gravity(ref.q, ref.theta)
               + rng.normal(0.0, 5e-3, 3))
        t.append(round(k * dt, 12))
        q.append(ref.q.copy())
        qd.append(ref.qd.copy())
        ref.step(tau, dt, k * dt)
    return np.array(t), np.array(q), np.array(qd)


@pytest.mark.parametrize("name", list(_environments()))
def test_env_series_equals_per_sample_environment(name):
    env = _environments()[name]
    fast, ref = _pair("phantom_omni_3dof", env)
    t, q, qd = _trajectory(ref)
    want_te = np.array([env._te(tk, qk, qdk) for tk, qk, qdk in zip(t.tolist(), q.tolist(), qd.tolist())])
    want_c = np.array([env._contact(tk, qk, None) for tk, qk in zip(t.tolist(), q.tolist())], dtype=bool)
    for plant in (fast, ref):
        te, contact = plant.env_series(t, q, qd)
        if plant.fast:
            np.testing.assert_allclose(te, want_te, rtol=1e-12, atol=1e-15, err_msg=name)
        else:
            assert te.tolist() == want_te.tolist(), name
        np.testing.assert_array_equal(contact, want_c)
    if name.startswith(("task_wall", "spring", "hunt")):
        assert want_c.any() and not want_c.all(), "the trajectory should cross the wall"


def test_env_series_empty_and_python_fallback(monkeypatch):
    env = _environments()["task_wall_linear"]
    fast, _ = _pair("phantom_omni_3dof", env)
    te, c = fast.env_series(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    assert te.shape == (0, 3) and c.shape == (0, 3)
    monkeypatch.setattr(plant_native, "LIB", None)
    slow, _ = _pair("phantom_omni_3dof", env)
    assert not slow.fast
    t, q, qd = np.array([0.0, 0.1]), np.array([[0.0, 0.0, 0.0], [0.3, 0.1, 0.2]]), np.zeros((2, 3))
    te, c = slow.env_series(t, q, qd)
    assert te.tolist() == [env._te(0.0, [0.0] * 3, [0.0] * 3), env._te(0.1, [0.3, 0.1, 0.2], [0.0] * 3)]


def _reference_measure(enc, q):
    """Encoder.measure as written before the in-place form: quantize, then + std * N(0, 1)."""
    y = enc.quantize(q)
    if enc._noisy:
        y += enc._std * enc.rng.standard_normal(enc.n)
    return y


@pytest.mark.parametrize("res,var", [(4.12e-4, 1e-8), ([4.12e-4, 0.0, 1e-3], 1e-8), (1e-3, 0.0),
                                     (None, 1e-6), (2e-4, [0.0, 1e-8, 1e-6])])
def test_encoder_in_place_form_is_byte_identical(res, var):
    a = Encoder(res, var, rng=np.random.default_rng(5), n=3)
    b = Encoder(res, var, rng=np.random.default_rng(5), n=3)
    rng = np.random.default_rng(1)
    for k in range(3000):
        q = rng.uniform(-1, 1, 3) * (k % 7 != 0) + (k % 11 == 0) * np.array([-1e-5, 2.06e-4, -2.06e-4])
        ya, yb = a.measure(q), _reference_measure(b, q)
        assert ya.tobytes() == yb.tobytes(), (q, ya, yb)
        assert ya is not q
    assert a.measure([0.1, 0.2, 0.3]).tobytes() == _reference_measure(b, np.array([0.1, 0.2, 0.3])).tobytes()


def test_fk_series_equals_model_fk_bit_for_bit(monkeypatch):
    from eaob_teleop.sim.plant import fk_series

    rng = np.random.default_rng(11)
    q = np.vstack([rng.uniform(-3.2, 3.2, (2000, 3)), rng.uniform(-0.5, 0.5, (2000, 3)), np.zeros((1, 3))])
    x = fk_series(MODEL, q)
    if plant_native.LIB is not None:
        assert x is not None
        assert x.tolist() == [MODEL.fk(row).tolist() for row in q]
        assert fk_series(MODEL, np.zeros((0, 3))).shape == (0, 3)
    from eaob_teleop.models import make_model

    assert fk_series(make_model("planar_2dof"), q[:, :2]) is None      # other models: row by row
    monkeypatch.setattr(plant_native, "LIB", None)
    assert fk_series(MODEL, q) is None
