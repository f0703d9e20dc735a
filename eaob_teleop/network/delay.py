"""One-way delay models: ``sample(t) -> float >= 0``, the delay in s of a packet sent at ``t``.

The stochastic models draw only from their ``rng`` (a ``numpy.random.Generator``). A
:class:`~eaob_teleop.network.channel.Channel` rebinds a copy of the model it is given to its own
seeded stream (:meth:`DelayModel.bound`), so a channel's delays depend only on the channel's seed;
the ``rng`` argument of the constructors is for using a model on its own.

- :class:`ConstantDelay` ``d``.
- :class:`UniformDelay` uniform in ``[a, b]``, independent per packet: the thesis' time-varying
  delays "random, between the bounds" (4.5.4: [0.05, 0.35] s and [0.1, 1.0] s; 5.4.3: uniform in
  [0.04, 0.2] s, forward and backward).
- :class:`NormalDelay` ``mean + jitter_std * N(0, 1)``, truncated at ``min`` (clipped by default,
  or resampled for a truncated normal distribution).
- :class:`TraceDelay` a recorded delay trace ``(time, delay)``, piecewise constant (the value of
  the last sample at or before ``t``) or linearly interpolated, held flat outside its span (or
  repeated periodically).

Every model has ``quantile(p)``, the p-quantile of one draw (the marginal distribution of
``sample(t)``; a held model has the same marginal), and ``bounds``. The delayed laws' stability
conditions need an upper bound ``t_max``: :meth:`DelayModel.stability_bound` gives the model's
sure upper bound where it is finite, else (an unbounded normal delay) its ``bound_quantile``
point (default :data:`DEFAULT_BOUND_QUANTILE`, 0.999; ``delay.bound_quantile`` in a channel spec,
0.5 < q < 1), and says which.

``hold_s > 0`` (uniform, normal) keeps one draw for every send time in the window
``[k hold_s, (k+1) hold_s)`` (boundaries with a 1e-9 relative tolerance, so that ``t = 0.3``
opens the fourth 0.1 s window despite float rounding): a delay that is piecewise constant in time rather than independent
per packet (a correlated network; also the "variable transport delay" reading of a delay T(t)).
"""

from __future__ import annotations

import bisect
import copy
import math
import os
from pathlib import Path
from statistics import NormalDist

import numpy as np

from ..errors import ConfigError
from ._checks import choice, number
from ._random import StandardNormal, Uniform01, as_generator

__all__ = ["DelayModel", "ConstantDelay", "UniformDelay", "NormalDelay", "TraceDelay",
           "DEFAULT_BOUND_QUANTILE", "check_bound_quantile"]

#: the quantile an unbounded delay's stability bound is taken at unless its spec says otherwise
DEFAULT_BOUND_QUANTILE = 0.999

_STD_NORMAL = NormalDist()


def check_bound_quantile(key: str, v) -> float:
    """A stability-bound quantile: a number with 0.5 < q < 1 (the median or less is no bound;
    1 is the unbounded distribution's infinite maximum)."""
    q = number(key, v)
    if not 0.5 < q < 1.0:
        raise ConfigError(key, "must be a quantile with 0.5 < q < 1 (e.g. 0.999: the 99.9 % point)", v)
    return q


def _probability_arg(p) -> float:
    x = number("p", p)
    if not 0.0 <= x <= 1.0:
        raise ConfigError("p", "a quantile's probability must be in [0, 1]", p)
    return x


class DelayModel:
    """Base of the delay models.

    Attributes:
        rng: the Generator the model draws from (None for deterministic models).
        stochastic: whether :meth:`sample` draws random numbers.
    """

    stochastic = True
    #: the quantile :meth:`stability_bound` takes when the model is unbounded
    bound_quantile: float = DEFAULT_BOUND_QUANTILE

    def __init__(self, rng=None) -> None:
        self._bind(as_generator(rng) if self.stochastic else None)

    def _bind(self, rng: np.random.Generator | None) -> None:
        self.rng = rng

    def bound(self, rng: np.random.Generator) -> DelayModel:
        """A copy of this model drawing from ``rng`` (this model is left unchanged)."""
        other = copy.copy(self)
        if self.stochastic:
            other._bind(as_generator(rng))
        return other

    def sample(self, t: float) -> float:
        """The delay in s (>= 0) of a packet sent at time ``t`` (s)."""
        raise NotImplementedError

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lo, hi)`` with ``lo <= sample(t) <= hi`` for every t (``hi`` may be inf): the
        ``t_max`` the delayed laws' stability conditions take (see :meth:`stability_bound`)."""
        raise NotImplementedError

    def quantile(self, p: float) -> float:
        """The ``p``-quantile (s) of one draw, ``inf{x: P(delay <= x) >= p}`` for p in [0, 1]:
        ``quantile(0)`` is the lower bound, ``quantile(1)`` the upper one (may be inf).

        Raises:
            ConfigError: ``p`` outside [0, 1] or not a number (key ``p``).
        """
        raise NotImplementedError

    def stability_bound(self) -> tuple[float, float | None]:
        """``(t_max, q)``: the upper delay bound the delayed laws' stability conditions take.
        Where the model's upper bound (``bounds[1]``) is finite it is that bound and ``q`` is
        None (a sure bound); for an unbounded model it is ``quantile(q)`` at the model's
        ``bound_quantile`` ``q`` (a probabilistic bound: a draw exceeds it with probability 1 - q)."""
        hi = self.bounds[1]
        if math.isfinite(hi):
            return hi, None
        q = self.bound_quantile
        return self.quantile(q), q

    def spec(self) -> dict:
        """The config dict that :func:`~eaob_teleop.network.channel.build_channel` accepts."""
        raise NotImplementedError

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.spec().items() if k != "type")
        return f"{type(self).__name__}({args})"


