"""Delay quantiles and the stability bound of an unbounded delay (issue 13).

Independent answers: the closed forms (statistics.NormalDist, the uniform's a + p (b - a), the
sorted trace), and the models' own draws (the fraction of 200,000 draws at or below
``quantile(p)`` is p within a binomial tolerance, at least p at a point mass). ``Link.stability_bounds`` equals
``Link.delay_bounds`` bit for bit where the delays are bounded; for a normal delay it is the
stated quantile, and the Link warns once.
"""

from __future__ import annotations

import logging
import math
from statistics import NormalDist

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.network import (DEFAULT_BOUND_QUANTILE, ConstantDelay, Link, NormalDelay,
                                 TraceDelay, UniformDelay, build_channel, validate_channel_spec)

PS = (0.0, 1e-6, 0.01, 0.3, 0.5, 0.9, 0.99, 0.999, 0.999999)


def test_the_default_quantile_is_the_99_9_percent_point():
    assert DEFAULT_BOUND_QUANTILE == 0.999
    assert NormalDelay(0.3, 0.1).bound_quantile == 0.999


@pytest.mark.parametrize("p", [p for p in PS if p > 0])
def test_normal_quantile_is_the_normal_distributions(p):
    want = NormalDist(0.3, 0.1).inv_cdf(p)
    assert NormalDelay(0.3, 0.1).quantile(p) == pytest.approx(max(0.0, want), rel=1e-12, abs=1e-15)


def test_normal_quantile_of_the_99_9_percent_point():
    # z_0.999 = 3.090232306167813 (tables): 0.3 + 0.1 z
    assert NormalDelay(0.3, 0.1).quantile(0.999) == pytest.approx(0.3 + 0.1 * 3.090232306167813,
                                                                  rel=1e-12)
    # P(delay <= q) = p, with the CDF written with erfc
    q = NormalDelay(0.3, 0.1).quantile(0.999)
    assert 0.5 * math.erfc(-(q - 0.3) / (0.1 * math.sqrt(2.0))) == pytest.approx(0.999, abs=1e-12)


def test_a_clipped_normal_has_its_point_mass_at_min():
    m = NormalDelay(0.05, 0.1)                  # P(x < 0) = Phi(-0.5) = 0.3085
    mass = NormalDist(0.05, 0.1).cdf(0.0)
    assert m.quantile(0.2) == 0.0 and m.quantile(mass * 0.999) == 0.0
    assert m.quantile(0.5) == pytest.approx(0.05, abs=1e-15)
    m2 = NormalDelay(0.3, 0.1, min=0.25)
    assert m2.quantile(0.3) == 0.25             # Phi(-0.5) = 0.31 > 0.3
    assert m2.quantile(0.9) == pytest.approx(NormalDist(0.3, 0.1).inv_cdf(0.9), rel=1e-12)
    assert m.quantile(0.0) == 0.0 and m.quantile(1.0) == math.inf


@pytest.mark.parametrize("p", [0.01, 0.5, 0.9, 0.999, 0.999999])
def test_a_resampled_normal_has_the_truncated_normal_quantile(p):
    m = NormalDelay(0.1, 0.1, min=0.15, truncate="resample")
    nd = NormalDist(0.1, 0.1)
    f0 = nd.cdf(0.15)
    assert m.quantile(p) == pytest.approx(nd.inv_cdf(f0 + p * (1.0 - f0)), rel=1e-9)
    assert m.quantile(0.0) == 0.15 and m.quantile(1.0) == math.inf


def test_zero_jitter_normal_is_its_constant():
    assert NormalDelay(0.2, 0.0).quantile(0.999) == 0.2
    assert NormalDelay(0.2, 0.0, min=0.3).quantile(0.1) == 0.3
    assert NormalDelay(0.2, 0.0).stability_bound() == (0.2, None)


@pytest.mark.parametrize("p", PS + (1.0,))
def test_uniform_and_constant_quantiles(p):
    assert UniformDelay(0.04, 0.2).quantile(p) == pytest.approx(0.04 + p * 0.16, rel=1e-15)
    assert ConstantDelay(0.1).quantile(p) == 0.1


def test_trace_quantile_is_the_empirical_one():
    d = [0.4, 0.1, 0.3, 0.2, 0.25]
    tr = TraceDelay([0, 1, 2, 3, 4], d)
    s = sorted(d)
    for p in (0.01, 0.2, 0.21, 0.5, 0.6, 0.61, 0.99, 1.0):
        assert tr.quantile(p) == s[max(0, math.ceil(p * len(d)) - 1)], p   # inverted CDF
    assert tr.quantile(0.0) == 0.1 and tr.quantile(1.0) == 0.4


@pytest.mark.parametrize("model", [NormalDelay(0.3, 0.1, rng=1), NormalDelay(0.05, 0.1, rng=2),
                                   NormalDelay(0.1, 0.1, min=0.15, truncate="resample", rng=3),
                                   UniformDelay(0.04, 0.2, rng=4)],
                         ids=["normal", "normal_clipped", "normal_resampled", "uniform"])
def test_the_draws_agree_with_the_quantiles(model):
    n = 200_000
    x = np.array([model.sample(0.0) for _ in range(n)])
    for p in (0.1, 0.5, 0.9, 0.99, 0.999):
        q = model.quantile(p)           # P(x < q) <= p <= P(x <= q) (a point mass at min)
        tol = 5.0 * math.sqrt(p * (1.0 - p) / n) + 1.0 / n
        assert float(np.mean(x <= q)) >= p - tol, p
        assert float(np.mean(x < q)) <= p + tol, p


