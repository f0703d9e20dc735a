"""``observer`` node: one IEAOB (or baseline) per side, ``joint_states`` in, ``estimate`` out.

Thin: the estimator is :class:`eaob_teleop.estimation.ieaob.IEAOB` (built by
``build_estimator``), input checks are :class:`eaob_teleop.safety.InputGate`; this module only
translates messages and parameters.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``joint_states`` (sensor_msgs/JointState): ``position`` = encoder sample y_k, ``effort`` =
  the torque the device applied over the interval that ends at this sample (DESIGN's causal
  order), ``header.stamp`` = sample time.
- pub ``estimate`` (eaob_teleop_msgs/Estimate), stamped with the sample's stamp.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz.
- srv ``~/reset`` (std_srvs/Trigger): restart from ``x0`` / ``P0``.

Scenario (one loader, :func:`eaob_teleop.config.load_scenario`): with ``scenario`` set (a name in
config/scenarios/ or a path; ``scenario_overrides`` = ``key=value`` as ``eaob-scenario --set``)
the model is the scenario's and the estimator is its ``estimators.<role>`` entry, built by
:func:`eaob_teleop.sim.bilateral.build_side_estimator` exactly as the offline runner builds it
(``role`` must be master or slave); the structure parameters below are then ignored, and ``x0``,
``P0``, ``Q``, ``R`` start at the scenario's values (an explicit ``Q``/``R``/``x0``/``P0`` given
with the scenario overrides it). With ``scenario`` empty (the default) the explicit parameters
build an :class:`~eaob_teleop.estimation.ieaob.IEAOB`.

Parameters (every one with a ParameterDescriptor): structure (``model``, ``order``,
``estimate_theta``, ``estimate_friction``, ``form``, ``kind``) is read-only after start;
``Q`` and ``R`` (diagonals, or full matrices as n*n) take effect on the next step; ``x0`` and
``P0`` on ``~/reset``. A set with a wrong length, a non-finite or a negative entry is rejected
with the reason and nothing changes.
"""

from __future__ import annotations

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from eaob_teleop_msgs.msg import Estimate as EstimateMsg

from ..config import load_scenario
from ..estimation.covariance import as_covariance, as_vector
from ..estimation.ieaob import IEAOB
from ..models import make_model
from ..safety import InputGate
from ._common import run_node, publish_diagnostics

__all__ = ["ObserverNode", "main"]

_READ_ONLY = {
    "model": ("string", "robot model (eaob_teleop.models.make_model name)", "phantom_omni_3dof"),
    "role": ("string", "master | slave | arm (goes into Estimate.role)", "arm"),
    "order": ("integer", "IEAOB order N (T_e chain length), (3.14)", 1),
    "estimate_theta": ("bool", "theta in the state (False: 'external force only')", True),
    "estimate_friction": ("bool", "friction in the state (False: the EAOB of 3.3)", True),
    "form": ("string", "standard (3.27) | ud (5.2)", "standard"),
    "max_gap_s": ("double", "largest accepted interval between samples (s)", 0.1),
}
#: numeric ranges of the scalar parameters (ParameterDescriptor ranges, as `ros2 param describe` shows)
_RANGES = {
    "order": {"integer_range": [IntegerRange(from_value=1, to_value=10, step=1)]},
    "max_gap_s": {"floating_point_range": [FloatingPointRange(from_value=1e-4, to_value=3600.0)]},
}


