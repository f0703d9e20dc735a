"""Playback plan of a bag, without ROS: which topics play, under which names, with which QoS, when.

What ``eaob-replay play`` (DESIGN "Command lines") needs besides publishing, kept out of the node
so it is testable without rclpy (STYLE rule 1): the node :mod:`eaob_teleop.nodes.player` only
creates the publishers this plan names and sends each message's CDR bytes at the time
:class:`Schedule` gives it.

- :class:`PlayOptions`: rate, loops, /clock, topic include / exclude lists, start offset,
  remaps, start-up delay; validated at construction (:class:`~eaob_teleop.errors.ConfigError`).
- :func:`plan_playback`: the bag's topics (:attr:`BagReader.topics`) + options -> a
  :class:`PlayPlan`; unknown topic names in ``--topics`` / ``--exclude`` / ``--remap`` are
  errors naming the bag's topics (a typo must not silently play nothing).
- :func:`replay_qos`: the offered QoS recorded for a topic (rosbag2 v9 list, one profile per
  recorded publisher) -> the one profile to publish with, adapted the way ``ros2 bag play``
  does: reliable only if every recorded publisher was, transient-local only if every one was.
- :class:`Schedule`: bag time <-> playback time (seconds since the start of a pass), scaled by
  the rate; the node sleeps until ``pass_start + due_s(t_ns)`` on a monotonic clock, so the
  error of one sleep never carries over to the next message.
- :class:`PlayReport`: what was played (per topic), how long it took, how late it was.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from ..bag.metadata import DEFAULT_QOS
from ..bag.writer import TopicInfo

__all__ = ["PlayOptions", "PlayPlan", "PlannedTopic", "PlayReport", "Schedule", "parse_remap",
           "plan_playback", "replay_qos", "topic_list", "CLOCK_TOPIC", "UNKNOWN_DEPTH"]

CLOCK_TOPIC = "/clock"
#: depth used when the recorded history is unknown / system default or its depth is 0
#: (rosbag2 records ``history: unknown, depth: 0`` for publishers discovered over DDS);
#: rclpy's and rosbag2's default publisher depth
UNKNOWN_DEPTH = 10


def parse_remap(text: str) -> tuple[str, str]:
    """``"FROM:=TO"`` -> ``(FROM, TO)``, both absolute topic names.

    Raises:
        ConfigError: no ``:=``, an empty or relative side, or whitespace in a name.
    """
    if not isinstance(text, str) or ":=" not in text:
        raise ConfigError("--remap", "expected FROM:=TO, e.g. /master/joint_states:=/js",
                          text)
    src, _, dst = text.partition(":=")
    for name in (src, dst):
        if not name.startswith("/") or len(name) < 2 or any(c.isspace() for c in name) \
                or ":=" in name:
            raise ConfigError("--remap", "both sides must be absolute topic names "
                              "(FROM:=TO, e.g. /master/joint_states:=/js)", text)
    return src, dst


@dataclass(frozen=True)
class PlayOptions:
    """How to play a bag (the options of ``eaob-replay play``).

    Attributes:
        rate: playback speed factor (> 0); 2 plays twice as fast.
        loops: number of passes over the bag; 0 = repeat until stopped (``--loop``).
        clock_hz: publish rosgraph_msgs/Clock on /clock from bag time at this frequency (Hz);
            None = no /clock. With a clock, a recorded /clock topic is not republished.
        topics: play only these bag topics (None = all).
        exclude: never play these bag topics.
        start_s: start every pass this many seconds after the bag's first message (>= 0).
        remaps: ``(FROM, TO)`` pairs: the bag topic FROM is published as TO.
        delay_s: wait this long after creating the publishers before the first message, so
            subscribers can match (>= 0).
    """

    rate: float = 1.0
    loops: int = 1
    clock_hz: float | None = None
    topics: tuple[str, ...] | None = None
    exclude: tuple[str, ...] = ()
    start_s: float = 0.0
    remaps: tuple[tuple[str, str], ...] = ()
    delay_s: float = 0.5

    def __post_init__(self) -> None:
        if not _finite(self.rate) or self.rate <= 0:
            raise ConfigError("--rate", "must be a finite number > 0", self.rate)
        if isinstance(self.loops, bool) or not isinstance(self.loops, int) or self.loops < 0:
            raise ConfigError("--loop-count", "must be an integer >= 0 (0 = forever)",
                              self.loops)
        if self.clock_hz is not None and (not _finite(self.clock_hz) or self.clock_hz <= 0
                                          or self.clock_hz > 10_000):
            raise ConfigError("--clock-hz", "must be in (0, 10000] Hz", self.clock_hz)
        if not _finite(self.start_s) or self.start_s < 0:
            raise ConfigError("--start", "must be a finite number of seconds >= 0",
                              self.start_s)
        if not _finite(self.delay_s) or self.delay_s < 0:
            raise ConfigError("--delay", "must be a finite number of seconds >= 0",
                              self.delay_s)
        object.__setattr__(self, "topics", None if self.topics is None else tuple(self.topics))
        object.__setattr__(self, "exclude", tuple(self.exclude))
        object.__setattr__(self, "remaps", tuple((str(a), str(b)) for a, b in self.remaps))
        sources = [a for a, _ in self.remaps]
        dup = sorted({s for s in sources if sources.count(s) > 1})
        if dup:
            raise ConfigError("--remap", f"topic {dup[0]} is remapped more than once",
                              [f"{a}:={b}" for a, b in self.remaps if a == dup[0]])


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def replay_qos(profiles: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The profile to publish a recorded topic with.

    Args:
        profiles: the topic's offered QoS as recorded (rosbag2 v9 list of normalized profiles,
            :attr:`TopicInfo.qos`); ``[]`` when the bag does not say.

    Returns:
        ``{"reliability", "durability", "history", "depth"}``: reliability ``reliable`` when
        every recorded publisher offered it, else ``best_effort``; durability
        ``transient_local`` when every one offered it (a latched topic stays latched), else
        ``volatile``; history ``keep_all``, or ``keep_last`` with the largest recorded depth
        (:data:`UNKNOWN_DEPTH` when unknown or 0). No profiles: rclpy's default (reliable,
        volatile, keep_last 10).
    """
    if not profiles:
        return {k: DEFAULT_QOS[k] for k in ("reliability", "durability", "history", "depth")}
    reliable = all(p.get("reliability") == "reliable" for p in profiles)
    latched = all(p.get("durability") == "transient_local" for p in profiles)
    if any(p.get("history") == "keep_all" for p in profiles):
        history, depth = "keep_all", 0
    else:
        depths = [int(p.get("depth") or 0) for p in profiles
                  if p.get("history") == "keep_last"]
        history, depth = "keep_last", max([d for d in depths if d > 0], default=UNKNOWN_DEPTH)
    return {"reliability": "reliable" if reliable else "best_effort",
            "durability": "transient_local" if latched else "volatile",
            "history": history, "depth": depth}


