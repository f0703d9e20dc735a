"""``delay_relay`` node: the network between the sites, a :class:`eaob_teleop.network.Link`.

Thin: delays, losses and FIFO order are the core :class:`~eaob_teleop.network.Link` (forward =
master -> slave, backward = slave -> master, seeded streams ``[seed, 0]`` / ``[seed, 1]`` as the
offline runner seeds them), built from a scenario's ``channel`` section or, without a scenario,
from constant delays given as parameters (0 = no added delay, for a real network between the
sites). This module only moves messages in and out of it on the node clock.

Topics (absolute):
- sub ``/master/outbound`` -> forward channel -> pub ``/slave/inbound``;
  sub ``/slave/outbound`` -> backward channel -> pub ``/master/inbound``
  (eaob_teleop_msgs/TeleopPacket). A packet enters its channel at its ``send_stamp`` and is
  forwarded unchanged except ``header.stamp``, which becomes the delivery time: its serialized
  bytes as they came (raw subscription, checked through :func:`eaob_teleop.bag.cdr.decode_packet`)
  with the stamp's 8 bytes replaced (:func:`~eaob_teleop.bag.cdr.restamp`). Dropped at the
  input and counted per direction (``<direction>_rejected_<why>`` on /diagnostics), so garbage
  never enters (or holds up) a FIFO channel: a payload that is no TeleopPacket (``malformed``), a send stamp ahead of the node clock by more than
  ``future_tolerance_s`` (it would hold every later packet) or older than ``max_send_age_s``, a
  seq without a valid session epoch (:func:`eaob_teleop.safety.split_seq`), arrays of the wrong
  length (the scenario model's n; without a scenario: unequal lengths), non-finite or outside
  the model's physical bounds.
- pub ``/relay/stats`` (eaob_teleop_msgs/RelayStats), one per direction (``master_to_slave``,
  ``slave_to_master``) at ``stats_rate_hz`` of the node clock; ``sent`` = packets received from
  the sender, ``delivered`` = forwarded (duplicates included), ``dropped`` = lost by the loss
  model; the delays (the channel model's ``arrival - send_stamp``, FIFO holding included; the
  wall-clock tick adds up to one timer period on top in realtime) are NaN before the first delivery. ``sent = delivered_unique + dropped +
  in_flight`` holds at every instant (in_flight is on /diagnostics).
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz of the node clock.

Delivery time is the node clock (``use_sim_time:=true``: /clock):

- realtime (``use_sim_time`` false): a timer at ``delivery_rate_hz`` (1 kHz) forwards every packet
  whose arrival ``send_stamp + delay <= now``; a packet already due when it comes in (zero added
  delay) is forwarded at once instead of waiting for the next tick.
- lockstep (``use_sim_time`` true): deliveries happen only on /clock ticks. On the tick t_k the
  relay forwards every packet with arrival ``<= t_k`` (and nothing when a packet comes in), so
  which packets a controller sees does not depend on process timing: **at step k (estimate
  stamped t_k) a controller sees exactly the packets sent at steps j <= k - 1 whose channel
  arrival t_j + d_j (FIFO-held) is <= t_k**. After the deliveries of tick k the relay publishes
  ``/relay/tick`` k, and each controller (``lockstep_wait_relay``, what run_all.sh sets)
  answers estimate k only once that tick is in, so the deliveries of tick k come before the
  controller answers step k while the relay's forward runs beside the encoder -> device ->
  observer chain (phantom_sim can instead hold sample k for the tick, its own
  ``lockstep_wait_relay``: the same order, two sequential hops more per step); a delivery that
  came too late is counted by the controller (``late_deliveries``: its ``header.stamp`` is not
  newer than the estimate it already answered).
  This equals the offline runner (which reads ``Channel.latest(t_k)`` after sending packet k)
  whenever every delay is at least one period dt, as in every bilateral scenario file; a zero
  delay is seen one period later in the graph than offline (packet k is read at step k + 1).

Parameters (ParameterDescriptor each, read-only): ``scenario`` ("" = use ``delay_forward_s`` /
``delay_backward_s``), ``scenario_overrides``, ``seed`` (-1 = the scenario's), ``delay_forward_s``,
``delay_backward_s`` (declared only without a scenario: with one, the channel is the scenario's,
and a constant delay parameter would describe a link that is not running), ``delivery_rate_hz``,
``stats_rate_hz``.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from eaob_teleop_msgs.msg import RelayStats, TeleopPacket

from ..bag.cdr import MalformedCdrError, decode_packet, encode_clock, restamp
from ..scenario import assemble, load_scenario
from ..network import Link, Packet
from ..safety import (MAX_EPOCH, PhysicalBounds, check_fields, prepare_bounds, split_seq,
                      stamp_problem)
from .runtime import (accept_cli_values, callback_error_values, graph_health, guarded,
                      lock_use_sim_time, now_ns, publish_diagnostics, run_node)
from .runtime import stamp_ns as _ns

__all__ = ["DelayRelayNode", "main", "DIRECTIONS"]

#: direction name -> (Link attribute, source topic, destination topic)
DIRECTIONS = {
    "master_to_slave": ("forward", "/master/outbound", "/slave/inbound"),
    "slave_to_master": ("backward", "/slave/outbound", "/master/inbound"),
}


#: the packet's arrays and the physical bound each one has
_PACKET_KINDS = {"position": "position", "velocity": "velocity", "acceleration": "acceleration",
                 "torque": "torque"}


class DelayRelayNode(Node):
    """The relay node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("delay_relay", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        ro = dict(read_only=True)
        nonneg = [FloatingPointRange(from_value=0.0, to_value=3600.0)]
        self.declare_parameter("scenario", "", ParameterDescriptor(
            description="scenario name or path whose channel section (and seed) the link uses; "
                        "empty: constant delays delay_forward_s / delay_backward_s", **ro))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)", **ro))
        self.declare_parameter("seed", -1, ParameterDescriptor(
            description="channel seed; -1 = the scenario's seed (0 without a scenario)",
            integer_range=[IntegerRange(from_value=-1, to_value=2**31 - 1, step=1)], **ro))
        self.declare_parameter("delivery_rate_hz", 1000.0, ParameterDescriptor(
            description="realtime: delivery timer rate (lockstep delivers on each /clock tick)",
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=100000.0)], **ro))
        self.declare_parameter("stats_rate_hz", 10.0, ParameterDescriptor(
            description="/relay/stats rate (node clock)",
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1000.0)], **ro))
        self.declare_parameter("future_tolerance_s", 0.005, ParameterDescriptor(
            description="a packet whose send stamp is later than the node clock plus this (s) is "
                        "dropped (counted): it would hold every later packet of its FIFO channel",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)], **ro))
        self.declare_parameter("max_send_age_s", 5.0, ParameterDescriptor(
            description="a packet whose send stamp is older than this on the node clock (s) is "
                        "dropped (counted)",
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=60.0)], **ro))
        self._tol_ns = int(round(self.get_parameter("future_tolerance_s").value * 1e9))
        self._n: int | None = None          # joints (from the scenario's model; None: any)
        self._bounds: dict = {}
        self._max_age_ns = int(round(self.get_parameter("max_send_age_s").value * 1e9))
        scenario = self.get_parameter("scenario").value
        seed = int(self.get_parameter("seed").value)
        if scenario:
            try:
                overrides = [s for s in self.get_parameter("scenario_overrides").value if s]
            except ParameterUninitializedException:
                overrides = []
            cfg = load_scenario(scenario, overrides=overrides)
            if "channel" not in cfg.data:
                raise ValueError(f"scenario {cfg.name!r} has no channel section")
            model = cfg.build_model()
            self._n = model.n
            self._bounds = prepare_bounds({k: model.n for k in _PACKET_KINDS},
                                          PhysicalBounds.for_model(model).fields(_PACKET_KINDS))
            self.source = cfg.name
            self.link = assemble.build_link(cfg, None if seed < 0 else seed)
        else:               # the constant delays exist only without a scenario (else its channel)
            self.declare_parameter("delay_forward_s", 0.0, ParameterDescriptor(
                description="without a scenario: constant added delay master -> slave (s)",
                floating_point_range=nonneg, **ro))
            self.declare_parameter("delay_backward_s", 0.0, ParameterDescriptor(
                description="without a scenario: constant added delay slave -> master (s)",
                floating_point_range=nonneg, **ro))
            fwd = float(self.get_parameter("delay_forward_s").value)
            bwd = float(self.get_parameter("delay_backward_s").value)
            self.source = f"constant {fwd:g} s / {bwd:g} s"
            self.link = Link({"delay": fwd}, {"delay": bwd}, max(seed, 0))
        self.lockstep = bool(self.get_parameter("use_sim_time").value)
        lock_use_sim_time(self)
        #: per direction: packets dropped at the input, by reason
        self.rejected = {name: {"malformed": 0, "future": 0, "stale": 0, "seq": 0, "fields": 0}
                         for name in DIRECTIONS}
        self.last_rejection = ""
        self.channels = {name: getattr(self.link, attr) for name, (attr, _, _) in DIRECTIONS.items()}
        self.pubs = {name: self.create_publisher(TeleopPacket, dst, 100)
                     for name, (_, _, dst) in DIRECTIONS.items()}
        for name, (_, src, _) in DIRECTIONS.items():
            self.create_subscription(TeleopPacket, src, lambda m, d=name: self._on_packet(d, m), 100,
                                     raw=True)
        self.stats_pub = self.create_publisher(RelayStats, "/relay/stats", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.now_ns = 0                             # the latest delivery time used (node clock)
        # lockstep: sim time from 0 (channel times = stamps); realtime: from this node's start
        self.base_ns = 0 if self.lockstep else self.get_clock().now().nanoseconds
        self.ticks = 0
        if self.lockstep:
            self._subscribe_clock()
            # after the deliveries of each tick: the controllers (or phantom_sim) wait for it
            # (their lockstep_wait_relay), so the packets due at t_k are ahead of answer k
            self.tick_pub = self.create_publisher(ClockMsg, "/relay/tick", 10)
        else:
            self.create_timer(1.0 / self.get_parameter("delivery_rate_hz").value, self._on_timer)
        self.create_timer(1.0 / self.get_parameter("stats_rate_hz").value, self._publish_stats)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"link {self.source} ({'lockstep: on /clock' if self.lockstep else 'realtime'})")

    # --- data -------------------------------------------------------------------------
    def _s(self, ns: int) -> float:
        """Channel time (s): ns since ``base_ns``, so that float seconds keep ns resolution
        (wall-clock epoch seconds as a float only resolve ~0.2 us)."""
        return (ns - self.base_ns) / 1e9

    @guarded
    def _on_packet(self, direction: str, data: bytes) -> None:
        try:
            msg = decode_packet(data)
        except MalformedCdrError as exc:
            self.rejected[direction]["malformed"] += 1
            self.last_rejection = f"{direction}: not a TeleopPacket: {exc}"
            return
        send_ns = _ns(msg.send_stamp)
        problem = stamp_problem(send_ns, now_ns(self), self._tol_ns, self._max_age_ns)
        if problem is not None:                       # a future one would hold its FIFO for good
            self.rejected[direction][problem[0]] += 1
            self.last_rejection = f"{direction}: seq {msg.seq} {problem[0]}: send {problem[1]}"
            return
        if split_seq(msg.seq)[0] > MAX_EPOCH:         # no sender of this package makes such a seq
            self.rejected[direction]["seq"] += 1
            self.last_rejection = f"{direction}: seq {msg.seq} has no valid session epoch"
            return
        fields = {k: getattr(msg, k) for k in _PACKET_KINDS}
        n = self._n if self._n is not None else len(msg.position)
        problem = check_fields({k: n for k in fields}, self._bounds, fields)
        if problem is not None:                       # garbage never enters (or delays) a channel
            self.rejected[direction]["fields"] += 1
            self.last_rejection = f"{direction}: seq {msg.seq}: {problem[1]}"
            return
        t_send = self._s(send_ns)
        self.channels[direction].send(Packet(int(msg.seq), t_send, {"msg": data}), t_send)
        if not self.lockstep:                       # already due (zero delay): at once
            self.deliver(self.get_clock().now().nanoseconds)

    def deliver(self, now_ns: int) -> int:
        """Forward every packet whose arrival is <= ``now_ns`` (node-clock ns), stamped with it;
        returns how many."""
        now_ns = max(int(now_ns), self.now_ns)      # never deliver "into the past"
        self.now_ns = now_ns
        t = self._s(now_ns)
        sec, nsec = divmod(now_ns, 1_000_000_000)
        count = 0
        for direction, ch in self.channels.items():
            pub = self.pubs[direction]
            for p in ch.receive(t):
                pub.publish(restamp(p.data["msg"], sec, nsec))
                count += 1
        return count

    def _subscribe_clock(self) -> None:
        """Lockstep: one /clock subscription sets the node clock and then delivers (rclpy's
        TimeSource would take every /clock through a second one of its own: one delivery more
        per step, and no order between the clock update and the deliveries). Without access to
        the TimeSource (another rclpy) the relay subscribes beside it, as before."""
        ts = getattr(self, "_time_source", None)
        own = getattr(ts, "_clock_sub", None)
        if own is None:
            self.create_subscription(ClockMsg, "/clock", self._on_clock, 10)
            return
        self.destroy_subscription(own)
        ts._clock_sub = None

        def on_clock(msg: ClockMsg) -> None:
            ts.clock_callback(msg)                  # the node clock reads t_k, then its deliveries
            self._on_clock(msg)

        self.create_subscription(ClockMsg, "/clock", on_clock, 10)

    @guarded
    def _on_clock(self, msg: ClockMsg) -> None:
        self.ticks += 1
        t_ns = _ns(msg.clock)
        self.deliver(t_ns)
        self.tick_pub.publish(encode_clock(t_ns))     # the Clock message, as CDR bytes

    @guarded
    def _on_timer(self) -> None:
        self.ticks += 1
        self.deliver(self.get_clock().now().nanoseconds)

    # --- reporting --------------------------------------------------------------------
    @guarded
    def _publish_stats(self) -> None:
        stamp = self.get_clock().now().to_msg()
        nan = math.nan
        for direction, ch in self.channels.items():
            s = ch.stats
            m = RelayStats()
            m.header.stamp = stamp
            m.direction = direction
            m.sent, m.delivered, m.dropped = s.sent, s.delivered, s.dropped
            m.delay_min = nan if s.delay_min is None else s.delay_min
            m.delay_mean = nan if s.delay_mean is None else s.delay_mean
            m.delay_max = nan if s.delay_max is None else s.delay_max
            m.delay_last = nan if s.delay_last is None else s.delay_last
            self.stats_pub.publish(m)

    @guarded
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = self.source
        status.level, status.message = DiagnosticStatus.OK, "ok"
        problems, graph = graph_health(self, {"/master/outbound": 1, "/slave/outbound": 1})
        dropped = sum(sum(r.values()) for r in self.rejected.values())
        if dropped:
            status.level = DiagnosticStatus.WARN
            status.message = f"{dropped} packets dropped at the input (stamp off the clock)"
        if problems:
            status.level = DiagnosticStatus.ERROR
            status.message = "; ".join([status.message] + problems)
        values = {"mode": "lockstep" if self.lockstep else "realtime", "ticks": self.ticks,
                  **{f"{d}_rejected_{k}": v for d, r in self.rejected.items() for k, v in r.items()},
                  "last_rejection": self.last_rejection, **graph, **callback_error_values(self)}
        for direction, ch in self.channels.items():
            s = ch.stats
            for k in ("sent", "delivered", "delivered_unique", "dropped", "in_flight"):
                values[f"{direction}_{k}"] = getattr(s, k)
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(DelayRelayNode, args)


if __name__ == "__main__":
    main()
