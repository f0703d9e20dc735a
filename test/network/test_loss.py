"""Loss models: Bernoulli rate within 3 sigma; Gilbert-Elliott stationary rate and burst lengths
against the analytic two-state Markov chain values."""

import math

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.network import BernoulliLoss, GilbertElliottLoss


def _flags(model, n):
    return np.array([model.lost(k * 1e-3) for k in range(n)], dtype=bool)


def _bursts(flags):
    """Lengths of the maximal runs of True."""
    x = np.concatenate([[0], flags.astype(np.int8), [0]])
    d = np.diff(x)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


@pytest.mark.parametrize("p", [0.01, 0.05, 0.3])
def test_bernoulli_rate_within_3_sigma(p):
    n = 50000
    f = _flags(BernoulliLoss(p, rng=11), n)
    assert abs(f.mean() - p) < 3 * math.sqrt(p * (1 - p) / n)
    # independent: bursts are geometric with mean 1 / (1 - p)
    assert _bursts(f).mean() == pytest.approx(1 / (1 - p), rel=0.1)


def test_bernoulli_extremes():
    assert not _flags(BernoulliLoss(0.0, rng=0), 1000).any()
    assert _flags(BernoulliLoss(1.0, rng=0), 1000).all()


def test_gilbert_stationary_rate_and_burst_length():
    p_gb, p_bg = 0.02, 0.25
    m = GilbertElliottLoss(p_gb, p_bg, rng=3)
    n = 200000
    f = _flags(m, n)
    pi_b = p_gb / (p_gb + p_bg)
    assert m.loss_rate == pytest.approx(pi_b) and m.mean_burst_length == pytest.approx(1 / p_bg)
    # the bad-state indicator has autocorrelation lam^k, lam = 1 - p_gb - p_bg:
    # var(mean) = pi_b (1 - pi_b) (1 + lam) / (1 - lam) / n
    lam = 1 - p_gb - p_bg
    sd = math.sqrt(pi_b * (1 - pi_b) * (1 + lam) / (1 - lam) / n)
    assert abs(f.mean() - pi_b) < 4 * sd
    b = _bursts(f)
    # geometric(p_bg) bursts: mean 1/p_bg, sd sqrt(1 - p_bg)/p_bg
    assert abs(b.mean() - 1 / p_bg) < 4 * math.sqrt(1 - p_bg) / p_bg / math.sqrt(b.size)
    # bursty: the same loss rate from Bernoulli gives bursts of 1 / (1 - pi_b) ~ 1.08 packets
    fb = _flags(BernoulliLoss(pi_b, rng=3), n)
    assert b.mean() > 3 * _bursts(fb).mean()
    # and the burst count matches the chain: pi_b * p_bg bursts per packet
    assert b.size == pytest.approx(n * pi_b * p_bg, rel=0.1)


def test_gilbert_elliott_general_matches_its_analytic_values():
    m = GilbertElliottLoss(0.05, 0.2, loss_good=0.01, loss_bad=0.7, rng=8)
    n = 300000
    f = _flags(m, n)
    pi_b = 0.05 / 0.25
    rate = (1 - pi_b) * 0.01 + pi_b * 0.7
    assert m.loss_rate == pytest.approx(rate)
    assert f.mean() == pytest.approx(rate, rel=0.03)
    assert _bursts(f).mean() == pytest.approx(m.mean_burst_length, rel=0.05)
    assert 1.5 < m.mean_burst_length < 1 / 0.2    # shorter than the bad-state sojourn


def test_gilbert_initial_state_and_rebinding_resets():
    m = GilbertElliottLoss(0.0, 0.5, initial="bad", rng=0)
    f = _flags(m, 100)
    assert f[0] and not f[-50:].any()      # starts bad (loss_bad = 1), never returns (p_gb = 0)
    fresh = m.bound(np.random.default_rng(0))
    assert fresh.bad and np.array_equal(_flags(fresh, 100), f)


@pytest.mark.parametrize("make, key", [
    (lambda: BernoulliLoss(1.5), "p"),
    (lambda: BernoulliLoss(-0.1), "p"),
    (lambda: BernoulliLoss("0.1"), "p"),
    (lambda: GilbertElliottLoss(1.2, 0.1), "p_gb"),
    (lambda: GilbertElliottLoss(0.1, -1), "p_bg"),
    (lambda: GilbertElliottLoss(0.1, 0.1, loss_good=2), "loss_good"),
    (lambda: GilbertElliottLoss(0.1, 0.1, loss_bad=-0.5), "loss_bad"),
    (lambda: GilbertElliottLoss(0.0, 0.0), "p_bg"),
    (lambda: GilbertElliottLoss(0.1, 0.1, initial="ugly"), "initial"),
])
def test_loss_validation_names_the_argument(make, key):
    with pytest.raises(ConfigError) as err:
        make()
    assert err.value.key == key
