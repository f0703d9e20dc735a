"""build_channel / validate_channel_spec / Link from config dicts: every type, shorthand forms,
every validation error naming its dotted key, independent deterministic directions."""

import math

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.network import (BernoulliLoss, ConstantDelay, GilbertElliottLoss, Link,
                                 NormalDelay, Packet, TraceDelay, UniformDelay, build_channel,
                                 validate_channel_spec)


def test_build_from_the_brief_example():
    spec = {"delay": {"type": "uniform", "min": 0.04, "max": 0.2},
            "loss": {"type": "bernoulli", "p": 0.01}, "duplicate_prob": 0, "reorder": False}
    ch = build_channel(spec, 0)
    assert isinstance(ch.delay_model, UniformDelay) and ch.delay_bounds == (0.04, 0.2)
    assert isinstance(ch.loss_model, BernoulliLoss) and ch.loss_model.p == 0.01
    assert ch.duplicate_prob == 0.0 and ch.reorder is False


@pytest.mark.parametrize("delay, cls, bounds", [
    (None, ConstantDelay, (0.0, 0.0)),
    (0.1, ConstantDelay, (0.1, 0.1)),
    ([0.05, 0.35], UniformDelay, (0.05, 0.35)),
    ({"type": "constant", "value": 0.2}, ConstantDelay, (0.2, 0.2)),
    ({"type": "uniform", "min": 0.1, "max": 1.0, "hold_s": 0.05}, UniformDelay, (0.1, 1.0)),
    ({"type": "normal", "mean": 0.1, "jitter_std": 0.01}, NormalDelay, (0.0, math.inf)),
    ({"type": "normal", "mean": 0.1, "jitter_std": 0.01, "min": 0.05, "truncate": "resample"},
     NormalDelay, (0.05, math.inf)),
    ({"type": "trace", "times": [0, 1], "delays": [0.1, 0.3], "interpolation": "linear"},
     TraceDelay, (0.1, 0.3)),
])
def test_every_delay_form(delay, cls, bounds):
    ch = build_channel({"delay": delay}, 1)
    assert type(ch.delay_model) is cls and ch.delay_bounds == bounds
    # the normalized spec builds the same model again
    full = validate_channel_spec({"delay": delay})
    again = build_channel(full, 1)
    assert again.delay_model.spec() == ch.delay_model.spec()


@pytest.mark.parametrize("loss, cls", [
    (None, type(None)),
    ({"type": "none"}, type(None)),
    ({"type": "bernoulli", "p": 0.2}, BernoulliLoss),
    ({"type": "gilbert_elliott", "p_gb": 0.01, "p_bg": 0.3}, GilbertElliottLoss),
    ({"type": "gilbert_elliott", "p_gb": 0.01, "p_bg": 0.3, "loss_good": 0.001, "loss_bad": 0.5,
      "initial": "bad"}, GilbertElliottLoss),
])
def test_every_loss_form(loss, cls):
    ch = build_channel({"delay": 0.0, "loss": loss}, 1)
    assert type(ch.loss_model) is cls


def test_none_is_an_ideal_channel():
    ch = build_channel(None, 0)
    ch.send(Packet(0, 0.5))
    assert [p.seq for p in ch.receive(0.5)] == [0]
    assert validate_channel_spec(None) == {"delay": {"type": "constant", "value": 0.0},
                                           "loss": None, "duplicate_prob": 0.0,
                                           "reorder": False, "record": False}


def test_trace_file_relative_to_base_dir(tmp_path):
    (tmp_path / "traces").mkdir()
    TraceDelay([0.0, 1.0, 2.0], [0.05, 0.15, 0.1]).to_file(tmp_path / "traces" / "wan.csv")
    ch = build_channel({"delay": {"type": "trace", "file": "traces/wan.csv"}}, 0,
                       base_dir=tmp_path)
    assert ch.delay_bounds == (0.05, 0.15)
    ch.send(Packet(0, 1.5))
    assert ch.next_arrival() == pytest.approx(1.65)
    with pytest.raises(ConfigError) as err:
        build_channel({"delay": {"type": "trace", "file": "traces/wan.csv"}}, 0,
                      key="scenario.channel", base_dir=tmp_path / "elsewhere")
    assert err.value.key == "scenario.channel.delay.file"


