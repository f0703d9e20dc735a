"""``recorder`` node: every topic of the graph -> ``bags/<session>/`` (rosbag2 layout, MCAP).

Thin: the file format is :class:`eaob_teleop.bag.BagWriter` (profile ros2, ros2msg schemas,
cdr, zstd chunks, QoS and type hash per channel, metadata.yaml). Subscriptions are raw (the
serialized CDR goes straight into the bag, no deserialization), which is what lets one rclpy
process keep up with the graph's ~16 k msg/s under the EventsExecutor.

Topics are discovered every ``discovery_period_s`` (all of them, or the ``topics`` list), minus
``exclude``; each is subscribed, once it has a publisher, with the QoS its publishers offer
(reliable if all are, transient-local if all are). Messages are stamped with the receive time of the node's clock
(sim time under ``use_sim_time``), as ``ros2 bag record`` does. Chunks close at least every
``chunk_interval_s`` of log time, so a recorder killed with SIGKILL loses at most that much
(``eaob_teleop.bag.repair`` restores the rest). Per-topic counts are on /diagnostics and in
metadata.yaml, so a test can prove no message was lost.
"""

from __future__ import annotations

import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag import BagWriter
from ._common import publish_diagnostics, run_node

__all__ = ["RecorderNode", "main"]


def _message_class(type_name: str):
    pkg, _, name = type_name.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


class RecorderNode(Node):
    """Record the graph. Parameters: bag_dir, session, topics, exclude, discovery_period_s,
    chunk_interval_s."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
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
        self.declare_parameter("chunk_interval_s", 0.5,
                               d(description="close a chunk at least this often (s of log time)",
                                 floating_point_range=rng(0.001, 3600.0), read_only=True))
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        session = g("session") or time.strftime("session_%Y%m%d_%H%M%S", time.gmtime())
        self.path = Path(g("bag_dir")) / session
        self.only = {t for t in g("topics") if t}
        self.exclude = set(g("exclude"))
        self.writer = BagWriter(self.path, chunk_interval_ns=int(g("chunk_interval_s") * 1e9))
        self._subs: dict[str, object] = {}
        # receive stamps: without sim time the node clock IS the system clock (RCL_ROS_TIME with
        # no /clock override = CLOCK_REALTIME), read as time.time_ns() (~0.05 us instead of
        # ~3.4 us for clock.now() per message); use_sim_time set at run time switches back
        self._system_stamps = not self.get_parameter("use_sim_time").value
        self.add_post_set_parameters_callback(self._on_params)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._discover()
        # wall-clock timers: under use_sim_time the sim clock stands still until the first
        # /clock, and discovery must run before it (the messages keep their sim-time stamps)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(g("discovery_period_s"), self._discover, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.get_logger().info(f"recording to {self.path}")

    def _discover(self) -> None:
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
            offered = [{"reliability": "reliable" if reliable else "best_effort",
                        "durability": "transient_local" if latched else "volatile",
                        "history": "keep_last", "depth": 1000}]
            self.writer.add_topic(topic, types[0], qos=offered)
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)

    def _on_params(self, params) -> None:
        for p in params:
            if p.name == "use_sim_time":
                self._system_stamps = not p.value

    def _on_message(self, topic: str, data: bytes) -> None:
        t = time.time_ns() if self._system_stamps else self.get_clock().now().nanoseconds
        self.writer.write(topic, t, bytes(data))

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name="recorder", message=str(self.path), level=DiagnosticStatus.OK)
        publish_diagnostics(self, self._diag_pub, status, dict(sorted(self.counts.items())))

    def close(self) -> None:
        if not self.writer.closed:
            self.writer.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args=None) -> None:
    run_node(RecorderNode, args, executor="events")


if __name__ == "__main__":
    main()
