"""Delay models: bounds and moments within sampling error, hold windows, trace interpolation and
file round trip, validation naming the argument."""

import math

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.network import ConstantDelay, NormalDelay, TraceDelay, UniformDelay


def _draw(model, n, dt=1e-3):
    return np.array([model.sample(k * dt) for k in range(n)])


def test_constant_delay_is_exact():
    m = ConstantDelay(0.125)
    assert _draw(m, 10).tolist() == [0.125] * 10
    assert m.bounds == (0.125, 0.125)


@pytest.mark.parametrize("a, b", [(0.05, 0.35), (0.04, 0.2), (0.1, 1.0)])
def test_uniform_within_bounds_mean_and_variance_within_sampling_error(a, b):
    n = 20000
    d = _draw(UniformDelay(a, b, rng=7), n)
    assert d.min() >= a and d.max() <= b
    # the range is covered: min and max within 1e-3 of the bounds (P(miss) ~ exp(-20000 * 1e-3 / (b - a)))
    assert d.min() - a < 1e-3 * (b - a) * 10 and b - d.max() < 1e-3 * (b - a) * 10
    sd_mean = (b - a) / math.sqrt(12 * n)
    assert abs(d.mean() - (a + b) / 2) < 4 * sd_mean
    var = (b - a) ** 2 / 12
    # var of the sample variance of U: (mu4 - sigma^4)/n with mu4 = (b-a)^4/80
    sd_var = math.sqrt(((b - a) ** 4 / 80 - var ** 2) / n)
    assert abs(d.var() - var) < 4 * sd_var
    # flat histogram: 10 bins, each within 4 sigma of n/10
    counts, _ = np.histogram(d, bins=10, range=(a, b))
    assert np.all(np.abs(counts - n / 10) < 4 * math.sqrt(n * 0.1 * 0.9))


def test_uniform_degenerate_and_seeded():
    assert _draw(UniformDelay(0.1, 0.1, rng=0), 5).tolist() == [0.1] * 5
    a = _draw(UniformDelay(0.0, 1.0, rng=3), 100)
    b = _draw(UniformDelay(0.0, 1.0, rng=3), 100)
    c = _draw(UniformDelay(0.0, 1.0, rng=4), 100)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_hold_keeps_one_draw_per_window():
    m = UniformDelay(0.04, 0.2, hold_s=0.1, rng=1)
    t = np.arange(0, 2000) * 1e-3           # 2 s at 1 kHz: 20 windows of 0.1 s
    d = np.array([m.sample(x) for x in t])
    windows = np.floor(t / 0.1 + 1e-9).astype(int)
    for w in range(20):
        vals = np.unique(d[windows == w])
        assert vals.size == 1
    assert np.unique(d).size == 20
    assert np.all((d >= 0.04) & (d <= 0.2))


def test_normal_clip_point_mass_at_min():
    mean, std, lo = 0.1, 0.05, 0.05
    n = 40000
    d = _draw(NormalDelay(mean, std, lo, rng=2), n)
    assert d.min() == lo
    frac = np.mean(d == lo)
    p = 0.5 * math.erfc(-(lo - mean) / std / math.sqrt(2))   # Phi(-1) = 0.1587
    assert abs(frac - p) < 4 * math.sqrt(p * (1 - p) / n)
    above = d[d > lo]
    assert np.all(above > lo)


def test_normal_resample_is_the_truncated_normal():
    mean, std, lo = 0.1, 0.05, 0.05
    n = 40000
    d = _draw(NormalDelay(mean, std, lo, truncate="resample", rng=5), n)
    assert d.min() >= lo
    alpha = (lo - mean) / std
    phi = math.exp(-alpha ** 2 / 2) / math.sqrt(2 * math.pi)
    Z = 0.5 * math.erfc(alpha / math.sqrt(2))
    mu_t = mean + std * phi / Z                                     # truncated-normal mean
    var_t = std ** 2 * (1 + alpha * phi / Z - (phi / Z) ** 2)
    assert abs(d.mean() - mu_t) < 4 * math.sqrt(var_t / n)
    assert d.std() == pytest.approx(math.sqrt(var_t), rel=0.03)


def test_normal_without_truncation_has_its_moments():
    n = 40000
    d = _draw(NormalDelay(0.5, 0.02, rng=9), n)   # min 0 is 25 sigma away
    assert abs(d.mean() - 0.5) < 4 * 0.02 / math.sqrt(n)
    assert d.std() == pytest.approx(0.02, rel=0.03)
    assert NormalDelay(0.5, 0.02).bounds == (0.0, math.inf)