class ConstantDelay(DelayModel):
    """A fixed delay ``d`` s (>= 0)."""

    stochastic = False

    def __init__(self, d: float) -> None:
        self.d = number("d", d, minimum=0.0)
        super().__init__()

    def sample(self, t: float) -> float:
        return self.d

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.d, self.d)

    def quantile(self, p: float) -> float:
        _probability_arg(p)
        return self.d

    def spec(self) -> dict:
        return {"type": "constant", "value": self.d}


class _Held(DelayModel):
    """Shared sample-and-hold logic: redraw at most once per ``hold_s`` window of send time."""

    def __init__(self, hold_s: float, rng) -> None:
        self.hold_s = number("hold_s", hold_s, minimum=0.0)
        super().__init__(rng)

    def _bind(self, rng) -> None:
        super()._bind(rng)
        self._window = None
        self._held = 0.0

    def sample(self, t: float) -> float:
        if self.hold_s <= 0.0:
            return self._draw()
        w = math.floor(t / self.hold_s + 1e-9)  # 1e-9 window: 0.3 / 0.1 = 2.9999999999999996
        if w != self._window:
            self._window = w
            self._held = self._draw()
        return self._held

    def _draw(self) -> float:
        raise NotImplementedError


class UniformDelay(_Held):
    """Delay uniform in ``[a, b]`` s, independent per packet (or per ``hold_s`` window).

    Args:
        a: lower bound, s (>= 0).
        b: upper bound, s (>= a).
        hold_s: 0 (default) draws per packet; > 0 holds one draw per window of send time.
        rng: Generator or seed, for use outside a channel.

    Raises:
        ConfigError: negative or non-finite bound, ``a > b``, negative ``hold_s``.
    """

    def __init__(self, a: float, b: float, *, hold_s: float = 0.0, rng=None) -> None:
        self.a = number("a", a, minimum=0.0)
        self.b = number("b", b, minimum=0.0)
        if self.a > self.b:
            raise ConfigError("a", f"lower bound exceeds the upper bound {self.b:g}", a)
        super().__init__(hold_s, rng)

    def _bind(self, rng) -> None:
        super()._bind(rng)
        self._u = Uniform01(rng) if rng is not None else None

    def _draw(self) -> float:
        return self.a + (self.b - self.a) * self._u()

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.a, self.b)

    def quantile(self, p: float) -> float:
        """``a + p (b - a)``."""
        return self.a + _probability_arg(p) * (self.b - self.a)

    @property
    def mean(self) -> float:
        return 0.5 * (self.a + self.b)

    def spec(self) -> dict:
        return {"type": "uniform", "min": self.a, "max": self.b, "hold_s": self.hold_s}


