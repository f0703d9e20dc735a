"""A one-way packet channel with seeded delay, loss and duplication, and a two-way :class:`Link`.

``send(packet, t)`` at send time ``t`` schedules the packet at ``arrival = t + delay``;
``receive(t)`` returns every packet with ``arrival <= t`` (in arrival order) that it has not
returned yet; ``latest(t)`` gives the newest packet delivered so far (highest ``seq``) with its age
``t - send_time``, which is what a delayed control law reads.

Delivery order:

- FIFO (default, ``reorder=False``): a packet never overtakes an older one. The arrival time is
  ``arrival_k = max(t_k + d_k, arrival_{k-1})``, so arrival times are non-decreasing and the
  delay a packet sees is ``>= d_k``; it stays within the delay model's bounds ``[a, b]`` (the held
  packet arrives at ``t_j + d_j <= t_j + b < t_k + b``). With delays independent per packet
  at a high packet rate this pushes the delays a FIFO receiver sees toward the upper bound
  (Findings).
- ``reorder=True``: each packet arrives at ``t_k + d_k``; younger packets may overtake older
  ones (counted in :attr:`ChannelStats.reordered`), and ``latest()`` then sees the youngest packet
  that got through, close to the lower bound.

Randomness: the channel's Generator is split (``Generator.spawn``) into independent streams for
the delays, the losses, the duplicate decisions and the duplicates' delays, and the delay of
every sent packet is drawn whether or not it is lost. So the k-th packet's delay depends only on
the seed and k (turning loss or duplication on does not change the other delays), and the same
seed and the same calls give the identical delivery sequence.

Cost per packet is O(1) (FIFO: a deque) or O(log n in flight) (reorder: a heap); the random
numbers are drawn in blocks.

Findings: docs/findings/network.md#channel
"""

from __future__ import annotations

import heapq
import logging
import math
import os
from collections import deque
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ._checks import boolean, join, mapping, number, probability
from ._random import Uniform01, as_generator
from .delay import (DEFAULT_BOUND_QUANTILE, ConstantDelay, DelayModel, NormalDelay, TraceDelay,
                    UniformDelay)
from .loss import BernoulliLoss, GilbertElliottLoss, LossModel
from .packet import Packet

__all__ = ["Channel", "ChannelStats", "Link", "build_channel", "validate_channel_spec",
           "DELAY_TYPES", "LOSS_TYPES"]

DELAY_TYPES = ("constant", "uniform", "normal", "trace")
#: the delay types without an upper bound (their stability bound is a quantile, ``bound_quantile``)
UNBOUNDED_DELAY_TYPES = ("normal",)
#: the logger of the one warning a Link gives when a stability bound is a quantile
LOGGER_NAME = "eaob_teleop.network"
logger = logging.getLogger(LOGGER_NAME)
LOSS_TYPES = ("none", "bernoulli", "gilbert_elliott")


@dataclass(frozen=True)
class ChannelStats:
    """A snapshot of a channel's counters.

    Attributes:
        sent: packets given to ``send``.
        delivered: deliveries, duplicates included.
        delivered_unique: sent packets delivered at least once.
        dropped: packets lost.
        duplicated: duplicate copies made (each delivered in addition to its original).
        reordered: unique deliveries of a packet sent before one already delivered (overtaken).
        in_flight: sent packets neither lost nor delivered yet; always
            ``sent == delivered_unique + dropped + in_flight``.
        queued: copies waiting in the channel (in flight, duplicates included).
        delay_min, delay_mean, delay_max, delay_last: ``arrival - send time`` (s) over every
            delivery so far (FIFO holding included); None before the first delivery.
    """

    sent: int
    delivered: int
    delivered_unique: int
    dropped: int
    duplicated: int
    reordered: int
    in_flight: int
    queued: int
    delay_min: float | None
    delay_mean: float | None
    delay_max: float | None
    delay_last: float | None

    @property
    def loss_rate(self) -> float:
        """``dropped / sent`` (0 before the first packet)."""
        return self.dropped / self.sent if self.sent else 0.0

    def as_dict(self) -> dict:
        """Plain JSON-ready dict of every field plus ``loss_rate``."""
        out = asdict(self)
        out["loss_rate"] = self.loss_rate
        return out