@dataclass(frozen=True)
class PlannedTopic:
    """A bag topic that will be played: its bag name, published name, type and QoS."""

    name: str
    out_name: str
    type: str
    qos: dict[str, Any]
    type_hash: str = ""


@dataclass(frozen=True)
class PlayPlan:
    """Which topics play (in the bag's order) and which bag topics were left out, and why."""

    topics: tuple[PlannedTopic, ...]
    left_out: dict[str, str]      # bag topic -> reason ("not in --topics", "--exclude", ...)

    @property
    def names(self) -> list[str]:
        return [t.name for t in self.topics]


def plan_playback(topics: Mapping[str, TopicInfo], options: PlayOptions) -> PlayPlan:
    """Choose the topics to play and their output names and QoS.

    Args:
        topics: the bag's topics, name -> :class:`TopicInfo` (``BagReader.topics``).
        options: the :class:`PlayOptions`.

    Raises:
        ConfigError: a name in ``topics`` / ``exclude`` / a remap source is not a topic of the
            bag (the message lists the bag's topics), or two played topics would be published
            under the same name with different types.
    """
    known = list(topics)
    for key, names in (("--topics", options.topics or ()), ("--exclude", options.exclude),
                       ("--remap", [a for a, _ in options.remaps])):
        unknown = [n for n in names if n not in topics]
        if unknown:
            raise ConfigError(key, f"no topic {unknown[0]} in the bag (its topics: "
                              f"{', '.join(known) or 'none'})", has_value=False)
    remap = dict(options.remaps)
    include = None if options.topics is None else set(options.topics)
    exclude = set(options.exclude)
    planned: list[PlannedTopic] = []
    left_out: dict[str, str] = {}
    for name, info in topics.items():
        if include is not None and name not in include:
            left_out[name] = "not in --topics"
        elif name in exclude:
            left_out[name] = "--exclude"
        elif options.clock_hz is not None and name == CLOCK_TOPIC and CLOCK_TOPIC not in remap:
            left_out[name] = "--clock publishes /clock itself"
        else:
            planned.append(PlannedTopic(name, remap.get(name, name), info.type,
                                        replay_qos(info.qos), info.type_hash))
    by_out: dict[str, PlannedTopic] = {}
    for t in planned:
        other = by_out.setdefault(t.out_name, t)
        if other is not t and other.type != t.type:
            raise ConfigError("--remap", f"{other.name} ({other.type}) and {t.name} ({t.type}) "
                              f"would both be published on {t.out_name}", has_value=False)
    if options.clock_hz is not None and CLOCK_TOPIC in by_out:
        raise ConfigError("--clock", f"{by_out[CLOCK_TOPIC].name} would be published on "
                          f"/clock next to the player's own clock", has_value=False)
    return PlayPlan(tuple(planned), left_out)


