"""``device`` node: the safety layer between a side's controller and its (simulated or real) device.

Thin: every decision is :class:`eaob_teleop.safety.DeviceSafety` (limits bounded by hardware
maxima, watchdog with damping on the node clock, latched e-stop that always acts, hand-back slew,
rejection counts); this module translates messages, parameters and services. The device is the
last line of defence: nothing a message says can switch it off.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``hw/encoder`` (sensor_msgs/JointState: ``position``), from ``phantom_sim`` or a hardware
  driver; one sample per control period. Rejected (counted): wrong size, NaN/inf, outside the
  encoder range ``position_lower``..``position_upper``, stamp ahead of the node clock by more than
  ``future_tolerance_s`` or older than ``max_sample_age_s``, not newer than the last.
- pub ``joint_states`` (sensor_msgs/JointState): ``position`` = the encoder sample, ``effort`` =
  the torque actually applied over the interval that ends at this sample (the last ``hw/torque``
  this node sent before the sample; zero before the first), ``header.stamp`` = the sample stamp.
- sub ``torque_cmd`` (sensor_msgs/JointState: ``effort``), from the controller, stamped with the
  sample it answers. Rejected (counted): wrong size, NaN/inf, |effort| beyond
  ``max_torque_limits``, stamp ahead of the clock or older than ``max_command_age_s`` (default
  0: ``max_command_age_periods`` = 3 control periods, the period being the encoder's smallest
  sample interval: 3 ms at 1 kHz, 12 ms at 250 Hz), not newer than the last accepted. A stale command newer than the
  last accepted one is the controller's next answer, too late: it counts as absent
  (``commands_absent``) and trips the watchdog at once, so every following sample gets the safe
  torque until a valid command arrives (then the hand-back slew below); a controller that falls
  behind on a loaded host degrades to the safe torque and back, sample by sample. Every other
  rejection is only ignored (anyone on the domain can send it).
- pub ``hw/torque`` (sensor_msgs/JointState: ``effort``) after the safety layer: a command within
  ``torque_limits`` passes unchanged (stamp kept), above them it is saturated per joint. While
  blocked, every encoder sample gets a torque stamped as the sample instead: zero under e-stop,
  ``-B qd`` (``damping`` times the encoder's backward finite-difference velocity) once the
  watchdog has tripped (no valid command for ``watchdog_timeout_s`` of the node clock, whatever
  stamps were seen). The first commands after such a safe torque are slew-limited towards the
  command (``torque_limits`` per ``resume_ramp_s``). At most one ``hw/torque`` per stamp, which is
  what the lockstep simulator matches on.
- pub ``ready`` (std_msgs/Bool, reliable + transient_local, depth 1: late subscribers get the last
  value): True once an encoder sample was accepted and no e-stop is latched.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz of the node clock: counts of
  accepted / rejected / clipped / slewed commands, rejected encoder samples by reason, outputs
  and safe outputs, watchdog trips, e-stops, the last rejection in words; ERROR when encoder
  samples came in but no torque was sent during the period, when a second instance of this
  node or a second publisher on ``torque_cmd`` / ``hw/encoder`` is in the graph.
- srv ``~/estop`` (std_srvs/Trigger): latch zero torque; one zero torque is sent at once (stamped
  with the current sample if its torque was not sent yet, else the node clock), and every
  following encoder message, even a rejected one, gets a zero torque. Only ``~/clear_estop``
  releases it; the watchdog restarts at the clear, so a dead controller is caught again.
- Authentication (``auth_key_file``, network/auth.py; without one each is open to anyone on the
  domain and the node says so once): a ``torque_cmd`` must carry its own controller's code in
  ``header.frame_id``, else it is ignored (``commands_unauthenticated``); ``~/clear_estop``
  refuses and ``~/clear_estop_auth`` (eaob_teleop_msgs/srv/AuthTrigger, signed) releases instead;
  readiness also goes out signed on ``ready_signed`` (eaob_teleop_msgs/Ready), which a controller
  with the key takes instead of ``ready``. ``~/estop`` stays open: stopping is the safe direction.

Serialized messages: ``hw/encoder`` and ``torque_cmd`` are taken raw and decoded by
:func:`eaob_teleop.bag.cdr.decode_joint_state`; ``joint_states`` and ``hw/torque`` go out as CDR
bytes (:class:`eaob_teleop.bag.cdr.JointStateEncoder`), the same messages rclpy would write (the
wire types are unchanged). A payload that is not a JointState (truncated, big-endian, garbage) is
a counted rejection (``rejected_malformed`` on /diagnostics, ``last_malformed`` the reason): no
torque, no ``joint_states``, no callback error.

Time: the watchdog runs on the node clock at each arrival (``use_sim_time:=true`` in lockstep:
the simulator's /clock), never on message stamps; stamps are checked against that clock.
``use_sim_time`` cannot be changed on a running node.

Parameters (ParameterDescriptor each): read-only ``role``, ``joint_names`` (the number of joints
is ``len(joint_names)``) and the hardware maxima and stamp checks (``max_torque_limits``,
``max_damping``, ``max_watchdog_timeout_s``, ``position_lower``, ``position_upper``: n values or
one for every joint; ``future_tolerance_s``, ``max_command_age_s``, ``max_command_age_periods``,
``max_sample_age_s``, ``resume_ramp_s``); settable at run time within them: ``torque_limits`` (N m, > 0 per joint),
``damping`` (N m s/rad, >= 0 per joint), ``watchdog_timeout_s``. A wrong length, non-finite or
out-of-range value (beyond the hardware maximum included) is refused with the reason and
nothing changes.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from eaob_teleop_msgs.msg import Ready as ReadyMsg

from ..bag.cdr import JointStateEncoder, decode_joint_state
from ..network.auth import ready_mac, verify_command
from ..safety import DeviceSafety, HardwareLimits
from .runtime import (accept_cli_values, auth_refusal_values, callback_error_values, declare_auth_key,
                      declare_input_depth, graph_health, guarded, guarded_service, lock_use_sim_time,
                      publish_diagnostics, run_node, safety_service, SkipCounter, stamp_ns)

__all__ = ["DeviceNode", "main", "READY_QOS", "stamp_s"]

#: ``ready`` is latched-like: late subscribers (controllers) get the last value
READY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp_s(stamp) -> float:
    """builtin_interfaces/Time -> seconds (float)."""
    return stamp_ns(stamp) / 1e9


#: hardware maxima and stamp checks: read-only parameters (name -> (default, description));
#: the per-joint ones take n values or one value for every joint
_HARDWARE = {
    "max_torque_limits": ([1.0], "hardware maximum of torque_limits per joint (N m, finite > 0; "
                                 "one value = every joint); a command beyond it is rejected"),
    "max_damping": ([0.05], "hardware maximum of damping per joint (N m s/rad; one value = every joint)"),
    "max_watchdog_timeout_s": (0.1, "hardware maximum of watchdog_timeout_s (s)"),
    "position_lower": ([-2 * math.pi], "encoder range lower end per joint (rad; one value = every "
                                       "joint); a sample outside the range is rejected"),
    "position_upper": ([2 * math.pi], "encoder range upper end per joint (rad; one value = every joint)"),
    "future_tolerance_s": (0.005, "a stamp later than the node clock plus this (s) is rejected"),
    "max_command_age_s": (0.0, "a torque_cmd older than this on the node clock (s) is stale: "
                               "rejected and, if newer than the last accepted one, absent: the "
                               "safe torque from the next sample on; 0 = max_command_age_periods "
                               "control periods (the encoder's smallest sample interval)"),
    "max_command_age_periods": (3.0, "with max_command_age_s 0: the stale age in control periods"),
    "max_sample_age_s": (0.1, "an hw/encoder sample older than this on the node clock (s) is rejected"),
    "resume_ramp_s": (0.5, "after the device's own safe torque (watchdog, cleared e-stop) the "
                           "command is handed back slew-limited: a full torque limit per this time (s)"),
}


def _joints(values, n: int, name: str) -> list[float]:
    v = [float(x) for x in values]
    if len(v) == 1:
        return v * n
    if len(v) != n:
        raise ValueError(f"{name}: expected {n} values or one for every joint, got {len(v)}")
    return v


class DeviceNode(Node):
    """The device node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("device", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        self.declare_parameter("role", "master", ParameterDescriptor(
            description="master | slave (diagnostics name)", read_only=True))
        self.declare_parameter("joint_names", ["joint1", "joint2", "joint3"], ParameterDescriptor(
            description="joint names in model order; their number is the device's n", read_only=True))
        self.role = self.get_parameter("role").value
        self.joint_names = list(self.get_parameter("joint_names").value)
        n = self.n = len(self.joint_names)
        if n < 1:
            raise ValueError("joint_names: at least one joint is needed")
        for name, (default, desc) in _HARDWARE.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=desc, read_only=True))
        hw = {name: self.get_parameter(name).value for name in _HARDWARE}
        hardware = HardwareLimits.make(
            n, _joints(hw["max_torque_limits"], n, "max_torque_limits"),
            _joints(hw["max_damping"], n, "max_damping"), hw["max_watchdog_timeout_s"],
            _joints(hw["position_lower"], n, "position_lower"),
            _joints(hw["position_upper"], n, "position_upper"))
        self.declare_parameter("torque_limits", [1.0] * n, ParameterDescriptor(
            description=f"per-joint torque saturation ({n} values, N m, > 0, at most max_torque_limits)"))
        self.declare_parameter("damping", [0.0] * n, ParameterDescriptor(
            description=f"B of the watchdog's -B qd ({n} values, N m s / rad, >= 0, at most max_damping)"))
        self.declare_parameter("watchdog_timeout_s", 0.05, ParameterDescriptor(
            description="no valid command for this long (node clock) -> zero torque plus damping "
                        "(at most max_watchdog_timeout_s)",
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=60.0)]))
        p = {k: self.get_parameter(k).value for k in ("torque_limits", "damping", "watchdog_timeout_s")}
        self.safety = DeviceSafety(
            n, [float(x) for x in p["torque_limits"]], float(p["watchdog_timeout_s"]),
            [float(x) for x in p["damping"]], hardware=hardware,
            future_tolerance_s=float(hw["future_tolerance_s"]),
            max_command_age_s=float(hw["max_command_age_s"]) or None,
            command_age_periods=float(hw["max_command_age_periods"]),
            max_sample_age_s=float(hw["max_sample_age_s"]), resume_ramp_s=float(hw["resume_ramp_s"]))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        lock_use_sim_time(self)
        self._key = declare_auth_key(self, "torque commands")
        self.commands_unauthenticated = 0
        self.last_unauthenticated = ""

        self.js_pub = self.create_publisher(JointState, "joint_states", 10)
        self.torque_pub = self.create_publisher(JointState, "hw/torque", 10)
        self.ready_pub = self.create_publisher(Bool, "ready", READY_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.input_depth = declare_input_depth(self)
        # what the latest-wins inputs never took: encoder samples, commands
        self.skips = {"hw/encoder": SkipCounter(), "torque_cmd": SkipCounter()}
        # raw: the payloads are decoded here (decode_joint_state), a malformed one is counted
        self.skips["hw/encoder"].subscribe(self, JointState, "hw/encoder", self._on_encoder,
                                           self.input_depth, decode=decode_joint_state)
        self.skips["torque_cmd"].subscribe(self, JointState, "torque_cmd", self._on_torque_cmd,
                                           self.input_depth, decode=decode_joint_state)
        self.create_service(Trigger, "~/estop", self._on_estop)
        # stopping stays open to anyone (the safe direction); releasing needs the key when set
        safety_service(self, "clear_estop", self._clear_estop, self._key)
        self.ready_signed_pub = (None if self._key is None else
                                 self.create_publisher(ReadyMsg, "ready_signed", READY_QOS))
        self._ready_stamp_ns = 0
        self.create_timer(1.0, self._publish_diagnostics)
        # joint_states and hw/torque go out as CDR bytes: name = joint_names, no velocity
        self._encoder = JointStateEncoder(self.joint_names)
        self._ready = None
        self._samples = 0                               # hw/encoder messages received
        self._seen = {"samples": 0, "outputs": 0}      # at the last diagnostics
        self._publish_ready()

    # --- parameters -------------------------------------------------------------------
    def _reason(self, param: Parameter) -> str | None:
        if param.name in ("torque_limits", "damping"):
            v = [float(x) for x in param.value]
            if len(v) != self.n:
                return f"{param.name}: expected {self.n} values (one per joint), got {len(v)}"
            return self.safety.limits_problem(param.name, v)
        if param.name == "watchdog_timeout_s":
            return self.safety.limits_problem(param.name, float(param.value))
        return None

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            try:
                reason = self._reason(param)
            except Exception as exc:  # noqa: BLE001 - a bad value is a refusal, never a crash
                reason = f"{param.name}: {type(exc).__name__}: {exc}"
            if reason is not None:
                self.get_logger().warning(f"rejected {param.name}: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        s = self.safety
        for param in params:
            if param.name == "torque_limits":
                s.set_torque_limits([float(x) for x in param.value])
            elif param.name == "damping":
                s.set_damping([float(x) for x in param.value])
            elif param.name == "watchdog_timeout_s":
                s.set_watchdog_timeout(float(param.value))

    # --- data -------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def _send_torque(self, sec: int, nanosec: int, tau: np.ndarray) -> None:
        """``hw/torque`` stamped ``sec`` / ``nanosec``, ``effort`` = ``tau``."""
        self.torque_pub.publish(self._encoder.encode(sec, nanosec, "", (), (), tau.tolist()))

    def _publish_torque(self, t: float, tau: np.ndarray) -> None:
        self._send_torque(*divmod(int(round(t * 1e9)), 1_000_000_000), tau)

    @property
    def rejected_malformed(self) -> int:
        """Payloads on ``hw/encoder`` / ``torque_cmd`` that were no JointState."""
        return sum(c.malformed for c in self.skips.values())

    @guarded
    def _on_encoder(self, msg) -> None:
        """``msg``: a decoded hw/encoder JointState (:class:`~eaob_teleop.bag.cdr.JointStateView`)."""
        self._samples += 1
        applied = self.safety.applied.tolist()   # held over the interval ending at this sample
        now = self._now()
        ok, tau = self.safety.encoder(stamp_s(msg.header.stamp), msg.position, now)
        if not ok:
            if tau is not None:                  # e-stop: zero torque for every sample, always
                self._publish_torque(now, tau)
            return
        h = msg.header
        self.js_pub.publish(self._encoder.encode(h.stamp.sec, h.stamp.nanosec, h.frame_id,
                                                 msg.position, (), applied))
        if tau is not None:                      # blocked: e-stop zero or watchdog damping
            self._send_torque(h.stamp.sec, h.stamp.nanosec, tau)
        self._publish_ready()

    @guarded
    def _on_torque_cmd(self, msg) -> None:
        """``msg``: a decoded torque_cmd JointState (:class:`~eaob_teleop.bag.cdr.JointStateView`)."""
        if self._key is not None:                 # only this side's controller's commands
            why = verify_command(self._key, msg.header.frame_id, self.role,
                                 stamp_ns(msg.header.stamp),
                                 msg.name, msg.effort)
            if why is not None:                   # ignored (counted): the plant never sees it
                self.commands_unauthenticated += 1
                self.last_unauthenticated = f"torque_cmd stamped {stamp_s(msg.header.stamp):.6f} s: {why}"
                return
        tau = self.safety.command(stamp_s(msg.header.stamp), msg.effort, self._now())
        if tau is not None:
            self._send_torque(msg.header.stamp.sec, msg.header.stamp.nanosec, tau)

    @guarded_service
    def _on_estop(self, request, response):
        t, tau = self.safety.estop(self._now())
        self._publish_torque(t, tau)             # zero torque at once, whatever the gates saw
        self.get_logger().warning("e-stop latched: zero torque until ~/clear_estop")
        self._publish_ready()
        response.success = True
        response.message = "e-stop latched: zero torque sent, and for every sample until ~/clear_estop"
        return response

    def _clear_estop(self) -> str:
        was = self.safety.estopped
        self.safety.clear_estop(self._now())
        self._publish_ready()
        return "e-stop cleared" if was else "no e-stop was latched"

    def _publish_ready(self) -> None:
        ready = self.safety.ready
        if ready != self._ready:
            self._ready = ready
            self.ready_pub.publish(Bool(data=ready))
            if self.ready_signed_pub is not None:   # what a controller with the key listens to
                ns = self._ready_stamp_ns = max(time.time_ns(), self._ready_stamp_ns + 1)
                msg = ReadyMsg(ready=ready, mac=ready_mac(self._key, self.role, ns, ready))
                msg.stamp.sec, msg.stamp.nanosec = divmod(ns, 1_000_000_000)
                self.ready_signed_pub.publish(msg)

    @guarded
    def _publish_diagnostics(self) -> None:
        s = self.safety
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = self.role
        samples = self._samples
        new_samples = samples - self._seen["samples"]
        new_outputs = s.counts.outputs - self._seen["outputs"]
        self._seen = {"samples": samples, "outputs": s.counts.outputs}
        problems, graph = graph_health(self, {"torque_cmd": 1, "hw/encoder": 1})
        if s.estopped:
            status.level, status.message = DiagnosticStatus.ERROR, "e-stop latched: zero torque"
        elif new_samples > 0 and new_outputs == 0:
            status.level = DiagnosticStatus.ERROR
            status.message = f"no torque sent for the last {new_samples} encoder messages"
        elif s.watchdog.is_tripped:
            status.level, status.message = DiagnosticStatus.WARN, "watchdog tripped: zero torque plus damping"
        elif not s.ready:
            status.level, status.message = DiagnosticStatus.WARN, "no encoder data yet"
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        if problems:
            status.level = max(status.level, DiagnosticStatus.ERROR)
            status.message = "; ".join([status.message] + problems)
        values = {"ready": s.ready, "estopped": s.estopped, "watchdog_tripped": s.watchdog.is_tripped,
                  "skipped_samples": self.skips["hw/encoder"].skipped,
                  "skipped_commands": self.skips["torque_cmd"].skipped, "input_depth": self.input_depth,
                  "commands_unauthenticated": self.commands_unauthenticated,
                  "rejected_malformed": self.rejected_malformed,
                  "last_malformed": "; ".join(c.last_malformed for c in self.skips.values()
                                              if c.last_malformed),
                  "last_unauthenticated": self.last_unauthenticated,
                  "authenticated": self._key is not None,
                  **auth_refusal_values(self),
                  "resuming": s.resuming, "outputs_last_period": new_outputs,
                  "encoder_messages_last_period": new_samples, **s.counts.as_dict(),
                  "last_rejection": s.last_reason, **graph, **callback_error_values(self)}
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(DeviceNode, args)


if __name__ == "__main__":
    main()