class Channel:
    """One direction of a network link.

    Args:
        delay_model: a :class:`~eaob_teleop.network.delay.DelayModel`; the channel uses a copy
            bound to its own stream.
        loss_model: a :class:`~eaob_teleop.network.loss.LossModel` or None (no loss).
        duplicate_prob: probability in [0, 1] that a packet that gets through is also delivered a
            second time (with its own delay); the receiver may drop the copy by ``seq``.
        reorder: False (default) keeps FIFO order; True lets packets overtake.
        rng: ``numpy.random.Generator`` or a seed for ``default_rng``; None is unseeded (not
            repeatable).
        record: keep a per-delivery log (:meth:`delivery_log`), e.g. for plotting the delays.
        time_tol: a packet arrives at ``receive(t)`` when ``arrival <= t + time_tol`` (default
            1e-9 s), so that a delay of an integer number of periods is not pushed one period late
            by float rounding of ``t + d``.

    Raises:
        ConfigError: ``duplicate_prob`` outside [0, 1], wrong model types.

    Times are floats in s; ``t`` should not decrease between calls (a smaller ``t`` just delivers
    nothing new). The channel never copies packets.
    """

    def __init__(self, delay_model: DelayModel, loss_model: LossModel | None = None,
                 duplicate_prob: float = 0.0, reorder: bool = False, rng=None, *,
                 record: bool = False, time_tol: float = 1e-9) -> None:
        if not isinstance(delay_model, DelayModel):
            raise ConfigError("delay_model", "expected a DelayModel", delay_model)
        if loss_model is not None and not isinstance(loss_model, LossModel):
            raise ConfigError("loss_model", "expected a LossModel or None", loss_model)
        self.duplicate_prob = probability("duplicate_prob", duplicate_prob)
        self.reorder = boolean("reorder", reorder)
        self.record = boolean("record", record)
        self.time_tol = number("time_tol", time_tol, minimum=0.0)
        self.rng = as_generator(rng)
        g_delay, g_loss, g_dup, g_dup_delay = self.rng.spawn(4)
        self.delay_model = delay_model.bound(g_delay)
        self.loss_model = loss_model.bound(g_loss) if loss_model is not None else None
        self._dup_delay = delay_model.bound(g_dup_delay)
        self._dup_u = Uniform01(g_dup)
        # hot-path bindings
        self._sample = self.delay_model.sample
        self._lost = self.loss_model.lost if self.loss_model is not None else None
        self._dup_sample = self._dup_delay.sample
        self._queue: deque | list = [] if self.reorder else deque()
        self._advance = self._advance_heap if self.reorder else self._advance_fifo
        self._last_arrival = -math.inf
        self._order = 0          # copies scheduled (heap tie-break: FIFO among equal arrivals)
        self._twins: dict[int, None] = {}   # index of duplicated packets not yet delivered once
        self._inbox: list[Packet] = []
        self._latest: Packet | None = None
        self._latest_seq = -math.inf
        self._max_index = -1
        self._sent = self._delivered = self._unique = self._dropped = 0
        self._duplicated = self._reordered = 0
        self._d_sum = 0.0
        self._d_min = math.inf
        self._d_max = -math.inf
        self._d_last: float | None = None
        self._log: list[tuple[int, int, float, float]] = []

    # ------------------------------------------------------------------ sending / receiving
    def send(self, packet: Packet, t: float | None = None) -> bool:
        """Hand ``packet`` to the channel at send time ``t`` (default ``packet.send_time``).

        Returns:
            False if the packet is lost, True if it is on its way.
        """
        if t is None:
            t = packet.send_time
        index = self._sent
        self._sent = index + 1
        d = self._sample(t)                     # drawn for every packet (common random numbers)
        dup = self.duplicate_prob > 0.0 and self._dup_u() < self.duplicate_prob
        if self._lost is not None and self._lost(t):
            self._dropped += 1
            return False
        arrival = t + d
        if self.reorder:
            q = self._queue
            heapq.heappush(q, (arrival, self._order, t, index, dup, packet))
            self._order += 1
            if dup:
                self._duplicated += 1
                self._twins[index] = None
                heapq.heappush(q, (t + self._dup_sample(t), self._order, t, index, True, packet))
                self._order += 1
        else:
            if arrival < self._last_arrival:
                arrival = self._last_arrival
            self._queue.append((arrival, 0, t, index, dup, packet))
            if dup:
                self._duplicated += 1
                self._twins[index] = None
                a2 = t + self._dup_sample(t)
                if a2 < arrival:
                    a2 = arrival
                self._queue.append((a2, 0, t, index, True, packet))
                arrival = a2
            self._last_arrival = arrival
        return True

    def receive(self, t: float) -> list[Packet]:
        """Every packet arrived by time ``t`` and not returned before, in arrival order
        (a duplicated packet appears twice)."""
        self._advance(t)
        out = self._inbox
        if out:
            self._inbox = []
            return out
        return []

    def latest(self, t: float) -> tuple[Packet | None, float]:
        """The newest packet delivered by time ``t`` (highest ``seq``) and its age
        ``t - packet.send_time`` in s; ``(None, inf)`` before the first delivery.

        Delivers what has arrived by ``t`` (the next :meth:`receive` still returns it).
        """
        self._advance(t)
        p = self._latest
        if p is None:
            return None, math.inf
        return p, t - p.send_time

    def next_arrival(self) -> float | None:
        """The earliest scheduled arrival time still in the channel, or None if empty."""
        q = self._queue
        return q[0][0] if q else None

    def _advance_fifo(self, t: float) -> None:
        q = self._queue
        lim = t + self.time_tol
        if q and q[0][0] <= lim:
            popleft = q.popleft
            while q and q[0][0] <= lim:
                self._deliver(popleft())

    def _advance_heap(self, t: float) -> None:
        q = self._queue
        lim = t + self.time_tol
        if q and q[0][0] <= lim:
            pop = heapq.heappop
            while q and q[0][0] <= lim:
                self._deliver(pop(q))

    def _deliver(self, entry: tuple) -> None:
        arrival, _, t_send, index, twin, packet = entry
        delay = arrival - t_send
        self._delivered += 1
        self._d_sum += delay
        if delay < self._d_min:
            self._d_min = delay
        if delay > self._d_max:
            self._d_max = delay
        self._d_last = delay
        if not twin or index in self._twins:
            if twin:
                del self._twins[index]
            self._unique += 1
            if index < self._max_index:
                self._reordered += 1
            else:
                self._max_index = index
        if packet.seq >= self._latest_seq:
            self._latest_seq = packet.seq
            self._latest = packet
        self._inbox.append(packet)
        if self.record:
            self._log.append((index, packet.seq, t_send, arrival))

    # ------------------------------------------------------------------ reporting
    @property
    def stats(self) -> ChannelStats:
        """A :class:`ChannelStats` snapshot."""
        n = self._delivered
        return ChannelStats(
            sent=self._sent, delivered=n, delivered_unique=self._unique, dropped=self._dropped,
            duplicated=self._duplicated, reordered=self._reordered,
            in_flight=self._sent - self._unique - self._dropped, queued=len(self._queue),
            delay_min=self._d_min if n else None, delay_mean=self._d_sum / n if n else None,
            delay_max=self._d_max if n else None, delay_last=self._d_last)

    @property
    def delay_bounds(self) -> tuple[float, float]:
        """``(lo, hi)`` bounds of the delay any packet sees (FIFO holding stays inside them)."""
        return self.delay_model.bounds

    @property
    def stability_bound(self) -> tuple[float, float | None]:
        """``(t_max, q)`` of :meth:`DelayModel.stability_bound`: the delay model's upper bound
        and None, or for an unbounded delay its ``q``-quantile and ``q``. A quantile bounds one
        draw; with FIFO delivery a packet also waits behind a late predecessor, so somewhat more
        than ``1 - q`` of the packets can arrive later than ``t_max``."""
        return self.delay_model.stability_bound()

    def delivery_log(self) -> dict[str, np.ndarray]:
        """Per delivery (``record=True``): ``index`` (send order), ``seq``, ``send_time``,
        ``arrival_time`` and ``delay`` arrays, in delivery order."""
        if not self.record:
            raise RuntimeError("delivery_log needs Channel(..., record=True)")
        arr = np.array(self._log, dtype=float).reshape(-1, 4)
        return {"index": arr[:, 0].astype(np.int64), "seq": arr[:, 1].astype(np.int64),
                "send_time": arr[:, 2], "arrival_time": arr[:, 3], "delay": arr[:, 3] - arr[:, 2]}

    def __repr__(self) -> str:
        return (f"Channel({self.delay_model!r}, {self.loss_model!r}, duplicate_prob="
                f"{self.duplicate_prob:g}, reorder={self.reorder})")