BAD = [
    # (spec, key, fragment of the message)
    ({"delay": {"type": "gamma", "k": 2}}, "channel.delay.type", "unknown delay type"),
    ({"delay": {"min": 0.1, "max": 0.2}}, "channel.delay.type", "missing"),
    ({"delay": {"type": "uniform", "min": 0.1, "max": 0.2, "mode": 1}}, "channel.delay.mode",
     "unknown key"),
    ({"delay": {"type": "uniform", "min": 0.1}}, "channel.delay.max", "missing"),
    ({"delay": {"type": "uniform", "min": -0.1, "max": 0.2}}, "channel.delay.min", "negative"),
    ({"delay": {"type": "uniform", "min": 0.3, "max": 0.2}}, "channel.delay.min", "upper bound"),
    ({"delay": {"type": "uniform", "min": "fast", "max": 0.2}}, "channel.delay.min", "number"),
    ({"delay": {"type": "constant", "value": -1}}, "channel.delay.value", "negative"),
    ({"delay": -0.01}, "channel.delay", "negative"),
    ({"delay": [0.2, 0.1]}, "channel.delay.0", "upper bound"),
    ({"delay": [0.1, -0.2]}, "channel.delay.1", "negative"),
    ({"delay": [0.1, 0.2, 0.3]}, "channel.delay", "two values"),
    ({"delay": True}, "channel.delay", "mapping"),
    ({"delay": {"type": "normal", "mean": 0.1, "jitter_std": -0.01}}, "channel.delay.jitter_std",
     "negative"),
    ({"delay": {"type": "normal", "mean": 0.1, "jitter_std": 0.01, "truncate": "x"}},
     "channel.delay.truncate", "one of"),
    ({"delay": {"type": "trace"}}, "channel.delay", "either file or times"),
    ({"delay": {"type": "trace", "times": [0, 1]}}, "channel.delay.delays", "missing"),
    ({"delay": {"type": "trace", "times": [1, 0], "delays": [0, 0]}}, "channel.delay.times",
     "increasing"),
    ({"delay": {"type": "trace", "file": "/nonexistent/x.csv"}}, "channel.delay.file",
     "cannot read"),
    ({"delay": {"type": "trace", "file": 3}}, "channel.delay.file", "path"),
    ({"delay": {"type": "trace", "times": [0], "delays": [0], "repeat": "yes"}},
     "channel.delay.repeat", "true or false"),
    ({"loss": {"type": "bernoulli", "p": 1.5}}, "channel.loss.p", "[0, 1]"),
    ({"loss": {"type": "bernoulli"}}, "channel.loss.p", "missing"),
    ({"loss": {"type": "gilbert_elliott", "p_gb": -0.1, "p_bg": 0.1}}, "channel.loss.p_gb",
     "[0, 1]"),
    ({"loss": {"type": "gilbert_elliott", "p_gb": 0.1, "p_bg": 0.1, "loss_bad": 2}},
     "channel.loss.loss_bad", "[0, 1]"),
    ({"loss": {"type": "gilbert", "p": 0.1}}, "channel.loss.type", "unknown loss type"),
    ({"loss": 0.1}, "channel.loss", "mapping"),
    ({"duplicate_prob": 1.01}, "channel.duplicate_prob", "[0, 1]"),
    ({"duplicate_prob": -0.5}, "channel.duplicate_prob", "[0, 1]"),
    ({"reorder": "no"}, "channel.reorder", "true or false"),
    ({"jitter": 0.1}, "channel.jitter", "unknown key"),
    ([0.1, 0.2], "channel", "mapping"),
]