class NormalDelay(_Held):
    """Delay ``mean + jitter_std * N(0, 1)``, truncated at ``min``.

    Args:
        mean: mean delay before truncation, s (>= 0).
        jitter_std: standard deviation, s (>= 0).
        min: truncation point, s (>= 0, default 0: a delay is never negative).
        truncate: ``"clip"`` (default) returns ``max(min, x)`` (a point mass at ``min``, what
            netem does with negative jitter); ``"resample"`` redraws until ``x >= min`` (the
            truncated normal distribution; refused if P(x >= min) < 1e-3).
        hold_s: 0 (default) draws per packet; > 0 holds one draw per window of send time.
        bound_quantile: with ``jitter_std > 0`` the delay has no upper bound; the delayed laws'
            stability conditions then take this quantile as ``t_max`` (0.5 < q < 1, default
            :data:`DEFAULT_BOUND_QUANTILE` = 0.999, :meth:`DelayModel.stability_bound`).
        rng: Generator or seed, for use outside a channel.

    Raises:
        ConfigError: negative or non-finite argument, unknown ``truncate``, ``resample`` with
            ``min`` too far above the mean, ``bound_quantile`` not in (0.5, 1).
    """

    def __init__(self, mean: float, jitter_std: float, min: float = 0.0, *,  # noqa: A002
                 truncate: str = "clip", hold_s: float = 0.0,
                 bound_quantile: float = DEFAULT_BOUND_QUANTILE, rng=None) -> None:
        self.bound_quantile = check_bound_quantile("bound_quantile", bound_quantile)
        self.mean_raw = number("mean", mean, minimum=0.0)
        self.jitter_std = number("jitter_std", jitter_std, minimum=0.0)
        self.min = number("min", min, minimum=0.0)
        self.truncate = choice("truncate", truncate, ("clip", "resample"))
        if self.truncate == "resample":
            if self.jitter_std == 0.0:
                if self.mean_raw < self.min:
                    raise ConfigError("min", f"above the mean {self.mean_raw:g} with zero jitter: "
                                      "nothing to resample", min)
            else:
                z = (self.min - self.mean_raw) / self.jitter_std
                if 0.5 * math.erfc(z / math.sqrt(2.0)) < 1e-3:
                    raise ConfigError("min", f"{z:.2f} standard deviations above the mean: "
                                      "P(delay >= min) < 1e-3, use truncate: clip", min)
        super().__init__(hold_s, rng)

    def _bind(self, rng) -> None:
        super()._bind(rng)
        self._z = StandardNormal(rng) if rng is not None else None

    def _draw(self) -> float:
        x = self.mean_raw + self.jitter_std * self._z()
        if x >= self.min:
            return x
        if self.truncate == "clip":
            return self.min
        while x < self.min:
            x = self.mean_raw + self.jitter_std * self._z()
        return x

    @property
    def bounds(self) -> tuple[float, float]:
        if self.jitter_std == 0.0:
            m = max(self.mean_raw, self.min)
            return (m, m)
        return (self.min, math.inf)

    def quantile(self, p: float) -> float:
        """The quantile of the truncated distribution. ``clip``: ``max(min, mean + jitter_std
        z_p)`` with ``z_p`` the standard normal p-quantile (the point mass at ``min`` holds
        every p up to P(x < min)); ``resample``: the truncated normal's, ``mean + jitter_std
        z_u`` with ``u = F(min) + p (1 - F(min))`` (computed from the upper tail, so p near 1
        keeps its precision). ``quantile(1)`` is inf (unless ``jitter_std`` is 0)."""
        p = _probability_arg(p)
        if self.jitter_std == 0.0:
            return max(self.mean_raw, self.min)
        if p >= 1.0:
            return math.inf
        if p <= 0.0:
            return self.min
        tail = 1.0 - p                              # P(delay > x) wanted
        if self.truncate == "resample":
            z0 = (self.min - self.mean_raw) / self.jitter_std
            tail *= 0.5 * math.erfc(z0 / math.sqrt(2.0))      # times P(x >= min)
        x = self.mean_raw - self.jitter_std * _STD_NORMAL.inv_cdf(tail)
        return max(self.min, x)

    def spec(self) -> dict:
        return {"type": "normal", "mean": self.mean_raw, "jitter_std": self.jitter_std,
                "min": self.min, "truncate": self.truncate, "hold_s": self.hold_s,
                "bound_quantile": self.bound_quantile}