# ---------------------------------------------------------------------- configuration

_DELAY_KEYS = {
    "constant": ({"type", "value"}, {"value"}),
    "uniform": ({"type", "min", "max", "hold_s"}, {"min", "max"}),
    "normal": ({"type", "mean", "jitter_std", "min", "truncate", "hold_s", "bound_quantile"},
               {"mean", "jitter_std"}),
    "trace": ({"type", "file", "times", "delays", "interpolation", "repeat"}, set()),
}
_LOSS_KEYS = {
    "none": ({"type"}, set()),
    "bernoulli": ({"type", "p"}, {"p"}),
    "gilbert_elliott": ({"type", "p_gb", "p_bg", "loss_good", "loss_bad", "initial"},
                        {"p_gb", "p_bg"}),
}
_CHANNEL_KEYS = {"delay", "loss", "duplicate_prob", "reorder", "record"}


@contextmanager
def _rekey(prefix: str, names: dict[str, str]):
    """Re-raise a model constructor's ConfigError under the spec's dotted key."""
    try:
        yield
    except ConfigError as exc:
        sub = names.get(exc.key, exc.key)
        text = str(exc)
        if exc.key and text.startswith(exc.key + ": "):
            text = text[len(exc.key) + 2:]
        raise ConfigError(join(prefix, sub) if sub else prefix, text, exc.value,
                          has_value=False) from None


