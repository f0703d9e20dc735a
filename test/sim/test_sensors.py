"""Encoder: exact quantization, noise variance within sampling error, seeded repeatability."""

import numpy as np
import pytest

from eaob_teleop.sim.sensors import Encoder


def test_ideal_encoder_returns_a_copy():
    enc = Encoder()
    q = np.array([0.123456789, -1.0])
    y = enc.measure(q)
    np.testing.assert_array_equal(y, q)
    y[0] = 5.0
    assert q[0] == 0.123456789


def test_quantization_exact():
    enc = Encoder(resolution=[1e-3, 0.25, 0.0])
    y = enc.measure(np.array([0.0123, 0.3, 0.77777]))
    np.testing.assert_allclose(y, [0.012, 0.25, 0.77777], rtol=0, atol=1e-15)
    # nearest count: 0.37 -> 0.25 (1 count), 0.38 -> 0.5 (2 counts)
    np.testing.assert_allclose(enc.quantize([0.0, 0.37, 0.0])[1], 0.25)
    np.testing.assert_allclose(enc.quantize([0.0, 0.38, 0.0])[1], 0.5)
    # every reading is an integer number of counts
    q = np.random.default_rng(0).uniform(-2, 2, (500, 3))
    counts = np.array([enc.measure(row) for row in q])[:, :2] / np.array([1e-3, 0.25])
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    # quantization error within half a count
    assert np.all(np.abs(np.array([enc.measure(row) for row in q])[:, 1] - q[:, 1]) <= 0.125 + 1e-15)


def test_noise_variance_within_sampling_error():
    var = np.array([1e-4, 1e-8])
    enc = Encoder(noise_var=var, rng=np.random.default_rng(42))
    N = 100_000
    e = np.array([enc.measure(np.zeros(2)) for _ in range(N)])
    est = e.var(axis=0)
    # the sample variance of N Gaussians has relative std sqrt(2 / N) = 0.45 %; allow 5 sigma
    np.testing.assert_allclose(est, var, rtol=5 * np.sqrt(2.0 / N))
    assert abs(e.mean(axis=0)[0]) < 5 * np.sqrt(var[0] / N)
    assert abs(np.corrcoef(e[:, 0], e[:, 1])[0, 1]) < 5 / np.sqrt(N)


def test_seeded_noise_repeatable():
    a = Encoder(noise_var=1e-4, rng=np.random.default_rng(7), n=2)
    b = Encoder(noise_var=1e-4, rng=7)
    q = np.array([0.1, 0.2])
    ya = np.array([a.measure(q) for _ in range(50)])
    yb = np.array([b.measure(q + 1.0) for _ in range(50)]) - 1.0   # same noise on another trajectory
    np.testing.assert_allclose(ya, yb, atol=1e-12)
    c = Encoder(noise_var=1e-4, rng=8)
    assert not np.allclose(ya, [c.measure(q) for _ in range(50)])


def test_quantization_then_noise():
    enc = Encoder(resolution=0.1, noise_var=1e-6, rng=3)
    ref = np.random.default_rng(3)
    y = enc.measure(np.array([0.26]))
    assert y[0] == pytest.approx(0.3 + 1e-3 * ref.standard_normal(1)[0], abs=1e-15)


def test_validation():
    with pytest.raises(ValueError, match="noise_var"):
        Encoder(noise_var=-1.0)
    with pytest.raises(ValueError, match="resolution"):
        Encoder(resolution=[1e-3], n=2)
    with pytest.raises(ValueError, match="inconsistent"):
        Encoder(resolution=[1e-3, 1e-3], noise_var=[1e-4, 1e-4, 1e-4])
    enc = Encoder(resolution=1e-3)            # size from the first reading
    assert enc.measure(np.zeros(3)).shape == (3,) and enc.n == 3