class ObserverNode(Node):
    """The observer node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("observer", **kwargs)
        self.declare_parameter("scenario", "", ParameterDescriptor(
            description="scenario name or path: model and estimator from its estimators.<role> "
                        "entry (as the offline runner); empty: the explicit parameters", read_only=True))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)",
            read_only=True))
        for name, (_, desc, default) in _READ_ONLY.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=desc, read_only=True, **_RANGES.get(name, {})))
        p = {name: self.get_parameter(name).value for name in _READ_ONLY}
        self.role = p["role"]
        scenario = self.get_parameter("scenario").value
        if scenario:
            self._init_from_scenario(scenario)
        else:
            self._init_from_parameters(p)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.gate = InputGate({"position": self.model.n, "effort": self.model.n}, max_gap_s=p["max_gap_s"])
        self._last = None
        self.estimator_errors = 0
        self.pub = self.create_publisher(EstimateMsg, "estimate", 10)
        # one outgoing Estimate, refilled every step (publish() copies it out at once)
        self._out = EstimateMsg()
        self._out.estimator = getattr(self.est, "name", "") or ""
        self._out.role = self.role
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_states, 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_timer(1.0, self._publish_diagnostics)

    def _init_from_scenario(self, scenario: str) -> None:
        from ..sim.bilateral import build_side_estimator

        try:
            overrides = [s for s in self.get_parameter("scenario_overrides").value if s]
        except ParameterUninitializedException:        # not given: no overrides
            overrides = []
        if self.role not in ("master", "slave"):
            raise ValueError(f"role: with a scenario, expected master or slave, got {self.role!r}")
        self.cfg = load_scenario(scenario, overrides=overrides)
        self.model = self.cfg.build_model()
        est, kind, _ = build_side_estimator(self.cfg, self.role, self.model)
        self._n = self.model.n
        self._nx = getattr(est, "nx", None)
        self.est = est
        if not isinstance(est, IEAOB):                 # baselines: no live Q/R/x0/P0
            return
        defaults = self._declare_tunables(est)
        # an explicit value given with the scenario overrides the scenario's (checked first)
        for name, default in defaults.items():
            value = list(self.get_parameter(name).value)
            if np.array_equal(np.asarray(value, dtype=float), np.asarray(default, dtype=float)):
                continue
            reason = self._check(Parameter(name, value=value))
            if reason is not None:
                raise ValueError(reason)
            self._apply([Parameter(name, value=value)])
        if any(not np.array_equal(np.asarray(self.get_parameter(k).value, dtype=float),
                                  np.asarray(defaults[k], dtype=float)) for k in ("x0", "P0")):
            self.est.reset()

    def _declare_tunables(self, est: IEAOB) -> dict[str, np.ndarray]:
        """Declare ``x0``, ``P0``, ``Q``, ``R`` with ``est``'s values as defaults (diagonals);
        returns those defaults by name."""
        nx, n = est.nx, self.model.n
        names = ", ".join(est.layout.names(self.model.theta_names))
        arrays = {
            "x0": (est.x0, f"initial state ({nx}: {names}); applied on ~/reset"),
            "P0": (np.diag(est.P0), f"initial covariance diagonal ({nx}) or full ({nx}x{nx}); on ~/reset"),
            "Q": (np.diag(est.Q), f"process noise diagonal ({nx}) or full ({nx * nx}); next step"),
            "R": (np.diag(est.R), f"measurement noise diagonal ({n}) or full ({n * n}); next step"),
        }
        for name, (default, desc) in arrays.items():
            self.declare_parameter(name, [float(x) for x in default], ParameterDescriptor(description=desc))
        return {name: default for name, (default, _) in arrays.items()}

    def _init_from_parameters(self, p: dict) -> None:
        self.cfg = None
        self.model = make_model(p["model"])
        n = self.model.n
        fixed = {
            "theta": (self.model.theta_nominal, f"assumed / initial theta ({self.model.n_theta})"),
            "vv": (np.zeros(n), f"assumed / initial viscous friction ({n})"),
            "vc": (np.zeros(n), f"assumed / initial Coulomb friction ({n})"),
        }
        for name, (default, desc) in fixed.items():
            self.declare_parameter(name, [float(x) for x in default],
                                   ParameterDescriptor(description=desc, read_only=True))
        f = {name: list(self.get_parameter(name).value) for name in fixed}
        structure = dict(order=p["order"], estimate_theta=p["estimate_theta"],
                         estimate_friction=p["estimate_friction"], form=p["form"], **f)
        template = IEAOB(self.model, **structure)
        defaults = self._declare_tunables(template)
        self._nx, self._n = template.nx, n
        v = {name: list(self.get_parameter(name).value) for name in defaults}
        self.est = IEAOB(self.model, **structure, x0=v["x0"], P0=v["P0"], Q=v["Q"], R=v["R"])

    # --- parameters -------------------------------------------------------------------
    def _check(self, param: Parameter) -> str | None:
        """Reason the value is unacceptable, or None."""
        if param.name in ("Q", "P0", "R", "x0") and self._nx is None:
            return f"{param.name}: not a parameter of the {getattr(self.est, 'name', 'estimator')} estimator"
        try:
            if param.name in ("Q", "P0"):
                as_covariance(param.name, list(param.value), self._nx)
            elif param.name == "R":
                as_covariance("R", list(param.value), self._n, positive=True)
            elif param.name == "x0":
                as_vector("x0", list(param.value), self._nx)
        except (ValueError, TypeError) as exc:
            return str(exc)
        return None

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            reason = self._check(param)
            if reason is not None:
                self.get_logger().warning(f"rejected {param.name}: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        for param in params:
            value = list(param.value) if param.name in ("Q", "R", "x0", "P0") else None
            if param.name == "Q":
                self.est.set_noise(Q=value)
            elif param.name == "R":
                self.est.set_noise(R=value)
            elif param.name == "x0":
                self.est.set_initial(x0=value)
            elif param.name == "P0":
                self.est.set_initial(P0=value)

    def _on_reset(self, request, response):
        self.est.reset()
        self.gate.reset()
        response.success = True
        response.message = "observer reset to x0, P0"
        return response

    # --- data -------------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        ok, dt = self.gate.check(stamp_ns, position=msg.position, effort=msg.effort)
        if not ok:
            return
        if dt is None:                       # first sample (or after a gap): re-initialize
            self.est.reset()
            dt = 0.0
        try:
            e = self.est.step(np.asarray(msg.position, dtype=float), np.asarray(msg.effort, dtype=float), dt)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            # a diverged estimate (e.g. a non-finite state reaching the model) must not take the
            # node down: count it, publish nothing for this sample (the device watchdog covers the
            # gap) and restart the filter from x0/P0 on the next sample
            self.estimator_errors += 1
            self.get_logger().error(f"estimator step failed ({type(exc).__name__}: {exc}); "
                                    "restarting from x0/P0", throttle_duration_sec=1.0)
            self.gate.reset()
            return
        self._last = e
        out = self._out
        out.header = msg.header
        out.position = e.q.tolist()
        out.velocity = e.qd.tolist()
        out.acceleration = e.qdd.tolist()
        out.external_torque = e.te.tolist()
        out.external_torque_derivatives = e.te_derivs.ravel().tolist()
        out.friction_torque = e.tf.tolist()
        out.theta = np.asarray(e.theta).tolist()
        out.viscous = np.asarray(e.vv).tolist()
        out.coulomb = np.asarray(e.vc).tolist()
        out.covariance_diagonal = e.p_diag.tolist()
        out.innovation = np.asarray(e.innovation).tolist()
        out.nis = float(e.nis)
        out.contact = bool(e.contact)
        out.healthy = bool(e.healthy)
        self.pub.publish(out)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = f"{self.get_namespace().rstrip('/')}/observer"
        status.hardware_id = self.model.name
        healthy = self._last is None or self._last.healthy
        status.level = DiagnosticStatus.OK if healthy else DiagnosticStatus.ERROR
        status.message = "ok" if healthy else "estimate unhealthy (non-finite or indefinite)"
        values = {"steps": getattr(self.est, "k", self.gate.accepted), "accepted": self.gate.accepted, "kernel": getattr(self.est, "kernel", None),
                  "scenario": self.cfg.name if self.cfg is not None else "",
                  "estimator_errors": self.estimator_errors,
                  **self.gate.rejected.as_dict()}
        if self._last is not None:
            values["nis"] = round(float(self._last.nis), 6)
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(ObserverNode, args)


if __name__ == "__main__":
    main()