def _typed(key: str, spec: dict, table: dict, what: str) -> str:
    if not isinstance(spec, dict):
        raise ConfigError(key, f"expected a {what} mapping with a type", spec)
    if "type" not in spec:
        raise ConfigError(join(key, "type"), f"missing required key; one of {', '.join(table)}",
                          has_value=False)
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in table:
        raise ConfigError(join(key, "type"), f"unknown {what} type; known: {', '.join(table)}", kind)
    allowed, required = table[kind]
    mapping(key, spec, allowed, required)
    return kind


def _build_delay(spec, key: str, base_dir: Path | None) -> DelayModel:
    if spec is None:
        return ConstantDelay(0.0)
    if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
        with _rekey(key, {"d": ""}):
            return ConstantDelay(spec)
    if isinstance(spec, (list, tuple)):
        if len(spec) != 2:
            raise ConfigError(key, "a list means uniform [min, max]: expected two values", spec)
        with _rekey(key, {"a": "0", "b": "1"}):
            return UniformDelay(spec[0], spec[1])
    if isinstance(spec, dict) and "bound_quantile" in spec and spec.get("type") in _DELAY_KEYS \
            and spec["type"] not in UNBOUNDED_DELAY_TYPES:
        raise ConfigError(join(key, "bound_quantile"), f"a {spec['type']} delay is bounded (the "
                          "stability conditions take its largest value); bound_quantile is for an "
                          f"unbounded delay ({', '.join(UNBOUNDED_DELAY_TYPES)})", spec["bound_quantile"])
    kind = _typed(key, spec, _DELAY_KEYS, "delay")
    if kind == "constant":
        with _rekey(key, {"d": "value"}):
            return ConstantDelay(spec["value"])
    if kind == "uniform":
        with _rekey(key, {"a": "min", "b": "max"}):
            return UniformDelay(spec["min"], spec["max"], hold_s=spec.get("hold_s", 0.0))
    if kind == "normal":
        with _rekey(key, {}):
            return NormalDelay(spec["mean"], spec["jitter_std"], spec.get("min", 0.0),
                               truncate=spec.get("truncate", "clip"),
                               hold_s=spec.get("hold_s", 0.0),
                               bound_quantile=spec.get("bound_quantile", DEFAULT_BOUND_QUANTILE))
    # trace
    has_file = "file" in spec
    has_arrays = "times" in spec or "delays" in spec
    if has_file == has_arrays:
        raise ConfigError(key, "a trace needs either file or times and delays", spec)
    opts = {"interpolation": spec.get("interpolation", "previous")}
    with _rekey(key, {}):
        opts["repeat"] = boolean("repeat", spec.get("repeat", False))
        if has_file:
            f = spec["file"]
            if not isinstance(f, (str, os.PathLike)):
                raise ConfigError("file", "expected a path", f)
            path = Path(f)
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
            return TraceDelay.from_file(path, **opts)
        for k in ("times", "delays"):
            if k not in spec:
                raise ConfigError(k, "missing required key (times and delays go together)",
                                  has_value=False)
        return TraceDelay(spec["times"], spec["delays"], **opts)