@pytest.mark.parametrize("p", [-0.1, 1.1, math.nan, "0.5", True])
def test_quantile_refuses_a_bad_probability(p):
    with pytest.raises(ConfigError) as e:
        UniformDelay(0, 1).quantile(p)
    assert e.value.key == "p"


def test_stability_bound_is_the_sure_bound_or_the_quantile():
    assert UniformDelay(0.04, 0.2).stability_bound() == (0.2, None)
    assert ConstantDelay(0.1).stability_bound() == (0.1, None)
    assert TraceDelay([0, 1], [0.1, 0.3]).stability_bound() == (0.3, None)
    n = NormalDelay(0.3, 0.1)
    assert n.stability_bound() == (n.quantile(0.999), 0.999)
    n99 = NormalDelay(0.3, 0.1, bound_quantile=0.99)
    assert n99.stability_bound() == (n99.quantile(0.99), 0.99)
    assert n99.stability_bound()[0] == pytest.approx(NormalDist(0.3, 0.1).inv_cdf(0.99), rel=1e-12)


@pytest.mark.parametrize("q", [0.5, 1.0, 0.3, 1.5, math.inf, "high", True])
def test_bound_quantile_must_be_between_a_half_and_one(q):
    with pytest.raises(ConfigError) as e:
        NormalDelay(0.3, 0.1, bound_quantile=q)
    assert e.value.key == "bound_quantile"
    with pytest.raises(ConfigError) as e:
        build_channel({"delay": {"type": "normal", "mean": 0.3, "jitter_std": 0.1,
                                 "bound_quantile": q}}, 0, key="channel.forward")
    assert e.value.key == "channel.forward.delay.bound_quantile"


@pytest.mark.parametrize("delay", [{"type": "uniform", "min": 0, "max": 1},
                                   {"type": "constant", "value": 0.1},
                                   {"type": "trace", "times": [0, 1], "delays": [0.1, 0.2]}])
def test_bound_quantile_on_a_bounded_delay_says_it_is_bounded(delay):
    with pytest.raises(ConfigError) as e:
        validate_channel_spec({"delay": {**delay, "bound_quantile": 0.99}})
    assert e.value.key == "channel.delay.bound_quantile"
    assert f"a {delay['type']} delay is bounded" in str(e.value)


def test_the_spec_round_trips_bound_quantile():
    full = validate_channel_spec({"delay": {"type": "normal", "mean": 0.3, "jitter_std": 0.1,
                                            "bound_quantile": 0.99}})
    assert full["delay"]["bound_quantile"] == 0.99
    assert validate_channel_spec({"delay": {"type": "normal", "mean": 0.3,
                                            "jitter_std": 0.1}})["delay"]["bound_quantile"] == 0.999
    again = build_channel(full, 0)
    assert again.delay_model.bound_quantile == 0.99


def test_bounded_links_keep_their_bounds_bit_for_bit(caplog):
    for spec in ({"delay": {"type": "uniform", "min": 0.04, "max": 0.2, "hold_s": 0.02}},
                 {"forward": {"delay": 0.1}, "backward": {"delay": [0.05, 0.35]}},
                 None, {"delay": {"type": "trace", "times": [0, 1], "delays": [0.1, 0.3]}}):
        link = Link.from_spec(spec, 0)
        with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
            got = link.stability_bounds()
        want = link.delay_bounds
        assert got == want
        assert all(a.hex() == b.hex() for d in ("forward", "backward")
                   for a, b in zip(got[d], want[d]))
        assert link.stability_notes() == {d: {"delay_bound_s": want[d][1],
                                              "delay_bound_quantile": None} for d in want}
    assert not caplog.records


def test_an_unbounded_link_takes_the_quantile_and_warns_once(caplog):
    spec = {"forward": {"delay": {"type": "normal", "mean": 0.3, "jitter_std": 0.1}},
            "backward": {"delay": {"type": "normal", "mean": 0.3, "jitter_std": 0.1,
                                   "bound_quantile": 0.99}}}
    link = Link.from_spec(spec, 0)
    assert link.delay_bounds["forward"] == (0.0, math.inf)
    q999, q99 = NormalDist(0.3, 0.1).inv_cdf(0.999), NormalDist(0.3, 0.1).inv_cdf(0.99)
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        assert link.stability_bounds(warn=False)["forward"][1] == pytest.approx(q999, rel=1e-12)
        assert not caplog.records
        b1 = link.stability_bounds()
        b2 = link.stability_bounds()
    assert b1 == b2
    assert b1["forward"][1] == pytest.approx(q999, rel=1e-12)
    assert b1["backward"][1] == pytest.approx(q99, rel=1e-12)
    assert len(caplog.records) == 1
    msg = caplog.records[0].getMessage()
    assert "t1max = 0.609 s (the forward delay's 0.999 quantile)" in msg
    assert "t2max = 0.5326 s (the backward delay's 0.99 quantile)" in msg
    assert "probability 0.99 / 0.999" in msg
    assert link.stability_notes()["backward"] == {"delay_bound_s": b1["backward"][1],
                                                  "delay_bound_quantile": 0.99}
    # a second link (another process's, e.g. a controller node's) warns for itself
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        Link.from_spec(spec, 0).stability_bounds()
    assert len(caplog.records) == 2
