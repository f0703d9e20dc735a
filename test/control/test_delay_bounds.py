"""Which delay bounds a bilateral law's stability checks take (build_law, issue 13).

- the channel's ``Link.stability_bounds()``: a normal (unbounded) delay gives its 0.999 quantile,
  so the law builds (before, ``parse_delay_bounds`` refused the infinite bound, naming a
  ``controller.delay_bounds`` the user never wrote);
- a ``controller.delay_bounds`` the file states (shared or per side) wins over the channel's,
  and ``law.delay_bounds_source`` says which; a stated infinite bound is still refused, under
  the key the user wrote.
"""

from __future__ import annotations

import logging
import math
from statistics import NormalDist

import pytest

from eaob_teleop.control import build_law, parse_delay_bounds
from eaob_teleop.errors import ConfigError
from eaob_teleop.network import Link
from eaob_teleop.scenario import load_scenario

NORMAL = {"delay": {"type": "normal", "mean": 0.3, "jitter_std": 0.1}}
Q999 = NormalDist(0.3, 0.1).inv_cdf(0.999)


@pytest.fixture(scope="module")
def cfg():
    return load_scenario("thesis_5_4_3")


@pytest.fixture(scope="module")
def model(cfg):
    return cfg.build_model()


def test_an_unbounded_channel_gives_the_quantile_to_the_laws(cfg, model, caplog):
    link = Link.from_spec(NORMAL, 0)
    with pytest.raises(ConfigError):              # what the laws were given before
        build_law(cfg.data["controller"], model, "slave", delay_bounds=link.delay_bounds)
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.control"):
        laws = {side: build_law(cfg.data["controller"], model, side,
                                delay_bounds=link.stability_bounds())
                for side in ("master", "slave")}
    for side, law in laws.items():
        assert law.t1max == pytest.approx(Q999, rel=1e-12) and law.t2max == law.t1max
        assert law.delay_bounds_source == "channel"
        # Theorem 4.2 with t1max + t2max = 1.218 s against K = 0.8: violated, warned, built
        assert any("1.21805" in w for w in law.stability_warnings), side
        assert law.link_timeout_s == pytest.approx(2.0 * Q999, rel=1e-12)


def test_bounded_channels_give_the_same_law_as_before(cfg, model):
    link = Link.from_spec(cfg.data["channel"], 0)
    old = build_law(cfg.data["controller"], model, "master", delay_bounds=link.delay_bounds)
    new = build_law(cfg.data["controller"], model, "master", delay_bounds=link.stability_bounds())
    assert (old.t1max, old.t2max, old.link_timeout_s) == (new.t1max, new.t2max, new.link_timeout_s)
    assert old.stability_warnings == new.stability_warnings
    assert new.delay_bounds_source == "channel"


def test_a_stated_delay_bound_wins_over_the_channel(cfg, model):
    link = Link.from_spec(NORMAL, 0)
    spec = {**cfg.data["controller"], "delay_bounds": [0.1, 0.15]}
    law = build_law(spec, model, "master", delay_bounds=link.stability_bounds(warn=False))
    assert (law.t1max, law.t2max) == (0.1, 0.15)
    assert law.delay_bounds_source == "controller.delay_bounds"
    assert law.stability_warnings == []           # 0.8 > 0.25: Theorem 4.2 holds
    # per side: only that side's law takes it
    spec = {**cfg.data["controller"], "slave": {"delay_bounds": [0.1, 0.1]}}
    m = build_law(spec, model, "master", delay_bounds=link.stability_bounds(warn=False))
    s = build_law(spec, model, "slave", delay_bounds=link.stability_bounds(warn=False))
    assert m.t1max == pytest.approx(Q999) and m.delay_bounds_source == "channel"
    assert s.t1max == 0.1 and s.delay_bounds_source == "controller.slave.delay_bounds"


def test_no_bounds_is_an_ideal_channel(cfg, model):
    law = build_law(cfg.data["controller"], model, "master")
    assert (law.t1max, law.t2max, law.delay_bounds_source, law.link_timeout_s) == (0.0, 0.0, None, None)


@pytest.mark.parametrize("bad", [[math.inf, 0.1], [-0.1, 0.1], "x"])
def test_a_stated_bound_must_be_finite_and_names_its_key(cfg, model, bad):
    spec = {**cfg.data["controller"], "delay_bounds": bad}
    with pytest.raises(ConfigError) as e:
        build_law(spec, model, "master", delay_bounds=Link.from_spec(NORMAL, 0).stability_bounds(warn=False))
    assert e.value.key == "controller.delay_bounds"


def test_parse_delay_bounds_reads_stability_bounds():
    link = Link.from_spec({"forward": NORMAL, "backward": {"delay": [0.04, 0.2]}}, 0)
    t1, t2 = parse_delay_bounds(link.stability_bounds(warn=False))
    assert t1 == pytest.approx(Q999, rel=1e-12) and t2 == 0.2