def _build_loss(spec, key: str) -> LossModel | None:
    if spec is None:
        return None
    kind = _typed(key, spec, _LOSS_KEYS, "loss")
    with _rekey(key, {}):
        if kind == "none":
            return None
        if kind == "bernoulli":
            return BernoulliLoss(spec["p"])
        return GilbertElliottLoss(spec["p_gb"], spec["p_bg"], spec.get("loss_good", 0.0),
                                  spec.get("loss_bad", 1.0), initial=spec.get("initial", "good"))


def _parts(spec, key: str, base_dir) -> dict:
    if spec is None:
        spec = {}
    mapping(key, spec, _CHANNEL_KEYS)
    return {
        "delay_model": _build_delay(spec.get("delay"), join(key, "delay"), base_dir),
        "loss_model": _build_loss(spec.get("loss"), join(key, "loss")),
        "duplicate_prob": probability(join(key, "duplicate_prob"), spec.get("duplicate_prob", 0.0)),
        "reorder": boolean(join(key, "reorder"), spec.get("reorder", False)),
        "record": boolean(join(key, "record"), spec.get("record", False)),
    }


def validate_channel_spec(spec, key: str = "channel", base_dir: str | os.PathLike | None = None
                          ) -> dict:
    """Check a channel spec and return it in full form (every default filled in).

    The spec (``None`` is an ideal zero-delay channel)::

        delay: 0.1                                   # constant, s
        delay: [0.04, 0.2]                           # uniform [min, max], s
        delay: {type: constant, value: 0.1}
        delay: {type: uniform, min: 0.04, max: 0.2, hold_s: 0}
        delay: {type: normal, mean: 0.1, jitter_std: 0.02, min: 0, truncate: clip|resample, hold_s: 0,
                bound_quantile: 0.999}               # unbounded: the stability bound's quantile
        delay: {type: trace, file: traces/wan.csv, interpolation: previous|linear, repeat: false}
        delay: {type: trace, times: [0, 1, 2], delays: [0.1, 0.2, 0.1]}
        loss: null | {type: none} | {type: bernoulli, p: 0.01}
        loss: {type: gilbert_elliott, p_gb: 0.01, p_bg: 0.3, loss_good: 0, loss_bad: 1, initial: good}
        duplicate_prob: 0
        reorder: false
        record: false

    A relative trace ``file`` is resolved against ``base_dir`` (the scenario file's folder).

    Raises:
        ConfigError: unknown key or type, missing key, negative delay, probability outside
            [0, 1], ``min > max``, a bad trace; the error names the dotted key and the value.
    """
    parts = _parts(spec, key, Path(base_dir) if base_dir is not None else None)
    return {"delay": parts["delay_model"].spec(),
            "loss": parts["loss_model"].spec() if parts["loss_model"] is not None else None,
            "duplicate_prob": parts["duplicate_prob"], "reorder": parts["reorder"],
            "record": parts["record"]}


def build_channel(spec, rng, *, key: str = "channel",
                  base_dir: str | os.PathLike | None = None) -> Channel:
    """A :class:`Channel` from a config dict (format in :func:`validate_channel_spec`).

    Args:
        spec: the channel mapping (or None for an ideal channel).
        rng: Generator or seed of the channel's stream.
        key: dotted key of ``spec`` in the enclosing file, used in error messages.
        base_dir: folder that relative trace files are resolved against.

    Raises:
        ConfigError: see :func:`validate_channel_spec`.
    """
    parts = _parts(spec, key, Path(base_dir) if base_dir is not None else None)
    return Channel(parts.pop("delay_model"), parts.pop("loss_model"), rng=rng, **parts)


