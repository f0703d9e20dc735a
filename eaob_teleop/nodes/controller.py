"""``controller`` node: one side's bilateral law, ``estimate`` + ``inbound`` in, ``torque_cmd`` +
``outbound`` out.

Thin: the law is :func:`eaob_teleop.control.build_law` on the scenario's ``controller`` section
(gains, type), with the scenario's model and the delay bounds of its ``channel`` section (for the
law's stability checks), exactly as :func:`eaob_teleop.run.bilateral.run_bilateral` builds it;
remote data reach it only as :class:`eaob_teleop.control.RemoteSample`; input checks are
:class:`eaob_teleop.safety.InputGate` (estimates) and :class:`eaob_teleop.safety.PacketGate`
(packets), with :class:`eaob_teleop.safety.PhysicalBounds` of the model. This module only
translates messages and parameters.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``estimate`` (eaob_teleop_msgs/Estimate): the side's observer output for sample k.
  Rejected (counted, no command: the device's watchdog acts): a wrong size of any field a law
  reads, NaN/inf, a value outside the physical bounds, a stamp ahead of the node clock by more
  than ``future_tolerance_s`` or older than ``max_estimate_age_s``, not newer than the last.
  ``healthy = false``: the law's safe torque (counted ``unhealthy_estimates``; "waiting for a
  healthy estimate").
  Taken raw and decoded by :func:`eaob_teleop.bag.cdr.decode_estimate`: a payload that is no
  Estimate (truncated, big-endian, garbage) is counted (``estimates_malformed``,
  ``last_malformed_estimate``), never answered.
- sub ``inbound`` (eaob_teleop_msgs/TeleopPacket): the other side's packets as the relay (or a
  real network) delivers them. Rejected (counted, never used): a wrong size, NaN/inf, out of
  bounds, a send stamp ahead of the clock or not newer than the last accepted, a seq without a
  valid session epoch or whose counter jumped further than the stamps allow. A packet of a new
  session (the other controller restarted) is accepted at once (``packet_sessions``).
  Taken raw and decoded by :func:`eaob_teleop.bag.cdr.decode_packet`: a payload that is no
  TeleopPacket is counted (``packets_malformed``, ``last_malformed_packet``), never used.
- sub ``ready`` (std_msgs/Bool, reliable + transient_local): this side's device; with an
  ``auth_key_file``, ``ready_signed`` (eaob_teleop_msgs/Ready, the device's signed word) instead.
- Authentication (``auth_key_file``: the per-session secret both sites read; network/auth.py):
  outgoing packets carry ``mac``, torque commands their code in ``header.frame_id``; an inbound
  packet that is unsigned or wrongly signed is refused before the packet gate
  (``packets_unsigned``, ``packets_bad_mac``), a replayed one is not newer (the gate's
  ``out_of_order``). Without a key nothing is signed or checked, said once in the log.
- sub ``/relay/tick`` (rosgraph_msgs/Clock), lockstep with ``lockstep_wait_relay`` only (what
  run_all.sh sets): estimate k is answered once the relay's tick k has come, i.e. after the
  relay published every packet due at t_k (see delay_relay). The relay's forward then runs beside
  the encoder -> device -> observer chain instead of before it (phantom_sim no longer holds the
  sample for the tick: two sequential hops fewer per step); a tick ahead of the node clock by more
  than ``future_tolerance_s`` is refused (``relay_ticks_rejected``), a missing one waited for
  ``relay_tick_timeout_s`` of wall time (``relay_tick_timeouts``).
- pub ``torque_cmd`` (sensor_msgs/JointState, sent as CDR bytes: ``effort`` = T_c saturated to ``output_torque_limit``, ``header.stamp`` = the estimate's
  stamp, which is what the device and the lockstep simulator match on).
- pub ``outbound`` (eaob_teleop_msgs/TeleopPacket, sent as CDR bytes: bag.cdr.PacketEncoder): ``seq`` = ``make_seq(epoch, k)``: the
  counter k = 0, 1, 2, ... per estimate under a per-start session epoch (the first estimate's
  time in ms: 0 in a lockstep graph, so the seqs are the offline runner's 0, 1, 2, ...);
  ``send_stamp`` = ``header.stamp`` = the estimate's stamp, ``position`` / ``velocity`` /
  ``acceleration`` / ``torque`` = the estimate's q, qd, qdd and external torque ``te`` (the
  package's sign convention: a packet's torque is the sender's ``est.te``, see
  :mod:`eaob_teleop.control`). A side whose device went from ready to not ready (e-stop)
  withholds its packets, so the other side's link goes quiet and it falls back to its safe torque.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz of the node clock: engaged /
  engaging (ramp) / waiting for what ("the link (no packet for X s: link lost)" included), every
  counter and the last rejection of each gate, ``disengagements`` and the stamps (s) of the
  estimates at which the coupling last went to the safe torque and last came back
  (``last_disengaged_at_s``, ``last_engaged_at_s``; -1 = never), so a bag says when a link was lost; ERROR for a duplicate node or a second publisher
  on ``estimate`` / ``inbound``.

Per estimate k (stamp t_k): every inbound packet already queued is taken first (a burst the
relay delivered at one tick is used whole, not one packet per executor wait), then the packet k
goes out (like the offline runner, which sends before it reads), then
T_c,k = ``law.torque(est_k, remote, t_k)`` where ``remote`` is the newest accepted inbound packet
with age ``t_k - send_stamp``, or None until this side's device has reported ``ready``. The law
engages (see :meth:`eaob_teleop.control.BilateralLaw.torque`) once a usable packet is there: at
once if that does not step the torque by more than ``engage_max_step``, else ramped in over
``engage_ramp_s``; it falls back to the safe torque ``g(q_hat) - B qd_hat`` when the newest
packet is older than ``max_packet_age_s`` (the liveness ``link_timeout_s`` when the scenario sets
no ``controller.max_age_s``), and /diagnostics says why.

Parameters (ParameterDescriptor each): read-only ``role``, ``scenario``, ``scenario_overrides``
and the safety settings (``future_tolerance_s``, ``max_estimate_age_s``, ``position_margin``,
``max_velocity``, ``max_acceleration``, ``max_torque``, ``engage_ramp_s``, ``engage_max_step``,
``output_torque_limit``: the law's torque is saturated to it per joint before it is sent,
counted ``torques_saturated``; 0, the default, = none; config/nodes sets the device's 1 N m
maximum, so a lagging law's transient reaches the device as its maximum instead of a command it
must reject);
settable at run time, within [0, 5] s: ``max_packet_age_s`` (0 = the scenario's
``controller.max_age_s``) and ``link_timeout_s`` (0 = twice the channel's upper delay bound,
at least 0.25 s). ``use_sim_time`` cannot be changed on a running node.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from eaob_teleop_msgs.msg import Estimate as EstimateMsg
from eaob_teleop_msgs.msg import Ready as ReadyMsg
from eaob_teleop_msgs.msg import TeleopPacket

from ..bag.cdr import JointStateEncoder, MalformedCdrError, PacketEncoder, PacketView, decode_estimate, decode_packet
from ..scenario import assemble, load_scenario
from ..control import ENGAGE_RAMP_S, RemoteSample
from ..estimation.base import Estimate
from ..network.auth import RequestGuard, command_tag, packet_mac, verify_packet, verify_ready
from ..safety import BOUND_DEFAULTS, InputGate, PacketGate, PhysicalBounds, make_seq, session_epoch
from .runtime import (accept_cli_values, callback_error_values, declare_auth_key, declare_from_scenario,
                      declare_input_depth, graph_health, guarded, lock_use_sim_time, now_ns,
                      publish_diagnostics, run_node, SkipCounter)
from .runtime import stamp_ns as _ns

__all__ = ["ControllerNode", "main", "estimate_from_msg", "READY_QOS"]

#: same QoS as the device's ``ready`` publisher (late joiners get the last value)
READY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def estimate_from_msg(msg: EstimateMsg) -> Estimate:
    """eaob_teleop_msgs/Estimate -> the core :class:`~eaob_teleop.estimation.base.Estimate`."""
    a = np.asarray
    return Estimate(q=a(msg.position, dtype=float), qd=a(msg.velocity, dtype=float),
                    qdd=a(msg.acceleration, dtype=float), te=a(msg.external_torque, dtype=float),
                    tf=a(msg.friction_torque, dtype=float), theta=a(msg.theta, dtype=float),
                    vv=a(msg.viscous, dtype=float), vc=a(msg.coulomb, dtype=float),
                    nis=float(msg.nis), contact=bool(msg.contact), healthy=bool(msg.healthy))


#: largest max_packet_age_s / link_timeout_s accepted at run time (s)
MAX_LINK_AGE_S = 5.0

#: read-only safety parameters: name -> (default or None = from the scenario, description)
_SAFETY = {
    "future_tolerance_s": (None, "an estimate or packet stamped later than the node clock plus "
                                 "this (s) is rejected; default 5 control periods"),
    "max_estimate_age_s": (0.05, "an estimate older than this on the node clock (s) is rejected "
                                 "(no command: the device's watchdog acts)"),
    "position_margin": (BOUND_DEFAULTS["position_margin"],
                        "positions beyond the model's joint range by more than this (rad) are rejected"),
    "max_velocity": (BOUND_DEFAULTS["max_velocity"], "|velocity| above this (rad/s) is rejected"),
    "max_acceleration": (BOUND_DEFAULTS["max_acceleration"], "|acceleration| above this (rad/s^2) is rejected"),
    "max_torque": (BOUND_DEFAULTS["max_torque"], "|torque| (external, friction, packet) above this "
                                                 "(N m) is rejected"),
    "engage_ramp_s": (ENGAGE_RAMP_S, "engage: the coupling ramps in over this time (s) unless "
                                     "the law's torque is within engage_max_step of the safe torque"),
    "engage_max_step": (None, "engage: largest torque step (N m) taken at once; default 10 % of "
                              "the law's tau_max (0.1 N m without one)"),
}


class ControllerNode(Node):
    """The controller node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        ro = dict(read_only=True)
        self.declare_parameter("role", "master", ParameterDescriptor(
            description="master | slave: which side's law (and gains) of the scenario", **ro))
        self.declare_parameter("scenario", "phantom_3dof_delayed", ParameterDescriptor(
            description="scenario name (config/scenarios/NAME.yaml) or path; its controller "
                        "section gives the law and gains, its model the dynamics, its channel "
                        "the delay bounds of the stability checks", **ro))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)", **ro))
        self.role = self.get_parameter("role").value
        if self.role not in ("master", "slave"):
            raise ValueError(f"role: expected master or slave, got {self.role!r}")
        try:
            overrides = [s for s in self.get_parameter("scenario_overrides").value if s]
        except ParameterUninitializedException:        # not given: no overrides
            overrides = []
        self.cfg = load_scenario(self.get_parameter("scenario").value, overrides=overrides)
        d = self.cfg.data
        if "controller" not in d or "channel" not in d:
            raise ValueError(f"scenario {self.cfg.name!r}: a bilateral scenario (controller and "
                             "channel sections) is needed")
        self.model = self.cfg.build_model()
        self.law = assemble.build_law(self.cfg, self.role, self.model)
        self._scenario_max_age = self.law.max_age_s
        self._default_link_timeout = self.law.link_timeout_s
        self._declare_structure()
        # 0 keeps the scenario's value; the description says what that value is
        age = "none" if self._scenario_max_age is None else f"{self._scenario_max_age:g} s"
        link = "none" if self._default_link_timeout is None else f"{self._default_link_timeout:g} s"
        age_range = [FloatingPointRange(from_value=0.0, to_value=MAX_LINK_AGE_S)]
        self.declare_parameter("max_packet_age_s", 0.0, ParameterDescriptor(
            description="a remote packet older than this (s) counts as none (safe output); 0 = "
                        f"the scenario's controller.max_age_s (scenario {self.cfg.name}: {age}), "
                        "else link_timeout_s", floating_point_range=age_range))
        self.declare_parameter("link_timeout_s", 0.0, ParameterDescriptor(
            description="liveness: no usable remote packet for this long (s) = link lost (safe "
                        "output, reported); 0 = twice the channel's upper delay bound, >= 0.25 s "
                        f"(scenario {self.cfg.name}: {link})", floating_point_range=age_range))
        self._apply_max_age(self.get_parameter("max_packet_age_s").value)
        self._apply_link_timeout(self.get_parameter("link_timeout_s").value)
        defaults = dict(future_tolerance_s=5.0 * self.cfg.dt, engage_max_step=self.law.engage_max_step)
        for name, (default, desc) in _SAFETY.items():
            self.declare_parameter(name, float(defaults.get(name, default)),
                                   ParameterDescriptor(description=desc, **ro))
        sp = {name: float(self.get_parameter(name).value) for name in _SAFETY}
        for name, v in sp.items():
            if not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"{name}: expected a finite value > 0, got {v!r}")
        self._future_tol_ns = int(sp["future_tolerance_s"] * 1e9)
        self.declare_parameter("output_torque_limit", 0.0, ParameterDescriptor(
            description="|T_c,i| is saturated to this (N m, every joint) before it is sent; at "
                        "most the device's max_torque_limits, which rejects a command beyond it "
                        "as a bad message (config/nodes: 1.0); 0 = no saturation", **ro))
        lim = float(self.get_parameter("output_torque_limit").value)
        if not math.isfinite(lim) or lim < 0.0:
            raise ValueError(f"output_torque_limit: expected a finite value >= 0, got {lim!r}")
        self._out_limit = lim if lim > 0.0 else math.inf
        self.law.engage_ramp_s = sp["engage_ramp_s"]
        self.law.engage_max_step = sp["engage_max_step"]
        self.declare_parameter("lockstep_wait_relay", False, ParameterDescriptor(
            description="lockstep: answer estimate k only once the delay_relay's /relay/tick k has "
                        "come (it follows the relay's deliveries due at t_k), so the packets of "
                        "step k are in before its torque; a tick that does not come within "
                        "relay_tick_timeout_s (wall) is counted (relay_tick_timeouts) and the "
                        "estimate answered without it", **ro))
        self.declare_parameter("relay_tick_timeout_s", 0.5, ParameterDescriptor(
            description="lockstep_wait_relay: wall time to wait for the relay's tick (s); below "
                        "phantom_sim's lockstep_timeout_s, so a step is answered before the "
                        "simulator gives up on it", **ro))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        lock_use_sim_time(self)
        self._key = declare_auth_key(self, "teleop packets and torque commands")

        n, m = self.model.n, self.model.n_theta
        self.n = n
        self.bounds = PhysicalBounds.for_model(
            self.model, position_margin=sp["position_margin"], max_velocity=sp["max_velocity"],
            max_acceleration=sp["max_acceleration"], max_torque=sp["max_torque"])
        self.est_gate = InputGate(
            {"position": n, "velocity": n, "acceleration": n, "external_torque": n,
             "friction_torque": n, "theta": m, "viscous": n, "coulomb": n},
            max_gap_s=math.inf,
            bounds=self.bounds.fields({"position": "position", "velocity": "velocity",
                                       "acceleration": "acceleration", "external_torque": "torque",
                                       "friction_torque": "torque", "theta": "theta",
                                       "viscous": "torque", "coulomb": "torque"}),
            future_tolerance_s=sp["future_tolerance_s"], max_age_s=sp["max_estimate_age_s"])
        self.pkt_gate = PacketGate(
            {"position": n, "velocity": n, "acceleration": n, "torque": n},
            self.bounds.fields({"position": "position", "velocity": "velocity",
                                "acceleration": "acceleration", "torque": "torque"}),
            period_s=self.cfg.dt, future_tolerance_s=sp["future_tolerance_s"])
        self._remote: PacketView | None = None
        self._remote_send_ns = 0
        self._ready: bool | None = None           # the device's last word (None: not heard yet)
        self._was_ready = False
        self._lockstep = bool(self.get_parameter("use_sim_time").value)   # late_deliveries only then
        self.counts = {"estimates": 0, "torques": 0, "engaged_steps": 0, "safe_steps": 0, "disengagements": 0,
                       "stale_steps": 0, "link_lost_steps": 0, "unhealthy_estimates": 0,
                       "packets_sent": 0, "packets_withheld": 0, "late_deliveries": 0,
                       "non_finite_torque": 0, "torques_saturated": 0,
                       "packets_unsigned": 0, "packets_bad_mac": 0, "ready_rejected": 0,
                       "relay_tick_waits": 0, "relay_tick_timeouts": 0, "relay_ticks_rejected": 0,
                       "packets_malformed": 0}
        self.last_malformed_packet = ""
        self.last_ready_rejection = ""
        self._last_est_ns: int | None = None
        self._epoch: int | None = None   # this start's session: from its first estimate's time
        self._seq = 0
        self.engaged = False
        #: stamps (s) of the estimates at which the coupling last came in / went to the safe torque
        self._engaged_at = self._disengaged_at = -1.0
        self._last_est_healthy = True

        # packets go out as CDR bytes (bag.cdr.PacketEncoder), header.frame_id = the role
        self._pkt_encoder = PacketEncoder()
        # torque_cmd goes out as CDR bytes (bag.cdr.JointStateEncoder): the physical joints, as
        # the device's, and effort only
        self._cmd_names = list(self.model.joint_names)
        self._cmd_encoder = JointStateEncoder(self._cmd_names)
        self.torque_pub = self.create_publisher(JointState, "torque_cmd", 10)
        self.out_pub = self.create_publisher(TeleopPacket, "outbound", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.input_depth = declare_input_depth(self)
        self.skips = SkipCounter()                # estimates the latest-wins input never took
        # raw: decoded here (bag.cdr.decode_estimate), a payload that is no Estimate is counted
        self.skips.subscribe(self, EstimateMsg, "estimate", self._on_estimate, self.input_depth,
                             decode=decode_estimate)
        # raw: decoded here (bag.cdr.decode_packet), a payload that is no packet is counted
        self._inbound_sub = self.create_subscription(TeleopPacket, "inbound", self._on_inbound_raw, 10,
                                                     raw=True)
        if self._key is None:
            self.create_subscription(Bool, "ready", self._on_ready, READY_QOS)
        else:                               # only the device's signed word (a stranger's Bool is moot)
            self._ready_guard = RequestGuard()
            self.create_subscription(ReadyMsg, "ready_signed", self._on_ready_signed, READY_QOS)
        # lockstep: the relay's newest tick (ns), and the estimate that waits for its tick
        self._tick_ns = -1
        self._waiting: tuple[EstimateMsg, int, int] | None = None    # (msg, stamp ns, wall ns)
        self._tick_gate = self._lockstep and bool(self.get_parameter("lockstep_wait_relay").value)
        if self._tick_gate:
            tmo = float(self.get_parameter("relay_tick_timeout_s").value)
            if not math.isfinite(tmo) or tmo <= 0.0:
                raise ValueError(f"relay_tick_timeout_s: expected a finite value > 0, got {tmo!r}")
            self._tick_timeout_ns = int(tmo * 1e9)
            self._wall = Clock(clock_type=ClockType.STEADY_TIME)
            self._tick_sub = self.create_subscription(ClockMsg, "/relay/tick", self._on_relay_tick, 10)
            self._links_up = False
            self.create_timer(min(0.05, tmo / 5), self._check_tick_timeout, clock=self._wall)
        self.create_timer(1.0, self._publish_diagnostics)

    # --- parameters -------------------------------------------------------------------
    def _declare_structure(self) -> None:
        """What runs, as read-only parameters with the scenario as their source: the model, the
        law (the controller section's ``type``) and its ``variant`` where the law has one."""
        src = f"scenario {self.cfg.name}"
        spec = self.cfg.data["controller"]
        declare_from_scenario(self, "model", self.model.name, f"{src}, model", "robot model")
        declare_from_scenario(self, "law", str(spec.get("type", "")), f"{src}, controller.type",
                              "bilateral control law (eaob_teleop.control)")
        variant = getattr(self.law, "variant", None)
        if variant is not None:
            declare_from_scenario(self, "variant", str(variant), f"{src}, controller.variant",
                                  "the law's variant")

    def _apply_max_age(self, value: float) -> None:
        self.law.max_age_s = float(value) if value > 0.0 else self._scenario_max_age

    def _apply_link_timeout(self, value: float) -> None:
        self.law.link_timeout_s = float(value) if value > 0.0 else self._default_link_timeout

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in ("max_packet_age_s", "link_timeout_s"):
                v = p.value
                if not isinstance(v, float) or not math.isfinite(v) or not 0.0 <= v <= MAX_LINK_AGE_S:
                    reason = f"{p.name}: expected a number in [0, {MAX_LINK_AGE_S:g}] s, got {v!r}"
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name == "max_packet_age_s":
                self._apply_max_age(p.value)
            elif p.name == "link_timeout_s":
                self._apply_link_timeout(p.value)

    # --- inputs -----------------------------------------------------------------------
    @guarded
    def _on_ready_signed(self, msg: ReadyMsg) -> None:
        """The device's signed readiness: its code (network/auth.py ``ready_mac``, this side's role)
        right and its stamp newer than the last accepted one and within 5 s of the wall clock."""
        ns = _ns(msg.stamp)
        why = (None if verify_ready(self._key, msg.mac, self.role, ns, msg.ready)
               else "wrong authentication code")
        why = why or self._ready_guard.problem(ns, time.time_ns())
        if why is not None:
            self.counts["ready_rejected"] += 1
            self.last_ready_rejection = f"ready_signed: {why}"
            return
        self._set_ready(msg.ready)

    def _on_ready(self, msg: Bool) -> None:
        self._set_ready(msg.data)

    def _set_ready(self, ready: bool) -> None:
        self._ready = bool(ready)
        self._was_ready = self._was_ready or self._ready

    @guarded
    def _on_inbound_raw(self, data: bytes) -> None:
        try:
            msg = decode_packet(data)
        except MalformedCdrError as exc:          # a stranger's bytes: a count, never a packet
            self.counts["packets_malformed"] += 1
            self.last_malformed_packet = f"inbound: {exc}"
            return
        self._on_inbound(msg)

    def _on_inbound(self, msg: PacketView) -> None:
        ns = _ns(msg.send_stamp)
        if self._key is not None and not self._authentic(msg, ns):
            return                                  # rejected, counted; never reaches the gate
        if not self.pkt_gate.check(now_ns(self), int(msg.seq), ns, position=msg.position,
                                   velocity=msg.velocity, acceleration=msg.acceleration,
                                   torque=msg.torque):
            return                                  # rejected, counted; never used
        # a delivery stamped (header.stamp) at or before an estimate already answered came too
        # late for that step (lockstep: the relay's /clock tick lost the race; see delay_relay)
        if (self._lockstep and self._last_est_ns is not None
                and _ns(msg.header.stamp) <= self._last_est_ns):
            self.counts["late_deliveries"] += 1
        self._remote = msg
        self._remote_send_ns = ns

    def _authentic(self, msg: PacketView, ns: int) -> bool:
        """With a session key: the packet's ``mac`` is its code (network/auth.py), else counted
        as unsigned or bad and refused before the packet gate (so a forgery never advances the
        accepted seq). A replay of a signed packet is the gate's (seq not newer)."""
        if not msg.mac:
            self.counts["packets_unsigned"] += 1
            self.pkt_gate.rejected.last_reason = "unsigned packet (a session key is configured)"
            return False
        if not verify_packet(self._key, msg.mac, msg.header.frame_id, msg.seq, ns, msg.position,
                             msg.velocity, msg.acceleration, msg.torque):
            self.counts["packets_bad_mac"] += 1
            self.pkt_gate.rejected.last_reason = (f"packet seq {msg.seq} from {msg.header.frame_id!r}: "
                                                  "wrong authentication code")
            return False
        return True

    def _drain_inbound(self) -> None:
        """Take every inbound packet already queued, before an estimate is answered.

        An executor takes one message per subscription per wait, so when the relay delivers a
        burst at one tick (FIFO holding releases several packets at once) the estimate of that
        step could otherwise be answered between two packets of the burst, with an older
        packet than the channel delivered (lockstep: not the offline runner's ``latest(t_k)``).
        """
        h = self._inbound_sub.handle
        while True:
            with h:
                taken = h.take_message(TeleopPacket, True)
            if taken is None:
                return
            self._on_inbound_raw(taken[0])

    def _remote_sample(self, t_ns: int) -> RemoteSample | None:
        r = self._remote
        if r is None:
            return None
        return RemoteSample(np.asarray(r.position, dtype=float), np.asarray(r.velocity, dtype=float),
                            np.asarray(r.acceleration, dtype=float), np.asarray(r.torque, dtype=float),
                            (t_ns - self._remote_send_ns) / 1e9)   # age from integer ns

    @guarded
    def _on_estimate(self, msg: EstimateMsg) -> None:
        ns = _ns(msg.header.stamp)
        ok, _ = self.est_gate.check(ns, now_ns(self), position=msg.position, velocity=msg.velocity,
                                    acceleration=msg.acceleration,
                                    external_torque=msg.external_torque,
                                    friction_torque=msg.friction_torque, theta=msg.theta,
                                    viscous=msg.viscous, coulomb=msg.coulomb)
        if not ok:
            return                                    # no command: the device's watchdog acts
        if self._tick_gate and (self._tick_ns < ns or not self._links_matched()):
            # the relay's deliveries of t_k not yet in (or the relay cannot hear us yet)
            if self._waiting is not None:             # an older one still waits: answer it first
                self.counts["relay_tick_timeouts"] += 1
                self._answer(*self._waiting[:2])
            self.counts["relay_tick_waits"] += 1
            self._waiting = (msg, ns, self._wall.now().nanoseconds)
            return
        self._answer(msg, ns)

    @guarded
    def _on_relay_tick(self, msg: ClockMsg) -> None:
        """The relay has delivered every packet due at the tick's time: the estimate of that
        step (or an older one) waiting for it is answered now. A tick ahead of this node's clock
        by more than ``future_tolerance_s`` is nobody's (the relay ticks on /clock): ignored,
        counted, so a stranger cannot hold the gate open for later steps."""
        t = _ns(msg.clock)
        if t > now_ns(self) + self._future_tol_ns:
            self.counts["relay_ticks_rejected"] += 1
            return
        self._tick_ns = max(self._tick_ns, t)
        self._release_waiting()

    def _links_matched(self) -> bool:
        """Lockstep gate: DDS has matched this controller's links with the relay: every
        discovered subscriber of ``outbound`` (the relay, the recorder) matched our writer, and
        ``inbound`` and ``/relay/tick`` each matched a writer. The graph can show a node before
        its endpoints are matched pairwise (the simulator sees the graph up, but the first packets
        of a loaded start were lost between a site and the relay); once true, it stays true."""
        if not self._links_up:
            out = self.out_pub
            self._links_up = (0 < self.count_subscribers(out.topic_name) <= out.get_subscription_count()
                              and self._inbound_sub.get_publisher_count() > 0
                              and self._tick_sub.get_publisher_count() > 0)
        return self._links_up

    def _release_waiting(self) -> None:
        w = self._waiting
        if w is not None and w[1] <= self._tick_ns and self._links_matched():
            self._waiting = None
            self._answer(w[0], w[1])

    @guarded
    def _check_tick_timeout(self) -> None:
        self._release_waiting()                        # the links may have matched since
        w = self._waiting
        if w is not None and self._wall.now().nanoseconds - w[2] > self._tick_timeout_ns:
            self._waiting = None
            self.counts["relay_tick_timeouts"] += 1
            why = ("no /relay/tick" if self._links_matched() else
                   "the links to the relay (outbound, inbound, /relay/tick) not matched")
            self.get_logger().warning(
                f"{why} for t_k = {w[1] / 1e9:.6f} s within relay_tick_timeout_s; "
                "answering the estimate without it (counted: relay_tick_timeouts)",
                throttle_duration_sec=5.0)
            self._answer(w[0], w[1])

    def _answer(self, msg: EstimateMsg, ns: int) -> None:
        """Estimate ``msg`` (stamp ``ns``, through the gate): packet out, law, torque out."""
        self.counts["estimates"] += 1
        self._drain_inbound()                         # the whole delivered burst, then answer
        self._last_est_ns = ns
        est = estimate_from_msg(msg)
        self._last_est_healthy = est.healthy
        t = ns / 1e9
        # packet k out first (the offline runner sends before it reads the channel); a side
        # whose device went from ready to not ready (e-stop) withholds its packets, so the other
        # side sees its link go quiet and falls back to its safe torque
        if self._was_ready and self._ready is False:
            self.counts["packets_withheld"] += 1
        else:
            if self._epoch is None:               # (the clock is checked: within the tolerance)
                self._epoch = session_epoch(max(ns, now_ns(self)))
            seq = make_seq(self._epoch, self._seq)
            vectors = (msg.position, msg.velocity, msg.acceleration, msg.external_torque)
            mac = "" if self._key is None else packet_mac(self._key, self.role, seq, ns, *vectors)
            st = msg.header.stamp
            self.out_pub.publish(self._pkt_encoder.encode(st.sec, st.nanosec, self.role, seq, st.sec,
                                                          st.nanosec, vectors, mac))
            self._seq += 1
            self.counts["packets_sent"] += 1
        remote = self._remote_sample(ns)
        limit = self.law.packet_age_limit
        if remote is not None and limit is not None and remote.age_s > limit:
            self.counts["stale_steps"] += 1
            if self.law.max_age_s is None:
                self.counts["link_lost_steps"] += 1
        if not est.healthy:
            self.counts["unhealthy_estimates"] += 1
        tau = self.law.torque(est, remote if self._ready else None, t)
        if self.law.engaged != self.engaged:          # when the coupling went and came (the bags)
            if self.engaged:
                self.counts["disengagements"] += 1
                self._disengaged_at = t
            else:
                self._engaged_at = t
        self.engaged = self.law.engaged
        if self.engaged:
            self.counts["engaged_steps"] += 1
        else:
            self.counts["safe_steps"] += 1
        if not np.all(np.isfinite(tau)):
            self.counts["non_finite_torque"] += 1
            return                                    # never to the device; its watchdog acts
        lim = self._out_limit
        if np.any(np.abs(tau) > lim):                 # actuator saturation, counted
            tau = np.clip(tau, -lim, lim)
            self.counts["torques_saturated"] += 1
        effort = np.asarray(tau, dtype=float).tolist()
        # with a session key the device takes only its own controller's commands: the code rides
        # in frame_id (a JointState has no other free field; network/auth.py)
        frame_id = (msg.header.frame_id if self._key is None
                    else command_tag(self._key, self.role, ns, self._cmd_names, effort))
        st = msg.header.stamp
        self.torque_pub.publish(self._cmd_encoder.encode(st.sec, st.nanosec, frame_id, (), (), effort))
        self.counts["torques"] += 1

    # --- diagnostics ------------------------------------------------------------------
    def _waiting_for(self) -> list[str]:
        why = []
        if not self._ready:
            why.append("device ready")
        if self._remote is None:
            why.append("a remote packet")
        elif self._last_est_ns is not None:
            age = (self._last_est_ns - self._remote_send_ns) / 1e9
            limit = self.law.packet_age_limit
            if limit is not None and age > limit:
                why.append(f"the link (no packet for {age:.3f} s > {limit:g} s: link lost)")
        if not self._last_est_healthy:
            why.append("a healthy estimate")
        return why

    @guarded
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = f"{self.law.name} ({self.role}, {self.cfg.name})"
        if self.engaged:
            status.level = DiagnosticStatus.OK
            status.message = "engaged" if self.law.blend >= 1.0 else f"engaging (ramp {self.law.blend:.2f})"
        else:
            why = self._waiting_for()
            status.level = DiagnosticStatus.WARN
            status.message = ("waiting for " + " and ".join(why) if why else "waiting for an estimate") \
                + ": safe torque (gravity compensation + damping)"
        problems, graph = graph_health(self, {"estimate": 1, "inbound": 1})
        if problems:
            status.level = DiagnosticStatus.ERROR
            status.message = "; ".join([status.message] + problems)
        values = {"engaged": self.engaged, "blend": round(self.law.blend, 4),
                  "last_engaged_at_s": self._engaged_at, "last_disengaged_at_s": self._disengaged_at,
                  "skipped_samples": self.skips.skipped, "input_depth": self.input_depth,
                  "estimates_malformed": self.skips.malformed,
                  "last_malformed_estimate": self.skips.last_malformed,
                  "last_malformed_packet": self.last_malformed_packet,
                  "device_ready": self._ready, **self.counts, **self.pkt_gate.counts(),
                  **{"estimates_" + k: v for k, v in self.est_gate.rejected.as_dict().items()},
                  "session_epoch": -1 if self._epoch is None else self._epoch,
                  "last_remote_seq": -1 if self.pkt_gate.counter is None
                  else make_seq(self.pkt_gate.epoch, self.pkt_gate.counter),
                  "max_packet_age_s": self.law.max_age_s, "link_timeout_s": self.law.link_timeout_s,
                  "engagements": self.law.engagements, "ramped_engagements": self.law.ramped_engagements,
                  "estimates_rejected_total": self.est_gate.rejected.total,
                  "last_estimate_rejection": self.est_gate.rejected.last_reason,
                  "last_packet_rejection": self.pkt_gate.rejected.last_reason,
                  "last_ready_rejection": self.last_ready_rejection, "authenticated": self._key is not None,
                  "stability_warnings": len(self.law.stability_warnings),
                  **graph, **callback_error_values(self)}
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(ControllerNode, args)


if __name__ == "__main__":
    main()
