"""``device`` node: the safety layer between a side's controller and its (simulated or real) device.

Thin: every decision is :class:`eaob_teleop.safety.DeviceSafety` (limits, watchdog with damping,
latched e-stop, rejection counts); this module translates messages, parameters and services.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``hw/encoder`` (sensor_msgs/JointState: ``position``), from ``phantom_sim`` or a hardware
  driver; one sample per control period.
- pub ``joint_states`` (sensor_msgs/JointState): ``position`` = the encoder sample, ``effort`` =
  the torque actually applied over the interval that ends at this sample (the last ``hw/torque``
  this node sent before the sample; zero before the first), ``header.stamp`` = the sample stamp.
  Rejected samples (wrong size, NaN/inf, not newer than the last) are counted, not passed on.
- sub ``torque_cmd`` (sensor_msgs/JointState: ``effort``), from the controller, stamped with the
  sample it answers.
- pub ``hw/torque`` (sensor_msgs/JointState: ``effort``) after the safety layer: a command within
  limits passes unchanged (stamp kept), above them it is saturated per joint; wrong sizes,
  NaN/inf and out-of-order stamps are rejected and counted. While blocked, every encoder sample
  gets a torque stamped as the sample instead: zero under e-stop, ``-B qd`` (``damping`` times the
  encoder's backward finite-difference velocity, kept inside the device) once the watchdog has
  tripped (no valid command for ``watchdog_timeout_s`` of sample time). At most one ``hw/torque``
  per stamp, which is what the lockstep simulator matches on.
- pub ``ready`` (std_msgs/Bool, reliable + transient_local, depth 1: late subscribers get the last
  value): True once an encoder sample was accepted and no e-stop is latched.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz of the node clock: counts of
  accepted / rejected / clipped commands, rejected encoder samples, watchdog trips, e-stops.
- srv ``~/estop`` (std_srvs/Trigger): latch zero torque (sent at once for the current sample if
  its torque was not sent yet, else from the next sample). Only ``~/clear_estop`` releases it;
  the watchdog restarts at the clear, so a dead controller is caught again.

Time: the watchdog runs on sample stamps (encoder and command ``header.stamp``), never on the
node clock, so it behaves the same in realtime and in lockstep (``use_sim_time:=true``, stamps
from the simulator's /clock).

Parameters (ParameterDescriptor each): ``role`` and ``joint_names`` are read-only (the number of
joints is ``len(joint_names)``); ``torque_limits`` (N m, > 0 per joint, ``.inf`` = none),
``damping`` (N m s/rad, >= 0 per joint) and ``watchdog_timeout_s`` can be set at run time: a
wrong length, non-finite or out-of-range value is rejected with the reason and nothing changes.
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from ..safety import DeviceSafety, TorqueLimiter
from ._common import run_node, publish_diagnostics

__all__ = ["DeviceNode", "main", "READY_QOS", "stamp_s"]

#: ``ready`` is latched-like: late subscribers (controllers) get the last value
READY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp_s(stamp) -> float:
    """builtin_interfaces/Time -> seconds (float)."""
    return (stamp.sec * 1_000_000_000 + stamp.nanosec) / 1e9


class DeviceNode(Node):
    """The device node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("device", **kwargs)
        self.declare_parameter("role", "master", ParameterDescriptor(
            description="master | slave (diagnostics name)", read_only=True))
        self.declare_parameter("joint_names", ["joint1", "joint2", "joint3"], ParameterDescriptor(
            description="joint names in model order; their number is the device's n", read_only=True))
        self.role = self.get_parameter("role").value
        self.joint_names = list(self.get_parameter("joint_names").value)
        n = self.n = len(self.joint_names)
        if n < 1:
            raise ValueError("joint_names: at least one joint is needed")
        self.declare_parameter("torque_limits", [1.0] * n, ParameterDescriptor(
            description=f"per-joint torque saturation ({n} values, N m, > 0; .inf = none)"))
        self.declare_parameter("damping", [0.0] * n, ParameterDescriptor(
            description=f"B of the watchdog's -B qd ({n} values, N m s / rad, >= 0)"))
        self.declare_parameter("watchdog_timeout_s", 0.05, ParameterDescriptor(
            description="no valid command for this long (sample time) -> zero torque plus damping",
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=60.0)]))
        p = {k: self.get_parameter(k).value for k in ("torque_limits", "damping", "watchdog_timeout_s")}
        for name in ("torque_limits", "damping"):
            reason = self._reason(Parameter(name, value=p[name]))
            if reason:
                raise ValueError(reason)
        self.safety = DeviceSafety(n, list(p["torque_limits"]), p["watchdog_timeout_s"], list(p["damping"]))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self.js_pub = self.create_publisher(JointState, "joint_states", 10)
        self.torque_pub = self.create_publisher(JointState, "hw/torque", 10)
        self.ready_pub = self.create_publisher(Bool, "ready", READY_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "hw/encoder", self._on_encoder, 10)
        self.create_subscription(JointState, "torque_cmd", self._on_torque_cmd, 10)
        self.create_service(Trigger, "~/estop", self._on_estop)
        self.create_service(Trigger, "~/clear_estop", self._on_clear_estop)
        self.create_timer(1.0, self._publish_diagnostics)
        # one outgoing message per topic, refilled each time (publish() copies it out at once)
        self._js_msg = JointState()
        self._js_msg.name = self.joint_names
        self._tq_msg = JointState()
        self._tq_msg.name = self.joint_names
        self._ready = None
        self._publish_ready()

    # --- parameters -------------------------------------------------------------------
    def _reason(self, param: Parameter) -> str | None:
        n = self.n
        if param.name in ("torque_limits", "damping"):
            v = [float(x) for x in param.value]
            if len(v) != n:
                return f"{param.name}: expected {n} values (one per joint), got {len(v)}"
            if param.name == "torque_limits" and any(math.isnan(x) or x <= 0.0 for x in v):
                return f"torque_limits: every limit must be > 0 (.inf = none), got {v}"
            if param.name == "damping" and any(not math.isfinite(x) or x < 0.0 for x in v):
                return f"damping: entries must be finite and >= 0, got {v}"
        elif param.name == "watchdog_timeout_s":
            x = float(param.value)
            if not math.isfinite(x) or x <= 0.0:
                return f"watchdog_timeout_s: expected a finite value > 0, got {x}"
        return None

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            reason = self._reason(param)
            if reason is not None:
                self.get_logger().warning(f"rejected {param.name}: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        s = self.safety
        for param in params:
            if param.name == "torque_limits":
                clipped = s.limiter.clipped
                s.limiter = TorqueLimiter([float(x) for x in param.value])
                s.limiter.clipped = clipped
            elif param.name == "damping":
                s.B = np.array([float(x) for x in param.value])
            elif param.name == "watchdog_timeout_s":
                s.watchdog.timeout_s = float(param.value)

    # --- data -------------------------------------------------------------------------
    def _torque_msg(self, stamp, tau: np.ndarray) -> JointState:
        out = self._tq_msg
        out.header.stamp = stamp
        out.effort = tau.tolist()
        return out

    def _on_encoder(self, msg: JointState) -> None:
        applied = self.safety.applied.tolist()   # held over the interval ending at this sample
        ok, tau = self.safety.encoder(stamp_s(msg.header.stamp), msg.position)
        if not ok:
            return
        js = self._js_msg
        js.header = msg.header
        js.position = msg.position
        js.effort = applied
        self.js_pub.publish(js)
        if tau is not None:                      # blocked: e-stop zero or watchdog damping
            self.torque_pub.publish(self._torque_msg(msg.header.stamp, tau))
        self._publish_ready()

    def _on_torque_cmd(self, msg: JointState) -> None:
        tau = self.safety.command(stamp_s(msg.header.stamp), msg.effort)
        if tau is not None:
            self.torque_pub.publish(self._torque_msg(msg.header.stamp, tau))

    def _on_estop(self, request, response):
        now = self.safety.estop()
        if now is not None:
            t, tau = now
            stamp = JointState().header.stamp
            stamp.sec, stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
            self.torque_pub.publish(self._torque_msg(stamp, tau))
        self.get_logger().warning("e-stop latched: zero torque until ~/clear_estop")
        self._publish_ready()
        response.success = True
        response.message = "e-stop latched (zero torque); ~/clear_estop releases it"
        return response

    def _on_clear_estop(self, request, response):
        was = self.safety.estopped
        self.safety.clear_estop()
        self._publish_ready()
        response.success = True
        response.message = "e-stop cleared" if was else "no e-stop was latched"
        return response

    def _publish_ready(self) -> None:
        ready = self.safety.ready
        if ready != self._ready:
            self._ready = ready
            self.ready_pub.publish(Bool(data=ready))

    def _publish_diagnostics(self) -> None:
        s = self.safety
        status = DiagnosticStatus()
        status.name = f"{self.get_namespace().rstrip('/')}/device"
        status.hardware_id = self.role
        if s.estopped:
            status.level, status.message = DiagnosticStatus.ERROR, "e-stop latched"
        elif s.watchdog.is_tripped:
            status.level, status.message = DiagnosticStatus.WARN, "watchdog tripped: zero torque plus damping"
        elif not s.ready:
            status.level, status.message = DiagnosticStatus.WARN, "no encoder data yet"
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        values = {"ready": s.ready, "estopped": s.estopped, "watchdog_tripped": s.watchdog.is_tripped,
                  **s.counts.as_dict()}
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(DeviceNode, args)


if __name__ == "__main__":
    main()