def test_trace_previous_and_linear():
    times, delays = [0.0, 1.0, 2.0, 4.0], [0.1, 0.3, 0.2, 0.6]
    prev = TraceDelay(times, delays)
    lin = TraceDelay(times, delays, interpolation="linear")
    assert prev.sample(-1.0) == 0.1 and lin.sample(-1.0) == 0.1       # before: first value
    assert prev.sample(9.0) == 0.6 and lin.sample(9.0) == 0.6         # after: last value
    assert prev.sample(1.0) == 0.3 and prev.sample(1.999) == 0.3 and prev.sample(2.0) == 0.2
    assert lin.sample(0.5) == pytest.approx(0.2)
    assert lin.sample(3.0) == pytest.approx(0.4)
    assert lin.sample(2.0) == pytest.approx(0.2)
    assert prev.bounds == (0.1, 0.6)


def test_trace_repeat_wraps_with_its_period():
    m = TraceDelay([0.0, 1.0, 2.0], [0.1, 0.2, 0.3], repeat=True)   # period 2 s
    assert m.sample(0.5) == 0.1 and m.sample(2.5) == 0.1 and m.sample(5.2) == 0.2
    assert m.sample(-0.5) == 0.2                                    # -0.5 -> 1.5


def test_trace_file_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(1e-3, 0.1, 200))
    delays = rng.uniform(0.0, 0.5, 200)
    m = TraceDelay(times, delays, interpolation="linear")
    path = tmp_path / "trace.csv"
    m.to_file(path)
    back = TraceDelay.from_file(path, interpolation="linear")
    assert np.array_equal(back.times, times) and np.array_equal(back.delays, delays)
    probe = rng.uniform(times[0] - 1, times[-1] + 1, 500)
    assert [back.sample(t) for t in probe] == [m.sample(t) for t in probe]
    assert back.spec()["file"] == str(path)


def test_trace_file_whitespace_comments_and_header(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("# recorded\ntime delay\n0 0.05  # first\n\n0.5\t0.07\n1.0, 0.09\n")
    m = TraceDelay.from_file(path)
    assert m.times.tolist() == [0.0, 0.5, 1.0] and m.delays.tolist() == [0.05, 0.07, 0.09]


@pytest.mark.parametrize("text, needle", [
    ("0 0.1\n1 x\n", "line 2"),
    ("0 0.1 3\n", "two columns"),
    ("# only a comment\n", "no data"),
])
def test_trace_file_errors_name_file_and_line(tmp_path, text, needle):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        TraceDelay.from_file(path)
    assert err.value.key == "file" and needle in str(err.value)


def test_trace_missing_file_names_key(tmp_path):
    with pytest.raises(ConfigError) as err:
        TraceDelay.from_file(tmp_path / "nope.csv")
    assert err.value.key == "file" and "nope.csv" in str(err.value)


@pytest.mark.parametrize("make, key", [
    (lambda: ConstantDelay(-0.1), "d"),
    (lambda: ConstantDelay(float("nan")), "d"),
    (lambda: UniformDelay(-0.01, 0.2), "a"),
    (lambda: UniformDelay(0.3, 0.2), "a"),
    (lambda: UniformDelay(0.1, 0.2, hold_s=-1), "hold_s"),
    (lambda: NormalDelay(0.1, -0.01), "jitter_std"),
    (lambda: NormalDelay(0.1, 0.01, truncate="fold"), "truncate"),
    (lambda: NormalDelay(0.1, 0.01, 0.2, truncate="resample"), "min"),
    (lambda: TraceDelay([0, 1, 1], [0.1, 0.1, 0.1]), "times"),
    (lambda: TraceDelay([0, 1], [0.1, -0.1]), "delays"),
    (lambda: TraceDelay([0, 1], [0.1]), "delays"),
    (lambda: TraceDelay([], []), "times"),
    (lambda: TraceDelay([0, 1], [0.1, 0.1], interpolation="cubic"), "interpolation"),
    (lambda: TraceDelay([0], [0.1], repeat=True), "repeat"),
])
def test_model_validation_names_the_argument(make, key):
    with pytest.raises(ConfigError) as err:
        make()
    assert err.value.key == key
    assert str(err.value).startswith(key + ":")