@dataclass(frozen=True)
class Schedule:
    """Bag time <-> playback time of one pass.

    A pass starts at bag time ``start_ns`` (the bag's first message + ``--start``); a message
    logged at ``t_ns`` is due ``(t_ns - start_ns) / rate`` seconds after the pass started, and at
    ``elapsed_s`` into the pass the bag clock reads ``start_ns + elapsed_s * rate``.
    """

    start_ns: int
    rate: float = 1.0

    def due_s(self, t_ns: int) -> float:
        return (t_ns - self.start_ns) * 1e-9 / self.rate

    def bag_time_ns(self, elapsed_s: float) -> int:
        return self.start_ns + int(round(max(0.0, elapsed_s) * self.rate * 1e9))


@dataclass
class PlayReport:
    """What a playback did.

    Attributes:
        published: output topic -> messages published (over every pass).
        skipped: bag topic -> messages not published because the type is not available here.
        skipped_reason: bag topic -> why it was skipped.
        passes: passes started (a pass cut short by a stop counts).
        wall_s: seconds from the first pass's time zero to the end (the delay and the reading
            of its first chunk, which come before it, excluded).
        max_late_s / mean_late_s: how long after its due time a message was published.
        clock_published: /clock messages sent.
        interrupted: stopped by Ctrl-C / SIGTERM before the end.
    """

    published: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    skipped_reason: dict[str, str] = field(default_factory=dict)
    passes: int = 0
    wall_s: float = 0.0
    max_late_s: float = 0.0
    mean_late_s: float = 0.0
    clock_published: int = 0
    interrupted: bool = False

    @property
    def total(self) -> int:
        return sum(self.published.values())

    def format(self) -> str:
        """Human-readable summary: one line per topic, then totals and lateness."""
        lines = []
        width = max([len(t) for t in (*self.published, *self.skipped)] + [5])
        for topic, n in self.published.items():
            lines.append(f"  {topic:<{width}}  {n:>8d}")
        for topic, n in self.skipped.items():
            lines.append(f"  {topic:<{width}}  {n:>8d} NOT published: "
                         f"{self.skipped_reason.get(topic, 'skipped')}")
        if self.clock_published:
            lines.append(f"  {'/clock (player)':<{width}}  {self.clock_published:>8d}")
        state = "interrupted" if self.interrupted else "done"
        lines.append(f"{state}: {self.total} messages on {len(self.published)} topics in "
                     f"{self.wall_s:.3f} s ({self.passes} pass{'es' if self.passes != 1 else ''}); "
                     f"lateness max {self.max_late_s * 1e3:.2f} ms, "
                     f"mean {self.mean_late_s * 1e3:.3f} ms")
        return "\n".join(lines)


def topic_list(values: Iterable[str] | None) -> tuple[str, ...] | None:
    """``--topics a b --topics c`` (lists of lists or flat) -> a flat tuple, or None."""
    if values is None:
        return None
    out: list[str] = []
    for v in values:
        out.extend([v] if isinstance(v, str) else list(v))
    return tuple(out)
