"""``controller`` node: one side's bilateral law, ``estimate`` + ``inbound`` in, ``torque_cmd`` +
``outbound`` out.

Thin: the law is :func:`eaob_teleop.control.build_law` on the scenario's ``controller`` section
(gains, type), with the scenario's model and the delay bounds of its ``channel`` section (for the
law's stability checks), exactly as :func:`eaob_teleop.sim.bilateral.run_bilateral` builds it;
remote data reach it only as :class:`eaob_teleop.control.RemoteSample`; input checks are
:class:`eaob_teleop.safety.InputGate`. This module only translates messages and parameters.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``estimate`` (eaob_teleop_msgs/Estimate): the side's observer output for sample k.
- sub ``inbound`` (eaob_teleop_msgs/TeleopPacket): the other side's packets as the relay (or a
  real network) delivers them. A packet with a wrong size, NaN/inf, or a ``seq`` / ``send_stamp``
  not newer than the last accepted one is rejected and counted, never used.
- sub ``ready`` (std_msgs/Bool, reliable + transient_local): this side's device.
- pub ``torque_cmd`` (sensor_msgs/JointState: ``effort`` = T_c, ``header.stamp`` = the estimate's
  stamp, which is what the device and the lockstep simulator match on).
- pub ``outbound`` (eaob_teleop_msgs/TeleopPacket): ``seq`` 0, 1, 2, ... per estimate,
  ``send_stamp`` = ``header.stamp`` = the estimate's stamp, ``position`` / ``velocity`` /
  ``acceleration`` / ``torque`` = the estimate's q, qd, qdd and external torque ``te`` (the
  package's sign convention: a packet's torque is the sender's ``est.te``, see
  :mod:`eaob_teleop.control`).
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz of the node clock.

Per estimate k (stamp t_k): every inbound packet already queued is taken first (a burst the
relay delivered at one tick is used whole, not one packet per executor wait), then the packet k
goes out (like the offline runner, which sends
before it reads), then T_c,k = ``law.torque(est_k, remote, t_k)`` where ``remote`` is the newest
accepted inbound packet with age ``t_k - send_stamp``. Engagement (seed 001's start-up lesson):
the law's remote-driven output is used only when this side's device has reported ``ready`` True
AND a packet of the other side has been accepted; until then (and whenever ``ready`` goes False)
the output is the law's safe torque ``law.torque(est, None, t)`` = ``g(q_hat) - B qd_hat``
(torque-limited as the law says), and /diagnostics says "waiting".

Parameters (ParameterDescriptor each): ``role``, ``scenario`` and ``scenario_overrides`` are
read-only; ``max_packet_age_s`` (s, >= 0; 0 = the scenario's ``controller.max_age_s``, none if
unset) can be set at run time: a packet older than it counts as no packet (safe output).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from eaob_teleop_msgs.msg import Estimate as EstimateMsg
from eaob_teleop_msgs.msg import TeleopPacket

from ..config import load_scenario
from ..control import RemoteSample, build_law
from ..estimation.base import Estimate
from ..network import Link
from ..safety import InputGate
from ._common import run_node, publish_diagnostics

__all__ = ["ControllerNode", "main", "estimate_from_msg", "READY_QOS"]

#: same QoS as the device's ``ready`` publisher (late joiners get the last value)
READY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def estimate_from_msg(msg: EstimateMsg) -> Estimate:
    """eaob_teleop_msgs/Estimate -> the core :class:`~eaob_teleop.estimation.base.Estimate`."""
    a = np.asarray
    return Estimate(q=a(msg.position, dtype=float), qd=a(msg.velocity, dtype=float),
                    qdd=a(msg.acceleration, dtype=float), te=a(msg.external_torque, dtype=float),
                    tf=a(msg.friction_torque, dtype=float), theta=a(msg.theta, dtype=float),
                    vv=a(msg.viscous, dtype=float), vc=a(msg.coulomb, dtype=float),
                    nis=float(msg.nis), contact=bool(msg.contact), healthy=bool(msg.healthy))


class ControllerNode(Node):
    """The controller node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        ro = dict(read_only=True)
        self.declare_parameter("role", "master", ParameterDescriptor(
            description="master | slave: which side's law (and gains) of the scenario", **ro))
        self.declare_parameter("scenario", "phantom_3dof_delayed", ParameterDescriptor(
            description="scenario name (config/scenarios/NAME.yaml) or path; its controller "
                        "section gives the law and gains, its model the dynamics, its channel "
                        "the delay bounds of the stability checks", **ro))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)", **ro))
        self.declare_parameter("max_packet_age_s", 0.0, ParameterDescriptor(
            description="a remote packet older than this (s) counts as none (safe output); "
                        "0 = the scenario's controller.max_age_s (none if unset)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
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
        base_dir = self.cfg.path.parent if self.cfg.path is not None else None
        link = Link.from_spec(d["channel"], self.cfg.seed, key="channel", base_dir=base_dir)
        self.law = build_law(d["controller"], self.model, self.role, delay_bounds=link.delay_bounds)
        self._scenario_max_age = self.law.max_age_s
        self._apply_max_age(self.get_parameter("max_packet_age_s").value)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        n, m = self.model.n, self.model.n_theta
        self.n = n
        self.est_gate = InputGate({"position": n, "velocity": n, "acceleration": n,
                                   "external_torque": n, "theta": m}, max_gap_s=math.inf)
        self.pkt_gate = InputGate({"position": n, "velocity": n, "acceleration": n, "torque": n},
                                  max_gap_s=math.inf)
        self.pkt_seq_rejected = 0
        self._last_seq: int | None = None
        self._remote: TeleopPacket | None = None
        self._remote_send_ns = 0
        self._ready = False
        self._lockstep = bool(self.get_parameter("use_sim_time").value)   # late_deliveries only then
        self.counts = {"estimates": 0, "torques": 0, "engaged_steps": 0, "safe_steps": 0,
                       "stale_steps": 0, "packets_sent": 0, "late_deliveries": 0}
        self._last_est_ns: int | None = None
        self._seq = 0
        self.engaged = False

        # one outgoing message per topic, refilled every estimate (publish() copies it out at once)
        self._pkt = TeleopPacket()
        self._pkt.header.frame_id = self.role
        self._cmd = JointState()
        self.torque_pub = self.create_publisher(JointState, "torque_cmd", 10)
        self.out_pub = self.create_publisher(TeleopPacket, "outbound", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(EstimateMsg, "estimate", self._on_estimate, 10)
        self._inbound_sub = self.create_subscription(TeleopPacket, "inbound", self._on_inbound, 10)
        self.create_subscription(Bool, "ready", self._on_ready, READY_QOS)
        self.create_timer(1.0, self._publish_diagnostics)

    # --- parameters -------------------------------------------------------------------
    def _apply_max_age(self, value: float) -> None:
        self.law.max_age_s = float(value) if value > 0.0 else self._scenario_max_age

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == "max_packet_age_s":
                v = p.value
                if not isinstance(v, float) or not math.isfinite(v) or v < 0.0:
                    reason = f"max_packet_age_s: expected a finite number >= 0, got {v!r}"
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name == "max_packet_age_s":
                self._apply_max_age(p.value)

    # --- inputs -----------------------------------------------------------------------
    def _on_ready(self, msg: Bool) -> None:
        self._ready = bool(msg.data)

    def _on_inbound(self, msg: TeleopPacket) -> None:
        ns = _ns(msg.send_stamp)
        if self._last_seq is not None and msg.seq <= self._last_seq:
            self.pkt_seq_rejected += 1                 # duplicate or overtaken: never used
            return
        ok, _ = self.pkt_gate.check(ns, position=msg.position, velocity=msg.velocity,
                                    acceleration=msg.acceleration, torque=msg.torque)
        if not ok:
            return
        # a delivery stamped (header.stamp) at or before an estimate already answered came too
        # late for that step (lockstep: the relay's /clock tick lost the race; see delay_relay)
        if (self._lockstep and self._last_est_ns is not None
                and _ns(msg.header.stamp) <= self._last_est_ns):
            self.counts["late_deliveries"] += 1
        self._last_seq = int(msg.seq)
        self._remote = msg
        self._remote_send_ns = ns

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
                taken = h.take_message(TeleopPacket, False)
            if taken is None:
                return
            self._on_inbound(taken[0])

    def _remote_sample(self, t_ns: int) -> RemoteSample | None:
        r = self._remote
        if r is None:
            return None
        return RemoteSample(np.asarray(r.position, dtype=float), np.asarray(r.velocity, dtype=float),
                            np.asarray(r.acceleration, dtype=float), np.asarray(r.torque, dtype=float),
                            (t_ns - self._remote_send_ns) / 1e9)   # age from integer ns

    def _on_estimate(self, msg: EstimateMsg) -> None:
        ns = _ns(msg.header.stamp)
        ok, _ = self.est_gate.check(ns, position=msg.position, velocity=msg.velocity,
                                    acceleration=msg.acceleration,
                                    external_torque=msg.external_torque, theta=msg.theta)
        if not ok:
            return                                    # no command: the device's watchdog acts
        self.counts["estimates"] += 1
        self._drain_inbound()                         # the whole delivered burst, then answer
        self._last_est_ns = ns
        est = estimate_from_msg(msg)
        t = ns / 1e9
        # packet k out first (the offline runner sends before it reads the channel)
        pkt = self._pkt
        pkt.header.stamp = msg.header.stamp
        pkt.seq = self._seq
        pkt.send_stamp = msg.header.stamp
        pkt.position = msg.position
        pkt.velocity = msg.velocity
        pkt.acceleration = msg.acceleration
        pkt.torque = msg.external_torque
        self.out_pub.publish(pkt)
        self._seq += 1
        self.counts["packets_sent"] += 1
        remote = self._remote_sample(ns)
        self.engaged = self._ready and remote is not None
        if self.engaged:
            if self.law.max_age_s is not None and remote.age_s > self.law.max_age_s:
                self.counts["stale_steps"] += 1
            tau = self.law.torque(est, remote, t)
            self.counts["engaged_steps"] += 1
        else:
            tau = self.law.torque(est, None, t)       # the law's safe output
            self.counts["safe_steps"] += 1
        if not np.all(np.isfinite(tau)):
            self.counts["non_finite_torque"] = self.counts.get("non_finite_torque", 0) + 1
            return                                    # never to the device; its watchdog acts
        cmd = self._cmd
        cmd.header = msg.header
        cmd.effort = np.asarray(tau, dtype=float).tolist()
        self.torque_pub.publish(cmd)
        self.counts["torques"] += 1

    # --- diagnostics ------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = f"{self.get_namespace().rstrip('/')}/controller"
        status.hardware_id = f"{self.law.name} ({self.role}, {self.cfg.name})"
        if self.engaged:
            status.level, status.message = DiagnosticStatus.OK, "engaged"
        else:
            why = [w for w, missing in (("device ready", not self._ready),
                                        ("a remote packet", self._remote is None)) if missing]
            status.level = DiagnosticStatus.WARN
            status.message = ("waiting for " + " and ".join(why) if why else "waiting for an estimate") \
                + ": safe torque (gravity compensation + damping)"
        pkt = {"packets_accepted": self.pkt_gate.accepted,
               "packets_rejected_seq": self.pkt_seq_rejected,
               **{"packets_" + k: v for k, v in self.pkt_gate.rejected.as_dict().items()},
               **{"estimates_" + k: v for k, v in self.est_gate.rejected.as_dict().items()}}
        values = {"engaged": self.engaged, "device_ready": self._ready, **self.counts, **pkt,
                  "last_remote_seq": -1 if self._last_seq is None else self._last_seq,
                  "max_packet_age_s": self.law.max_age_s,
                  "estimates_rejected_total": self.est_gate.rejected.total,
                  "stability_warnings": len(self.law.stability_warnings)}
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(ControllerNode, args)


if __name__ == "__main__":
    main()