class Link:
    """The two directions of a teleoperation link, each with its own deterministic stream.

    ``forward`` carries master -> slave, ``backward`` slave -> master; their streams are
    ``default_rng([seed, 0])`` and ``default_rng([seed, 1])``, independent of each other.

    Args:
        forward_spec: channel spec of the forward direction (see :func:`validate_channel_spec`).
        backward_spec: channel spec of the backward direction; None uses ``forward_spec``
            (symmetric, as in the thesis), with its own independent stream.
        seed: non-negative integer.
        key: dotted key of the link in the enclosing file (errors name ``KEY.forward...``).
        base_dir: folder that relative trace files are resolved against.

    Raises:
        ConfigError: a bad seed or spec.
    """

    def __init__(self, forward_spec=None, backward_spec=None, seed: int = 0, *,
                 key: str = "channel", base_dir: str | os.PathLike | None = None) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(join(key, "seed"), "expected a non-negative integer", seed)
        self.seed = int(seed)
        self.key = key
        self._bound_warned = False
        if backward_spec is None:
            backward_spec = forward_spec
        self.forward = build_channel(forward_spec, np.random.default_rng([self.seed, 0]),
                                     key=join(key, "forward"), base_dir=base_dir)
        self.backward = build_channel(backward_spec, np.random.default_rng([self.seed, 1]),
                                      key=join(key, "backward"), base_dir=base_dir)

    @classmethod
    def from_spec(cls, spec, seed: int = 0, *, key: str = "channel",
                  base_dir: str | os.PathLike | None = None) -> Link:
        """From ``{forward: SPEC, backward: SPEC}`` (backward defaults to forward) or a single
        channel spec used for both directions."""
        if isinstance(spec, dict) and ("forward" in spec or "backward" in spec):
            mapping(key, spec, {"forward", "backward"})
            fwd = spec.get("forward")
            return cls(fwd, spec.get("backward", fwd), seed, key=key, base_dir=base_dir)
        return cls(spec, None, seed, key=key, base_dir=base_dir)

    @property
    def delay_bounds(self) -> dict[str, tuple[float, float]]:
        """``{"forward": (lo, hi), "backward": (lo, hi)}``: t1max and t2max are the ``hi``."""
        return {"forward": self.forward.delay_bounds, "backward": self.backward.delay_bounds}

    def stability_bounds(self, *, warn: bool = True) -> dict[str, tuple[float, float]]:
        """``{"forward": (lo, t1max), "backward": (lo, t2max)}``, what the delayed laws'
        stability conditions take (``build_law``'s ``delay_bounds``): equal to
        :attr:`delay_bounds` where both directions are bounded; an unbounded direction's upper
        bound is its delay's ``bound_quantile`` point (:attr:`Channel.stability_bound`).

        With ``warn`` (the laws that run; the scenario validation passes False) the first call
        on this Link that takes a quantile logs one WARNING on ``eaob_teleop.network`` naming
        the directions, the quantile and the values: the theorems' delay bound then holds with
        that probability per draw, not surely. Later calls log nothing (one line per run, for
        both sides' laws)."""
        out, used = {}, []
        for name, t_name in (("forward", "t1max"), ("backward", "t2max")):
            ch = getattr(self, name)
            t_max, q = ch.stability_bound
            out[name] = (ch.delay_bounds[0], t_max)
            if q is not None:
                used.append((name, t_name, t_max, q, ch.delay_model.spec()["type"]))
        if used and warn and not self._bound_warned:
            self._bound_warned = True
            logger.warning(
                "%s: %s delay unbounded (%s): the stability conditions take %s, so the theorems' "
                "delay bound holds with probability %s per delay draw, not surely (%s.<direction>."
                "delay.bound_quantile sets the quantile, 0.5 < q < 1; controller.delay_bounds "
                "states a bound)",
                self.key, " and ".join(u[0] for u in used), ", ".join(sorted({u[4] for u in used})),
                " and ".join(f"{tn} = {t:.4g} s (the {n} delay's {q:g} quantile)"
                             for n, tn, t, q, _ in used),
                " / ".join(f"{q:g}" for q in sorted({u[3] for u in used})), self.key)
        return out

    def stability_notes(self) -> dict[str, dict]:
        """Per direction ``{"delay_bound_s": t_max, "delay_bound_quantile": q | None}`` of
        :attr:`Channel.stability_bound` (None: the model's sure upper bound), for metrics."""
        out = {}
        for name in ("forward", "backward"):
            t_max, q = getattr(self, name).stability_bound
            out[name] = {"delay_bound_s": t_max, "delay_bound_quantile": q}
        return out

    def stats(self) -> dict[str, dict]:
        """``{"forward": ChannelStats.as_dict(), "backward": ...}``."""
        return {"forward": self.forward.stats.as_dict(), "backward": self.backward.stats.as_dict()}

    def __repr__(self) -> str:
        return f"Link(forward={self.forward!r}, backward={self.backward!r}, seed={self.seed})"
