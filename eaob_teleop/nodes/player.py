"""``BagPlayer``: republish a recorded bag with its original timing (``eaob-replay play``).

Thin (DESIGN "Layers", STYLE rule 1): the bag is read by :class:`eaob_teleop.bag.BagReader`,
and which topics play, under which names, with which QoS and when, is decided by the ROS-free
:mod:`eaob_teleop.replay.playback`. This node only creates one publisher per played topic, of the
bag's type imported from ``<pkg>.msg`` and with the QoS recorded in the bag, and publishes each
message's raw CDR bytes (``Publisher.publish(bytes)`` is rclpy's ``publish_raw``: no
deserialization, so payloads go out byte for byte as recorded).

Timing: every pass starts at a monotonic time ``pass0``; a message logged at ``t_ns`` is sent at
``pass0 + (t_ns - start_ns) / rate`` (``time.monotonic`` + sleep until that target), so sleep
errors do not accumulate over a long bag. A message whose time has already passed (the player
fell behind) goes out at once; how late each one was is in the :class:`PlayReport`.

/clock (``--clock``): rosgraph_msgs/Clock with the bag time of "now" (``start_ns + elapsed *
rate``), at a fixed wall-clock frequency between the messages, as ``ros2 bag play --clock``
does; the bag's own /clock topic is then not republished.

Topics whose type cannot be imported here (package not installed) or whose recorded type hash
differs from the installed type's (a different message definition: its bytes would not decode)
are skipped with a warning naming them, and their messages counted in ``PlayReport.skipped``.

Stopping: Ctrl-C (KeyboardInterrupt) or SIGTERM, or a set ``stop`` event, ends the playback
after the message in progress; the report says ``interrupted`` and counts what was sent. Before
the node is destroyed, reliable publishers get up to :data:`ACK_TIMEOUT_S` for their last
messages to be acknowledged, so a short bag is not cut off at exit.
"""

from __future__ import annotations

import contextlib
import importlib
import itertools
import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from ..bag import BagReader
from ..replay.playback import CLOCK_TOPIC, PlayOptions, PlayReport, Schedule, plan_playback
from ..bag.schema import normalize_type_name, type_hash
from ..errors import ConfigError

__all__ = ["BagPlayer", "play_bag", "message_class", "qos_profile", "ACK_TIMEOUT_S"]

#: how long, in total, the end of a playback waits for reliable messages to be acknowledged
ACK_TIMEOUT_S = 2.0
#: longest single sleep: bounds how long a stop event takes to be noticed
_MAX_SLEEP_S = 0.05

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
                "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
               "volatile": DurabilityPolicy.VOLATILE}


def message_class(type_name: str) -> type:
    """The rclpy message class of ``"pkg/msg/Type"`` (``"pkg/Type"`` accepted).

    Raises:
        ImportError: the package is not installed, or has no such message.
    """
    pkg, kind, name = normalize_type_name(type_name).split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    try:
        return getattr(module, name)
    except AttributeError:
        raise ImportError(f"{pkg}.{kind} has no {name}") from None


def qos_profile(qos: dict[str, Any]) -> QoSProfile:
    """A :func:`~eaob_teleop.replay.playback.replay_qos` dict -> rclpy QoSProfile."""
    if qos["history"] == "keep_all":
        history, depth = HistoryPolicy.KEEP_ALL, 1
    else:
        history, depth = HistoryPolicy.KEEP_LAST, int(qos["depth"])
    return QoSProfile(history=history, depth=depth,
                      reliability=_RELIABILITY[qos["reliability"]],
                      durability=_DURABILITY[qos["durability"]])


class _Stop(Exception):
    """The stop event was set."""