@pytest.mark.parametrize("spec, key, fragment", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_every_validation_error_names_its_key(spec, key, fragment):
    for fn in (lambda: validate_channel_spec(spec), lambda: build_channel(spec, 0)):
        with pytest.raises(ConfigError) as err:
            fn()
        assert err.value.key == key
        assert str(err.value).startswith(key + ":")
        assert fragment in str(err.value)
        assert isinstance(err.value, ValueError)


def test_error_shows_the_value():
    with pytest.raises(ConfigError) as err:
        build_channel({"loss": {"type": "bernoulli", "p": 1.5}}, 0, key="scenario.channel.forward")
    assert err.value.key == "scenario.channel.forward.loss.p" and err.value.value == 1.5
    assert "1.5" in str(err.value)


# ---------------------------------------------------------------- Link
THESIS = {"delay": {"type": "uniform", "min": 0.04, "max": 0.2}}


def _trace(ch, n=3000):
    out = []
    for k in range(n + 300):
        t = round(k * 1e-3, 12)
        if k < n:
            ch.send(Packet(k, t), t)
        out += [(k, p.seq) for p in ch.receive(t)]
    return out


def test_link_directions_are_independent_and_deterministic():
    link = Link(THESIS, None, seed=5)
    assert link.delay_bounds == {"forward": (0.04, 0.2), "backward": (0.04, 0.2)}
    f, b = _trace(link.forward), _trace(link.backward)
    assert f != b                                           # same spec, own streams
    again = Link(THESIS, THESIS, seed=5)
    assert _trace(again.forward) == f and _trace(again.backward) == b
    other = Link(THESIS, seed=6)
    assert _trace(other.forward) != f
    # the documented streams
    from eaob_teleop.network import Channel
    ch = Channel(UniformDelay(0.04, 0.2), rng=np.random.default_rng([5, 1]))
    assert _trace(ch) == b


def test_link_asymmetric_and_stats():
    link = Link({"delay": 0.01}, {"delay": [0.1, 0.3], "loss": {"type": "bernoulli", "p": 0.5}},
                seed=0)
    _trace(link.forward, 1000)
    _trace(link.backward, 1000)
    s = link.stats()
    assert s["forward"]["delay_max"] == pytest.approx(0.01) and s["forward"]["dropped"] == 0
    assert s["backward"]["delay_min"] >= 0.1 and 400 < s["backward"]["dropped"] < 600
    assert link.delay_bounds["backward"] == (0.1, 0.3)


def test_link_from_spec_forms():
    sym = Link.from_spec(THESIS, seed=1)
    assert sym.forward.delay_bounds == sym.backward.delay_bounds == (0.04, 0.2)
    asym = Link.from_spec({"forward": {"delay": 0.05}, "backward": THESIS}, seed=1)
    assert asym.forward.delay_bounds == (0.05, 0.05) and asym.backward.delay_bounds == (0.04, 0.2)
    only = Link.from_spec({"forward": {"delay": 0.05}}, seed=1)
    assert only.backward.delay_bounds == (0.05, 0.05)


@pytest.mark.parametrize("make, key", [
    (lambda: Link(THESIS, {"delay": [0.3, 0.1]}, seed=0), "channel.backward.delay.0"),
    (lambda: Link({"delay": {"type": "x"}}, THESIS, seed=0), "channel.forward.delay.type"),
    (lambda: Link(THESIS, seed=-1), "channel.seed"),
    (lambda: Link(THESIS, seed=1.5), "channel.seed"),
    (lambda: Link.from_spec({"forward": THESIS, "sideways": THESIS}), "channel.sideways"),
    (lambda: Link.from_spec({"forward": {"loss": {"type": "bernoulli", "p": 2}}},
                            key="scenario.channel"), "scenario.channel.forward.loss.p"),
])
def test_link_errors_name_the_direction(make, key):
    with pytest.raises(ConfigError) as err:
        make()
    assert err.value.key == key