class TraceDelay(DelayModel):
    """A delay trace: ``delays[i]`` (s) at send times ``times[i]`` (s, strictly increasing).

    Args:
        times: sample times, s, strictly increasing, at least one.
        delays: delays at those times, s, >= 0, same length.
        interpolation: ``"previous"`` (default; piecewise constant: the delay of the last sample
            at or before ``t``) or ``"linear"`` (linear between samples).
        repeat: False (default) holds the first / last value before / after the trace; True
            repeats the trace with period ``times[-1] - times[0]`` (``t`` is wrapped into
            ``[times[0], times[-1])``).

    Raises:
        ConfigError: empty or mismatched arrays, non-finite values, times not increasing,
            negative delays, unknown interpolation, ``repeat`` with a single sample.
    """

    stochastic = False

    def __init__(self, times, delays, *, interpolation: str = "previous", repeat: bool = False,
                 source: str | None = None) -> None:
        t = _float_array("times", times)
        d = _float_array("delays", delays)
        if t.size == 0:
            raise ConfigError("times", "empty trace", times)
        if t.shape != d.shape:
            raise ConfigError("delays", f"expected {t.size} values like times, got {d.size}", delays)
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ConfigError("times", f"not strictly increasing at index {i} "
                              f"({t[i - 1]:g} then {t[i]:g})", times)
        neg = np.flatnonzero(d < 0)
        if neg.size:
            raise ConfigError("delays", f"negative delay {d[neg[0]]:g} at index {int(neg[0])}", delays)
        self.interpolation = choice("interpolation", interpolation, ("previous", "linear"))
        self.repeat = bool(repeat)
        if self.repeat and t.size < 2:
            raise ConfigError("repeat", "a periodic trace needs at least two samples", repeat)
        self.times = t
        self.delays = d
        self.source = source
        self._t = t.tolist()
        self._d = d.tolist()
        self._t0, self._t1 = self._t[0], self._t[-1]
        super().__init__()

    @classmethod
    def from_file(cls, path: str | os.PathLike, *, interpolation: str = "previous",
                  repeat: bool = False) -> TraceDelay:
        """Read a two-column ``time delay`` text file (both in s).

        Columns are separated by whitespace and / or a comma (CSV); ``#`` starts a comment; blank
        lines are skipped; a first non-comment line that is not numeric (``time,delay``) is taken
        as a header.

        Raises:
            ConfigError: unreadable file or malformed line (key ``file``, the message names the
                line), or any error of the constructor.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ConfigError("file", f"cannot read trace: {exc.strerror or exc}", str(path)) from None
        times, delays = [], []
        seen_data = False
        for lineno, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].replace(",", " ").strip()
            if not line:
                continue
            parts = line.split()
            try:
                values = [float(p) for p in parts]
            except ValueError:
                if not seen_data and not times:
                    seen_data = True  # header line
                    continue
                raise ConfigError("file", f"{path} line {lineno}: expected two numbers "
                                  "'time delay'", raw.strip()) from None
            seen_data = True
            if len(values) != 2:
                raise ConfigError("file", f"{path} line {lineno}: expected two columns, "
                                  f"got {len(values)}", raw.strip())
            times.append(values[0])
            delays.append(values[1])
        if not times:
            raise ConfigError("file", "trace file has no data lines", str(path))
        return cls(times, delays, interpolation=interpolation, repeat=repeat, source=str(path))

    def to_file(self, path: str | os.PathLike) -> None:
        """Write the trace as ``time,delay`` CSV (with a header) that :meth:`from_file` reads back
        exactly (17 significant digits)."""
        lines = ["# eaob_teleop delay trace: send time [s], one-way delay [s]", "time,delay"]
        lines += [f"{t!r},{d!r}" for t, d in zip(self._t, self._d)]
        Path(path).write_text("\n".join(lines) + "\n")

    def sample(self, t: float) -> float:
        tt = self._t
        if self.repeat:
            t = self._t0 + (t - self._t0) % (self._t1 - self._t0)
        elif t <= self._t0:
            return self._d[0]
        elif t >= self._t1:
            return self._d[-1]
        i = bisect.bisect_right(tt, t) - 1  # tt[i] <= t < tt[i + 1]
        if self.interpolation == "previous" or i + 1 >= len(tt):
            return self._d[i]
        t0, t1 = tt[i], tt[i + 1]
        d0, d1 = self._d[i], self._d[i + 1]
        return d0 + (d1 - d0) * (t - t0) / (t1 - t0)

    @property
    def bounds(self) -> tuple[float, float]:
        return (float(self.delays.min()), float(self.delays.max()))

    def quantile(self, p: float) -> float:
        """The empirical p-quantile of the trace's delay samples (each sample counts once,
        whatever time it covers): the smallest recorded delay with at least a fraction p of the
        samples at or below it (``numpy.quantile(..., method="inverted_cdf")``); 0 and 1 give
        the smallest and largest sample."""
        p = _probability_arg(p)
        if p <= 0.0:
            return float(self.delays.min())
        return float(np.quantile(self.delays, p, method="inverted_cdf"))

    def spec(self) -> dict:
        out = {"type": "trace"}
        if self.source is not None:
            out["file"] = self.source
        else:
            out["times"] = list(self._t)
            out["delays"] = list(self._d)
        out["interpolation"] = self.interpolation
        out["repeat"] = self.repeat
        return out

    def __repr__(self) -> str:
        where = f"file={self.source!r}" if self.source else f"{len(self._t)} samples"
        return f"TraceDelay({where}, interpolation={self.interpolation!r}, repeat={self.repeat})"


def _float_array(key: str, v) -> np.ndarray:
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(key, "expected a list of numbers", v) from None
    if arr.ndim != 1:
        raise ConfigError(key, "expected a flat list of numbers", v)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, "non-finite value", v)
    return arr
