"""``recorder`` node: every topic of the graph -> ``bags/<session>/`` (rosbag2 layout, MCAP).

Thin: the file format is :class:`eaob_teleop.bag.BagWriter` (profile ros2, ros2msg schemas,
cdr, zstd chunks, QoS and type hash per channel, metadata.yaml). Subscriptions are raw (the
serialized CDR goes straight into the bag, no deserialization) and taken in batches: they are
not the executor's, a wall-clock timer every ``drain_period_s`` takes everything DDS has queued
on each of them (rclpy's ``take_message``) and writes it in reception order. The executor wakes
the recorder once per drain instead of once per message (~20 messages per period of the graph:
measured in docs/findings/nodes.md#recorder); the subscriptions' keep_last 1000 queues hold a
drain period many times over at 1 kHz. Closing drains what is still queued before the bag is
finished.

Topics are discovered every ``discovery_period_s`` (all of them, or the ``topics`` list), minus
``exclude``; each is subscribed, once it has a publisher, with the QoS its publishers offer
(reliable if all are, transient-local if all are). Messages are stamped with their receive time, as ``ros2 bag
record`` does: the time DDS received them (the message info's ``received_timestamp``, system
clock), or under ``use_sim_time`` the sim time then: the last ``/clock`` received before them
(the recorded ``/clock`` in reception order; the node clock where ``/clock`` is not recorded). Chunks close at least every
``chunk_interval_s`` of log time, so a recorder killed with SIGKILL loses at most that much
(``eaob_teleop.bag.repair`` restores the rest). Per-topic counts are on /diagnostics and in
metadata.yaml, so a test can prove no message was lost.

A full disk (availability contract). When the bag cannot be written (an OSError such as ENOSPC,
EDQUOT or EIO from a message write, a chunk flush, closing, or creating the bag at start:
:class:`~eaob_teleop.bag.writer.BagIOError`), the recorder stops recording and nothing escapes a
callback (in ``site`` composed mode every node of the graph shares the recorder's process):

- the bag is cut back to its last complete chunk and finished at once: summary, rosbag2 record
  and metadata.yaml (BagWriter keeps a space reserve past the end of the file for that, so it
  fits on a full disk); if even that fails, the file is a clean prefix of complete chunks, read
  by ``BagReader(..., allow_incomplete=True)`` and restored by ``eaob-replay repair``;
- one ERROR log line: ``recording stopped: cannot write PATH: [Errno 28] No space left on
  device; ...`` (what became of the bag); ``write_failures`` is 1, ``stop_reason`` says why;
- /diagnostics (status ``recorder``) goes to ERROR ``recording stopped: <reason>``, and the node
  keeps subscribing and counting.

Counted, as properties and on /diagnostics (keys: each topic's written count under its name;
``state``, ``write_failures``, ``dropped_total``, ``dropped:<topic>``,
``lost_before_receive_total``, ``lost_before_receive:<topic>``, ``lost_before_receive_uncounted``).
Per topic, received = ``counts`` + ``dropped``, and published = received + ``lost_before_receive``
(from the first message received on):

- ``counts`` (keys: the topic names): messages written. After a stop: exactly those in
  the bag.
- ``dropped`` / ``dropped_total``: received but not in the bag: those of the chunk that could
  not be written, every message received after the stop, and any the writer refused.
- ``lost_before_receive`` / ``lost_before_receive_total``: messages a publisher sent that never
  reached the recorder (a DDS queue overflowing in a flood: the subscriptions are keep_last 1000),
  from the gaps of each message's ``publication_sequence_number`` (rclpy's message info, see
  :func:`eaob_teleop.nodes.runtime.with_message_info`). The info has no publisher GID in these wheels, so the gaps are
  counted only on a topic with one publisher; topics that have several are listed in
  ``lost_before_receive_uncounted`` and not counted until they are down to one again. Messages
  lost before the first one received from a publisher cannot be told from those sent before the
  subscription matched: not counted.

metadata.yaml: only after a stop, its ``custom_data`` holds ``eaob_teleop.recorder.stopped`` (the
reason), ``.dropped`` / ``.lost_before_receive`` (JSON per topic), ``.dropped_total`` /
``.lost_before_receive_total`` and ``.counted_until`` (``stop``: written when the bag was finished;
``shutdown``: metadata.yaml rewritten with the final counts when the node is destroyed, if the
disk takes it; the rosbag2 record inside the MCAP keeps the counts at the stop). A bag recorded
without a stop has no custom_data.

Findings: docs/findings/nodes.md#recorder
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.type_support import check_is_valid_msg_type
from rosgraph_msgs.msg import Clock as ClockMsg

from ..bag import BagWriter
from ..bag import metadata as md
from ..bag.cdr import MalformedCdrError, decode_clock_ns
from ..bag.errors import BagError
from ..bag.writer import BagIOError
from .runtime import accept_cli_values, lock_use_sim_time, publish_diagnostics, run_node

__all__ = ["RecorderNode", "main", "offered_profile"]

_KEY = "eaob_teleop.recorder."


def _message_class(type_name: str):
    pkg, _, name = type_name.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def offered_profile(qos) -> dict:
    """One publisher's offered QoS (rclpy ``QoSProfile`` of its endpoint info) in the bag's
    profile notation (:func:`eaob_teleop.bag.metadata.qos_profiles`): the policies by name
    (history and depth as discovery reports them: DDS does not announce them, so "unknown" / 0,
    as rosbag2 records them too), the durations in ns."""
    return {"history": qos.history, "depth": int(qos.depth), "reliability": qos.reliability,
            "durability": qos.durability, "deadline": int(qos.deadline.nanoseconds),
            "lifespan": int(qos.lifespan.nanoseconds), "liveliness": qos.liveliness,
            "liveliness_lease_duration": int(qos.liveliness_lease_duration.nanoseconds),
            "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions)}


class RecorderNode(Node):
    """Record the graph. Parameters: bag_dir, session, topics, exclude, discovery_period_s,
    chunk_interval_s."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        d = ParameterDescriptor
        self.declare_parameter("bag_dir", "bags", d(description="folder of the sessions", read_only=True))
        self.declare_parameter("session", "", d(description="session name (default: session_<UTC time>)",
                                                read_only=True))
        self.declare_parameter("topics", [""], d(description="topics to record (empty: all)", read_only=True))
        self.declare_parameter("exclude", ["/rosout", "/parameter_events"],
                               d(description="topics never recorded", read_only=True))
        rng = lambda lo, hi: [FloatingPointRange(from_value=lo, to_value=hi)]  # noqa: E731
        self.declare_parameter("discovery_period_s", 0.2, d(description="topic discovery period (s)",
                                                            floating_point_range=rng(0.01, 60.0),
                                                            read_only=True))
        self.declare_parameter("drain_period_s", 0.005,
                               d(description="take the queued messages this often (s, wall clock)",
                                 floating_point_range=rng(0.0005, 0.1), read_only=True))
        self.declare_parameter("chunk_interval_s", 0.5,
                               d(description="close a chunk at least this often (s of log time)",
                                 floating_point_range=rng(0.001, 3600.0), read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        session = g("session") or time.strftime("session_%Y%m%d_%H%M%S", time.gmtime())
        self.path = Path(g("bag_dir")) / session
        self.only = {t for t in g("topics") if t}
        self.exclude = set(g("exclude"))
        self._subs: dict[str, object] = {}     # topic -> raw subscription handle (None: not recorded)
        self._readers: list[tuple[str, object, object]] = []   # (topic, handle, message class)
        self._sim_ns: int | None = None         # the last recorded /clock (use_sim_time)
        self._time_source_fed = None             # the TimeSource the recorded /clock sets
        self._feed_pending = False
        self._stopped: str | None = None        # why recording stopped (None: recording)
        self.write_failures = 0                 # times recording stopped on a write error (0/1)
        self._dropped: dict[str, int] = {}
        self._lost: dict[str, int] = {}         # lost before receive (sequence gaps)
        self._last_seq: dict[str, int] = {}
        self._several: dict[str, int] = {}      # topics with several publishers: not counted
        self._refused: set[str] = set()         # topics whose message the writer refused once
        self._metadata_final = False
        self.writer: BagWriter | None = None
        try:
            self.writer = BagWriter(self.path, chunk_interval_ns=int(g("chunk_interval_s") * 1e9))
        except BagIOError as exc:  # a full / failing disk at start: run, count, say so
            self._stop(exc, "nothing recorded")
        # receive stamps: without sim time the node clock IS the system clock (RCL_ROS_TIME with
        # no /clock override = CLOCK_REALTIME), so the DDS receive time of the message info
        # (system clock) is the stamp, time.time_ns() where it is missing (~0.05 us instead of
        # ~3.4 us for clock.now() per message); use_sim_time cannot change on a running node
        self._system_stamps = not self.get_parameter("use_sim_time").value
        self.drains = 0                         # drain timer callbacks that took something
        lock_use_sim_time(self)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._discover()
        # wall-clock timers: under use_sim_time the sim clock stands still until the first
        # /clock, and discovery must run before it (the messages keep their sim-time stamps)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(g("discovery_period_s"), self._discover, clock=steady)
        self.create_timer(g("drain_period_s"), self._drain, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        if self._stopped is None:
            self.get_logger().info(f"recording to {self.path}")

    # -- discovery ------------------------------------------------------------------------------
    def _discover(self) -> None:
        try:
            self._discover_topics()
            for topic in list(self._several):   # down to one publisher: count gaps again
                if self.count_publishers(topic) <= 1:
                    del self._several[topic]
                    self._last_seq.pop(topic, None)
        except Exception as exc:  # noqa: BLE001 - nothing escapes a callback
            self.get_logger().error(f"topic discovery failed ({type(exc).__name__}: {exc})",
                                    throttle_duration_sec=10.0)

    def _discover_topics(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self.exclude or (self.only and topic not in self.only):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"{topic}: {len(types)} types {types}; not recorded")
                self._subs[topic] = None
                continue
            try:
                cls = _message_class(types[0])
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"{topic}: type {types[0]} not importable; not recorded")
                self._subs[topic] = None
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                # known only through a subscriber so far: the QoS to match (reliable, latched)
                # is the publishers', so wait for one (a latched topic subscribed volatile
                # would miss its message); the next discovery looks again
                continue
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=1000,
                reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            # the bag says what the publishers offer (as rosbag2 records it), not this
            # subscription's own depth
            offered = [offered_profile(i.qos_profile) for i in infos]
            if self._stopped is None:
                try:
                    self.writer.add_topic(topic, types[0], qos=offered)
                except BagError as exc:  # e.g. no .msg definition for the type
                    self.get_logger().warning(f"{topic}: {exc}; not recorded")
                    self._subs[topic] = None
                    continue
            # after a stop the topic is still subscribed: its messages are counted as dropped.
            # Not the executor's (node.create_subscription would dispatch every message): the
            # drain timer takes them in batches
            check_is_valid_msg_type(cls)      # imports the type support, as create_subscription
            with self.handle:
                handle = _rclpy.Subscription(self.handle, cls, topic, qos.get_c_qos_profile())
            self._subs[topic] = handle
            self._readers.append((topic, handle, cls))
            if topic == "/clock" and not self._system_stamps:
                self._feed_pending = True    # at the next drain: by then a composed process has
                #                              shared its TimeSources (site.share_sim_time)

    def _take_sim_time_from_recording(self) -> None:
        """Under sim time, once /clock is recorded (called from the first drain after, i.e. once
        the executor spins): the node clock is set from the recorded /clock messages (at each
        drain), and rclpy's TimeSource drops its own /clock subscription (one delivery fewer per
        step). Only where the TimeSource drives this node's clock alone: in a composed process
        whose nodes share it (site.share_sim_time, done before the executor spins) it stays as
        it is; without access to it (another rclpy) too."""
        ts = getattr(self, "_time_source", None)
        own = getattr(ts, "_clock_sub", None)
        clocks = getattr(ts, "_associated_clocks", None)
        if own is None or clocks is None or len(clocks) != 1 or self.get_clock() not in clocks:
            return
        self.destroy_subscription(own)
        ts._clock_sub = None
        self._time_source_fed = ts

    # -- messages -------------------------------------------------------------------------------
    def _drain(self) -> None:
        """Take every queued message of every subscription and record them in the order DDS
        received them (the message info's ``received_timestamp``; one topic's are in order
        already). Nothing escapes the timer."""
        batch = []
        try:
            for topic, handle, cls in self._readers:
                while True:
                    with handle:
                        taken = handle.take_message(cls, True)
                    if taken is None:
                        break
                    info = taken[1]
                    batch.append((info.get("received_timestamp") or 0, len(batch), topic, taken[0], info))
        except Exception as exc:  # noqa: BLE001 - node going down (a destroyed handle): record what was taken
            if self.context.ok():
                self.get_logger().error(f"taking messages failed ({type(exc).__name__}: {exc})",
                                        throttle_duration_sec=10.0)
        if self._feed_pending:
            self._feed_pending = False
            self._take_sim_time_from_recording()
        if not batch:
            return
        self.drains += 1
        if len(self._readers) > 1:
            batch.sort()
        for rx_ns, _, topic, data, info in batch:
            self._on_message(topic, data, info, rx_ns)
        ts = self._time_source_fed
        if ts is not None and self._sim_ns is not None:
            try:
                msg = ClockMsg()
                msg.clock.sec, msg.clock.nanosec = divmod(self._sim_ns, 1_000_000_000)
                ts.clock_callback(msg)       # the node clock: the newest recorded /clock
            except Exception as exc:  # noqa: BLE001 - nothing escapes the timer
                self.get_logger().error(f"setting the clock failed ({type(exc).__name__}: {exc})",
                                        throttle_duration_sec=10.0)

    def _on_message(self, topic: str, data, info=None, rx_ns: int = 0) -> None:
        """Record one message: its sequence number counted, written with its receive stamp."""
        if info is not None and topic not in self._several:
            try:
                seq = info.get("publication_sequence_number")
                if seq:
                    last = self._last_seq.get(topic)
                    self._last_seq[topic] = seq
                    if last is not None and seq != last + 1:
                        self._sequence_jump(topic, last, seq)
            except Exception:  # noqa: BLE001 - an info of another shape: no loss counting
                pass
        if self._stopped is not None:
            self._dropped[topic] = self._dropped.get(topic, 0) + 1
            return
        if self._system_stamps:
            t = rx_ns or time.time_ns()
        else:
            if topic == "/clock":
                try:
                    self._sim_ns = decode_clock_ns(data)
                except MalformedCdrError:
                    pass                     # recorded as it came; the stamps keep the last good one
            t = self._sim_ns if self._sim_ns is not None else self.get_clock().now().nanoseconds
        try:
            self.writer.write(topic, t, data)
        except BagIOError as exc:
            self._stop(exc)
        except Exception as exc:  # noqa: BLE001 - a message the writer refuses: dropped
            self._dropped[topic] = self._dropped.get(topic, 0) + 1
            if topic not in self._refused:
                self._refused.add(topic)
                self.get_logger().error(f"{topic}: message not recorded ({exc}); such messages "
                                        f"are counted as dropped")

    def _sequence_jump(self, topic: str, last: int, seq: int) -> None:
        """A publication sequence number that does not follow the last one: messages lost on
        the way (counted), or another publisher (several: the topic is not counted)."""
        try:
            n = self.count_publishers(topic)
        except Exception:  # noqa: BLE001 - node going down
            return
        if n > 1:  # interleaved sequences of several publishers, no GID to tell them apart
            self._several[topic] = n
            self._last_seq.pop(topic, None)
        elif n == 1 and seq > last + 1:
            self._lost[topic] = self._lost.get(topic, 0) + seq - last - 1
        # seq <= last with one publisher: a new one replaced the old one; counted from here

    # -- a write error --------------------------------------------------------------------------
    def _stop(self, exc: BagIOError, outcome: str | None = None) -> None:
        """Recording stops: count what the failed chunk lost, finish the bag, log one line."""
        self._stopped = str(exc)
        self.write_failures += 1
        for topic, n in exc.lost.items():
            self._dropped[topic] = self._dropped.get(topic, 0) + n
        if outcome is None:
            outcome = self._finish_bag()
        try:
            self.get_logger().error(f"recording stopped: {exc}; {outcome}; further messages "
                                    f"are counted as dropped (/diagnostics)")
        except Exception:  # noqa: BLE001 - logging must not take the node down
            pass

    def _finish_bag(self) -> str:
        """Close the writer after a stop; what became of the bag, for the log line."""
        w = self.writer
        if w is None:
            return "nothing recorded"
        try:
            w.close(custom_data=self._loss_data("stop"))
        except Exception as exc:  # noqa: BLE001 - said in the one log line
            return self._bag_outcome(w, exc)
        return self._bag_outcome(w)

    def _bag_outcome(self, w: BagWriter, exc: Exception | None = None) -> str:
        if not w.finished:
            return (f"the bag keeps {w.message_count} messages in complete chunks but has no "
                    f"summary ({exc}): eaob-replay repair {self.path} restores it")
        if not (w.bag_dir / md.METADATA_FILE).is_file():
            return (f"the bag is finished with {w.message_count} messages but metadata.yaml is "
                    f"missing ({exc}): eaob-replay repair {self.path} writes it")
        return f"the bag is finished with {w.message_count} messages (summary, metadata.yaml)"

    def _loss_data(self, until: str) -> dict[str, str]:
        return {_KEY + "stopped": self._stopped or "",
                _KEY + "dropped": json.dumps(dict(sorted(self._dropped.items()))),
                _KEY + "dropped_total": str(self.dropped_total),
                _KEY + "lost_before_receive": json.dumps(dict(sorted(self._lost.items()))),
                _KEY + "lost_before_receive_total": str(self.lost_before_receive_total),
                _KEY + "counted_until": until}

    # -- what is counted ------------------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (after a stop: those in the bag)."""
        return dict(self.writer.counts) if self.writer is not None else {}

    @property
    def dropped(self) -> dict[str, int]:
        """Messages received but not in the bag, per topic."""
        return dict(self._dropped)

    @property
    def dropped_total(self) -> int:
        return sum(self._dropped.values())

    @property
    def lost_before_receive(self) -> dict[str, int]:
        """Messages sent but never received (publication sequence gaps), per counted topic."""
        return dict(self._lost)

    @property
    def lost_before_receive_total(self) -> int:
        return sum(self._lost.values())

    @property
    def stopped(self) -> bool:
        return self._stopped is not None

    @property
    def stop_reason(self) -> str | None:
        return self._stopped

    def _publish_diagnostics(self) -> None:
        try:
            if self._stopped is None:
                status = DiagnosticStatus(name=self.get_fully_qualified_name(), message=str(self.path),
                                          level=DiagnosticStatus.OK)
            else:
                status = DiagnosticStatus(name=self.get_fully_qualified_name(), level=DiagnosticStatus.ERROR,
                                          message=f"recording stopped: {self._stopped}")
            values: dict = dict(sorted(self.counts.items()))
            values.update({"state": "stopped" if self._stopped else "recording",
                           "write_failures": self.write_failures,
                           "dropped_total": self.dropped_total,
                           "lost_before_receive_total": self.lost_before_receive_total})
            values.update({f"dropped:{t}": n for t, n in sorted(self._dropped.items())})
            values.update({f"lost_before_receive:{t}": n for t, n in sorted(self._lost.items())})
            if self._several:
                values["lost_before_receive_uncounted"] = ",".join(sorted(self._several))
            publish_diagnostics(self, self._diag_pub, status, values)
        except Exception as exc:  # noqa: BLE001 - nothing escapes a callback
            self.get_logger().error(f"diagnostics failed ({type(exc).__name__}: {exc})",
                                    throttle_duration_sec=10.0)

    # -- closing --------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the bag (idempotent, never raises). After a stop: rewrite metadata.yaml with
        the final loss counts, if the bag got one and the disk takes it."""
        w = self.writer
        if w is None:
            return
        if not w.closed:
            self._drain()                    # what DDS still holds goes into the bag first
            try:
                w.close()
            except BagIOError as exc:  # the last chunk, the finish or metadata.yaml failed
                self._stop(exc, self._bag_outcome(w, exc))
            except Exception as exc:  # noqa: BLE001
                self.get_logger().error(f"closing {self.path} failed ({type(exc).__name__}: {exc})")
        if self._stopped is not None and w.finished and not self._metadata_final:
            self._metadata_final = True
            meta = w.bag_dir / md.METADATA_FILE
            if meta.is_file():
                info = w.info()
                info["custom_data"] = {**(info["custom_data"] or {}), **self._loss_data("shutdown")}
                try:
                    md.write_metadata(w.bag_dir, info)
                except OSError:  # still full: metadata.yaml keeps the counts at the stop
                    try:
                        meta.with_name(md.METADATA_FILE + ".tmp").unlink(missing_ok=True)
                    except OSError:
                        pass

    def destroy_node(self) -> None:
        self.close()
        for _, handle, _ in self._readers:
            handle.destroy_when_not_in_use()
        self._readers = []
        super().destroy_node()


def main(args=None) -> None:
    run_node(RecorderNode, args, executor="events")


if __name__ == "__main__":
    main()