class BagPlayer(Node):
    """Republish the messages of an open bag (see the module docstring for the behaviour).

    Args:
        reader: the bag, open (:class:`~eaob_teleop.bag.BagReader`); not closed here.
        options: :class:`~eaob_teleop.replay.playback.PlayOptions`.
        node_name: the node's name (``--ros-args -r __node:=...`` still applies).
        kwargs: passed to :class:`rclpy.node.Node` (``context=...``, ...).

    Raises:
        ConfigError: unknown topics in the options, ``--start`` beyond the bag's end, or no
            topic left to play.

    Attributes:
        plan: the :class:`~eaob_teleop.replay.playback.PlayPlan`.
        schedule: the :class:`~eaob_teleop.replay.playback.Schedule` of every pass.
        report: the :class:`~eaob_teleop.replay.playback.PlayReport`, filled by :meth:`play`.
    """

    def __init__(self, reader: BagReader, options: PlayOptions, *,
                 node_name: str = "eaob_player", **kwargs: Any) -> None:
        self.reader = reader
        self.options = options
        self.plan = plan_playback(reader.topics, options)
        if not self.plan.topics:
            raise ConfigError("--topics", "nothing left to play (left out: " + ", ".join(
                f"{t} ({why})" for t, why in self.plan.left_out.items()) + ")", has_value=False)
        start_ns = reader.start_ns + int(round(options.start_s * 1e9))
        if reader.message_count and start_ns > reader.end_ns:
            raise ConfigError("--start", f"is beyond the end of the bag "
                              f"({reader.duration_ns * 1e-9:.3f} s long)", options.start_s)
        self.schedule = Schedule(start_ns, options.rate)
        super().__init__(node_name, **kwargs)
        self.report = PlayReport()
        self._pubs: dict[str, tuple[Any, str]] = {}  # bag topic -> (publisher, output topic)
        by_out: dict[str, Any] = {}           # output topic -> publisher (remaps may merge)
        for t in self.plan.topics:
            reason = self._unavailable(t.type, t.type_hash)
            if reason is not None:
                self.report.skipped[t.name] = 0
                self.report.skipped_reason[t.name] = reason
                self.get_logger().warning(f"{t.name}: {reason}; its messages are not published")
                continue
            pub = by_out.get(t.out_name)
            if pub is None:
                pub = by_out[t.out_name] = self.create_publisher(
                    message_class(t.type), t.out_name, qos_profile(t.qos))
                self.report.published[t.out_name] = 0
            self._pubs[t.name] = (pub, t.out_name)
        self._clock_pub = None
        if options.clock_hz is not None:
            # reliable matches both best-effort (rclpy/rclcpp TimeSource) and reliable readers
            self._clock_pub = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._clock_period = 1.0 / options.clock_hz if options.clock_hz else 0.0
        self._next_clock = 0.0

    @property
    def publishers(self) -> dict[str, Any]:
        """Output topic -> its publisher (the player's own /clock included with --clock)."""
        pubs = {out: pub for pub, out in self._pubs.values()}
        if self._clock_pub is not None:
            pubs[CLOCK_TOPIC] = self._clock_pub
        return pubs

    @staticmethod
    def _unavailable(type_name: str, recorded_hash: str) -> str | None:
        try:
            message_class(type_name)
        except (ImportError, ValueError) as exc:
            return f"type {type_name} cannot be imported here ({exc})"
        if recorded_hash:
            try:
                installed = type_hash(type_name)
            except Exception:  # noqa: BLE001 - no hash available: nothing to compare
                installed = ""
            if installed and installed != recorded_hash:
                return (f"type {type_name} recorded with hash {recorded_hash[:19]}..., the "
                        f"installed one is {installed[:19]}... (another definition)")
        return None

    # -- playback -------------------------------------------------------------------------------
    def play(self, stop: threading.Event | None = None) -> PlayReport:
        """Play the bag (``options.loops`` passes, 0 = until stopped) and return the report.

        Blocks; no executor is needed (the node has no callbacks). KeyboardInterrupt or a set
        ``stop`` ends it early with ``report.interrupted``.
        """
        opts, rep, sched = self.options, self.report, self.schedule
        wanted = [t.name for t in self.plan.topics]
        late_sum, late_n = 0.0, 0
        t_begin = None
        try:
            if opts.delay_s > 0:
                self._wait_until(time.monotonic() + opts.delay_s, None, stop)
            while opts.loops == 0 or rep.passes < opts.loops:
                rep.passes += 1
                # the first chunk is read before the pass's time zero, so its decompression
                # does not make the first messages late
                messages = iter(self.reader.messages(wanted, start_ns=sched.start_ns))
                first = next(messages, None)
                pass0 = time.monotonic()
                if t_begin is None:               # wall_s from the first pass's time zero
                    t_begin = pass0
                if self._clock_pub is not None:   # the pass starts at bag time start_ns
                    self._publish_clock(0.0)
                    self._next_clock = pass0 + self._clock_period
                sent = 0
                for bm in itertools.chain([first] if first is not None else [], messages):
                    entry = self._pubs.get(bm.topic)
                    if entry is None:
                        rep.skipped[bm.topic] += 1
                        continue
                    pub, out_name = entry
                    target = pass0 + sched.due_s(bm.t_ns)
                    self._wait_until(target, pass0, stop)
                    late = time.monotonic() - target
                    data = bm.data if type(bm.data) is bytes else bytes(bm.data)
                    pub.publish(data)
                    rep.published[out_name] += 1
                    sent += 1
                    late_sum += late
                    late_n += 1
                    if late > rep.max_late_s:
                        rep.max_late_s = late
                if sent == 0:
                    break  # nothing published in this window: another pass would spin
        except (KeyboardInterrupt, _Stop):
            rep.interrupted = True
        finally:
            rep.wall_s = time.monotonic() - t_begin if t_begin is not None else 0.0
            rep.mean_late_s = late_sum / late_n if late_n else 0.0
            self._wait_for_acks()
        return rep

    def _wait_until(self, target: float, pass0: float | None,
                    stop: threading.Event | None) -> None:
        """Sleep until monotonic ``target``, publishing /clock ticks due meanwhile (when
        ``pass0`` is given and --clock is on)."""
        while True:
            if stop is not None and stop.is_set():
                raise _Stop
            now = time.monotonic()
            wake = target
            if self._clock_pub is not None and pass0 is not None:
                if now >= self._next_clock:
                    self._publish_clock(now - pass0)
                    self._next_clock += self._clock_period
                    if self._next_clock < now:   # fell behind by more than a period: resync
                        self._next_clock = now + self._clock_period
                wake = min(wake, self._next_clock)
            if now >= target:
                return
            time.sleep(min(max(0.0, wake - now), _MAX_SLEEP_S))

    def _publish_clock(self, elapsed_s: float) -> None:
        t_ns = self.schedule.bag_time_ns(elapsed_s)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self._clock_pub.publish(msg)
        self.report.clock_published += 1

    def _wait_for_acks(self) -> None:
        deadline = time.monotonic() + ACK_TIMEOUT_S
        pubs = {id(p): p for p, _ in self._pubs.values()}
        if self._clock_pub is not None:
            pubs[id(self._clock_pub)] = self._clock_pub
        for pub in pubs.values():
            left = deadline - time.monotonic()
            if left <= 0:
                return
            with contextlib.suppress(Exception):  # context already shut down: nothing to wait
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """In the main thread, SIGTERM raises KeyboardInterrupt (the same clean stop as Ctrl-C)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def play_bag(path: str | os.PathLike, options: PlayOptions, *,
             ros_args: Sequence[str] | None = None,
             stop: threading.Event | None = None,
             on_ready: Any = None) -> PlayReport:
    """Open the bag, start a :class:`BagPlayer` in its own rclpy Context, play, shut down.

    Args:
        path: bag directory (with or without metadata.yaml) or MCAP file.
        options: :class:`~eaob_teleop.replay.playback.PlayOptions`.
        ros_args: arguments after ``--ros-args`` (``-r``, ``-p``, ``--log-level``, ...).
        stop: set it to end the playback early (tests, embedding).
        on_ready: called with the node once its publishers exist, before the start-up delay.

    Returns:
        the :class:`~eaob_teleop.replay.playback.PlayReport` (``interrupted`` after Ctrl-C).

    Raises:
        BagError: missing, incomplete or corrupt bag (also one found damaged while playing).
        ConfigError: bad options for this bag.
    """
    with BagReader(path) as reader:
        ctx = rclpy.Context()
        args = ["eaob-replay", "--ros-args", *ros_args] if ros_args else None
        rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            node = BagPlayer(reader, options, context=ctx)
            if on_ready is not None:
                on_ready(node)
            with _sigterm_as_interrupt():
                return node.play(stop)
        finally:
            if node is not None:
                node.destroy_node()
            ctx.try_shutdown()
