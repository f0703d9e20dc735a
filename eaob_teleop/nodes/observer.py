"""``observer`` node: one IEAOB (or baseline) per side, ``joint_states`` in, ``estimate`` out.

Thin: the estimator is :class:`eaob_teleop.estimation.ieaob.IEAOB` (built by
``build_estimator``), input checks are :class:`eaob_teleop.safety.InputGate` with the model's
:class:`eaob_teleop.safety.PhysicalBounds`; this module only translates messages and parameters.

Topics (relative, so ``-r __ns:=/master`` places them):
- sub ``joint_states`` (sensor_msgs/JointState): ``position`` = encoder sample y_k, ``effort`` =
  the torque the device applied over the interval that ends at this sample (DESIGN's causal
  order), ``header.stamp`` = sample time. Rejected (counted, never reaching the filter): a wrong
  size, NaN/inf, a position beyond the joint range by more than ``position_margin``, |effort|
  above ``max_torque``, a stamp ahead of the node clock by more than ``future_tolerance_s`` or
  older than ``max_sample_age_s``, not newer than the last, a gap over ``max_gap_s``.
- pub ``estimate`` (eaob_teleop_msgs/Estimate), stamped with the sample's stamp.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz: counters, resets by cause, the
  last rejection; ERROR while the estimates are invalid, for a duplicate node or a second
  publisher on ``joint_states``.
- srv ``~/reset`` (std_srvs/Trigger): restart from ``x0`` / ``P0``. With an ``auth_key_file`` it
  refuses and ``~/reset_auth`` (eaob_teleop_msgs/srv/AuthTrigger, a request signed with the session
  key) resets instead (runtime.safety_service), so a stranger on the domain cannot.

Serialized messages: ``joint_states`` is taken raw and decoded by
:func:`eaob_teleop.bag.cdr.decode_joint_state`, ``estimate`` goes out as CDR bytes
(:class:`eaob_teleop.bag.cdr.EstimateEncoder`), the same message rclpy would write (the wire types
are unchanged). A payload that is not a JointState (truncated, big-endian, garbage) is a counted
rejection (``rejected_malformed`` on /diagnostics, ``last_malformed`` the reason).

Recovery: a step that raises, or an estimate that is non-finite, flagged unhealthy by the filter,
or diverged (a position beyond the bounds, |qd| above ``max_velocity``) resets the estimator by
itself (counted per cause, logged, ``last_reset_cause`` on /diagnostics); nothing is published for
that sample, and the next ``reconverge_samples`` estimates go out with ``healthy = false`` (the
controller then uses its safe torque) until the filter has re-converged.

Scenario (one loader, :func:`eaob_teleop.scenario.load_scenario`): with ``scenario`` set (a name in
config/scenarios/ or a path; ``scenario_overrides`` = ``key=value`` as ``eaob-scenario --set``)
the model is the scenario's and the estimator is its ``estimators.<role>`` entry, built by
:func:`eaob_teleop.scenario.assemble.build_side_estimator` exactly as the offline runner builds it
(``role`` must be master or slave); the structure parameters below are then ignored, and ``x0``,
``P0``, ``Q``, ``R`` start at the scenario's values (an explicit ``Q``/``R``/``x0``/``P0`` given
with the scenario overrides it). With ``scenario`` empty (the default) the explicit parameters
build an :class:`~eaob_teleop.estimation.ieaob.IEAOB`.

Parameters (every one with a ParameterDescriptor): structure (``model``, ``order``,
``estimate_theta``, ``estimate_friction``, ``form``, ``kind``) is read-only after start;
``Q`` and ``R`` (diagonals, or full matrices as n*n) take effect on the next step; ``x0`` and
``P0`` on ``~/reset``. A set with a wrong length, a non-finite or a negative entry, or an entry
outside the stated ranges (:data:`TUNABLE_RANGES`: Q and P0 in [0, 1e8], R in [1e-14, 1e2], x0
in [-1e6, 1e6]) is rejected with the reason and nothing changes. The safety settings
(``future_tolerance_s``, ``max_sample_age_s``, ``position_margin``, ``max_velocity``,
``max_torque``, ``reconverge_samples``) are read-only; ``use_sim_time`` cannot be changed on a
running node.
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

from eaob_teleop_msgs.msg import Estimate as EstimateMsg

from ..bag.cdr import EstimateEncoder, decode_joint_state
from ..scenario import assemble, load_scenario
from ..errors import NUMERIC_ERRORS
from ..estimation.covariance import as_covariance, as_vector
from ..estimation.ieaob import IEAOB
from ..models import make_model
from ..safety import BOUND_DEFAULTS, InputGate, PhysicalBounds
from .runtime import (accept_cli_values, auth_refusal_values, callback_error_values, declare_auth_key,
                      declare_from_scenario, declare_input_depth, graph_health, guarded,
                      lock_use_sim_time, now_ns, publish_diagnostics, run_node, safety_service,
                      SkipCounter, stamp_ns)

__all__ = ["ObserverNode", "main"]

_READ_ONLY = {
    "model": ("string", "robot model (eaob_teleop.models.make_model name)", "phantom_omni_3dof"),
    "kind": ("string", "estimator kind (without a scenario: ieaob only)", "ieaob"),
    "role": ("string", "master | slave | arm (goes into Estimate.role)", "arm"),
    "order": ("integer", "IEAOB order N (T_e chain length), (3.14)", 1),
    "estimate_theta": ("bool", "theta in the state (False: 'external force only')", True),
    "estimate_friction": ("bool", "friction in the state (False: the EAOB of 3.3)", True),
    "form": ("string", "standard (3.27) | ud (5.2)", "standard"),
    "max_gap_s": ("double", "largest accepted interval between samples (s)", 0.1),
}
#: the filter's structure: explicit parameters without a scenario, the scenario's with one
_STRUCTURE = ("model", "kind", "order", "estimate_theta", "estimate_friction", "form")
#: numeric ranges of the scalar parameters (ParameterDescriptor ranges, as `ros2 param describe` shows)
_RANGES = {
    "order": {"integer_range": [IntegerRange(from_value=1, to_value=10, step=1)]},
    "max_gap_s": {"floating_point_range": [FloatingPointRange(from_value=1e-4, to_value=3600.0)]},
}


#: stated finite ranges of the tunables (entries of the diagonal, or of the full matrix): a set
#: outside them is refused (Q = 1e300 made NaN estimates within 0.14 s, R = 1e-300 a singular S)
TUNABLE_RANGES = {"Q": (0.0, 1e8), "P0": (0.0, 1e8), "R": (1e-14, 1e2), "x0": (-1e6, 1e6)}

#: read-only safety parameters: name -> (default, description)
_SAFETY = {
    "future_tolerance_s": (0.005, "a joint_states sample stamped later than the node clock plus "
                                  "this (s) is rejected"),
    "max_sample_age_s": (1.0, "a joint_states sample older than this on the node clock (s) is rejected"),
    "position_margin": (BOUND_DEFAULTS["position_margin"],
                        "positions beyond the model's joint range by more than this (rad) are "
                        "rejected; an estimate beyond it is a divergence (reset)"),
    "max_velocity": (BOUND_DEFAULTS["max_velocity"],
                     "an estimated |velocity| above this (rad/s) is a divergence (reset)"),
    "max_torque": (BOUND_DEFAULTS["max_torque"], "|effort| above this (N m) is rejected"),
    "reconverge_samples": (100, "after an automatic reset, estimates are published with "
                                "healthy = false until this many healthy steps in a row"),
}


class ObserverNode(Node):
    """The observer node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("observer", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        self.declare_parameter("scenario", "", ParameterDescriptor(
            description="scenario name or path: model and estimator from its estimators.<role> "
                        "entry (as the offline runner); empty: the explicit parameters", read_only=True))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)",
            read_only=True))
        for name in ("role", "max_gap_s"):
            _, desc, default = _READ_ONLY[name]
            self.declare_parameter(name, default, ParameterDescriptor(
                description=desc, read_only=True, **_RANGES.get(name, {})))
        self.role = self.get_parameter("role").value
        scenario = self.get_parameter("scenario").value
        if scenario:                 # the structure parameters are the scenario's (declared there)
            self._init_from_scenario(scenario)
        else:
            for name in _STRUCTURE:
                _, desc, default = _READ_ONLY[name]
                self.declare_parameter(name, default, ParameterDescriptor(
                    description=desc, read_only=True, **_RANGES.get(name, {})))
            self._init_from_parameters({name: self.get_parameter(name).value for name in _STRUCTURE})
        p = {"max_gap_s": self.get_parameter("max_gap_s").value}
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        lock_use_sim_time(self)
        for name, (default, desc) in _SAFETY.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=desc, read_only=True))
        sp = {name: self.get_parameter(name).value for name in _SAFETY}
        n = self.model.n
        self.bounds = PhysicalBounds.for_model(self.model, position_margin=sp["position_margin"],
                                               max_velocity=sp["max_velocity"],
                                               max_torque=sp["max_torque"])
        self.gate = InputGate({"position": n, "effort": n}, max_gap_s=p["max_gap_s"],
                              bounds=self.bounds.fields({"position": "position", "effort": "torque"}),
                              future_tolerance_s=float(sp["future_tolerance_s"]),
                              max_age_s=float(sp["max_sample_age_s"]))
        self.reconverge_samples = int(sp["reconverge_samples"])
        if self.reconverge_samples < 0:
            raise ValueError(f"reconverge_samples: expected >= 0, got {self.reconverge_samples}")
        self._last = None
        self.estimator_errors = 0
        #: automatic resets (non-finite, unhealthy or diverged estimates) by cause
        self.resets: dict[str, int] = {}
        self.last_reset_cause = ""
        self._invalid_left = 0                 # > 0: healthy steps still needed after a reset
        self.pub = self.create_publisher(EstimateMsg, "estimate", 10)
        # estimate goes out as CDR bytes, estimator and role fixed
        self._encoder = EstimateEncoder(getattr(self.est, "name", "") or "", self.role)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.input_depth = declare_input_depth(self)
        self.skips = SkipCounter()             # samples the latest-wins input never took
        self.skips.subscribe(self, JointState, "joint_states", self._on_joint_states, self.input_depth,
                             decode=decode_joint_state)   # raw: a malformed payload is counted
        self._key = declare_auth_key(self, "~/reset requests")
        safety_service(self, "reset", self._reset, self._key)
        self.create_timer(1.0, self._publish_diagnostics)

    def _init_from_scenario(self, scenario: str) -> None:
        try:
            overrides = [s for s in self.get_parameter("scenario_overrides").value if s]
        except ParameterUninitializedException:        # not given: no overrides
            overrides = []
        if self.role not in ("master", "slave"):
            raise ValueError(f"role: with a scenario, expected master or slave, got {self.role!r}")
        self.cfg = load_scenario(scenario, overrides=overrides)
        self.model = self.cfg.build_model()
        est, kind, _ = assemble.build_side_estimator(self.cfg, self.role, self.model)
        self._declare_structure(est, kind)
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

    def _declare_structure(self, est, kind: str) -> None:
        """The structure parameters as the scenario's estimator has them (read-only, the scenario
        named as their source); those an estimator of this kind does not have are not declared."""
        src = f"scenario {self.cfg.name}"
        entry = f"{src}, estimators.{self.role}"
        declare_from_scenario(self, "model", self.model.name, f"{src}, model", _READ_ONLY["model"][1])
        declare_from_scenario(self, "kind", kind, f"{entry}.kind", "estimator kind")
        if not isinstance(est, IEAOB):
            return
        values = {"order": int(est.order), "estimate_theta": bool(est.layout.estimate_theta),
                  "estimate_friction": bool(est.layout.estimate_friction), "form": str(est.form)}
        for name, value in values.items():
            declare_from_scenario(self, name, value, f"{entry}.{name}", _READ_ONLY[name][1],
                                  **_RANGES.get(name, {}))

    def _declare_tunables(self, est: IEAOB) -> dict[str, np.ndarray]:
        """Declare ``x0``, ``P0``, ``Q``, ``R`` with ``est``'s values as defaults (diagonals);
        returns those defaults by name."""
        nx, n = est.nx, self.model.n
        joints = [j.removeprefix("joint") for j in self.model.joint_names]   # q1, q3 on joints 1, 3
        names = ", ".join(est.layout.names(self.model.theta_names, joints))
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
        if p["kind"] != "ieaob":
            raise ValueError(f"kind: without a scenario only 'ieaob' is built, got {p['kind']!r} "
                             "(set scenario for the baselines)")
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
        for name, value in v.items():               # the stated ranges hold at start too
            reason = self._check(Parameter(name, value=value))
            if reason is not None:
                raise ValueError(reason)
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
        if param.name in TUNABLE_RANGES:
            lo, hi = TUNABLE_RANGES[param.name]
            v = np.asarray(list(param.value), dtype=float)
            size = self._n if param.name == "R" else self._nx
            if v.size == size * size and size > 1:          # a full matrix: its diagonal, and
                m = v.reshape(size, size)                   # |off-diagonal| <= the upper end
                if np.any(np.abs(m - np.diag(np.diag(m))) > hi):
                    return f"{param.name}: an off-diagonal entry exceeds {hi:g} in magnitude"
                v = np.diag(m)
            bad = (v < lo) | (v > hi)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                return (f"{param.name}: entry {i} = {float(v[i])!r} outside the stated range "
                        f"[{lo:g}, {hi:g}]")
        return None

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            try:
                reason = self._check(param)
            except Exception as exc:  # noqa: BLE001 - a bad value is a refusal, never a crash
                reason = f"{param.name}: {type(exc).__name__}: {exc}"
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

    def _reset(self) -> str:
        self.est.reset()
        self.gate.reset()
        return "observer reset to x0, P0"

    # --- data -------------------------------------------------------------------------
    def _auto_reset(self, cause: str) -> None:
        """A non-finite, unhealthy or diverged estimate: restart from x0/P0 by itself (counted,
        logged with the cause); estimates are marked invalid until re-converged."""
        key = cause.split(":", 1)[0]
        self.resets[key] = self.resets.get(key, 0) + 1
        self.last_reset_cause = cause
        self.get_logger().error(f"estimator reset ({cause}); estimates invalid until "
                                f"{self.reconverge_samples} healthy steps", throttle_duration_sec=1.0)
        self.est.reset()
        self.gate.reset()
        self._invalid_left = max(1, self.reconverge_samples)

    def _divergence(self, e) -> str | None:
        """Why the estimate ``e`` is unusable (a cause for :meth:`_auto_reset`), or None."""
        for name in ("q", "qd", "qdd", "te", "tf", "p_diag"):
            v = np.asarray(getattr(e, name), dtype=float).ravel()
            bad = ~np.isfinite(v)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                what = "covariance diagonal" if name == "p_diag" else name
                return f"non_finite: {what}[{i}] = {float(v[i])!r}"
        if not e.healthy:
            return "unhealthy: the estimator flagged its estimate (indefinite or non-finite)"
        lo, hi = self.bounds.interval("position")
        bad = (e.q < lo) | (e.q > hi)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return f"diverged: q[{i}] = {float(e.q[i]):.6g} rad outside [{lo[i]:g}, {hi[i]:g}]"
        bad = np.abs(e.qd) > self.bounds.qd_max
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return f"diverged: |qd[{i}]| = {abs(float(e.qd[i])):.6g} rad/s > {self.bounds.qd_max[i]:g}"
        return None

    @property
    def estimates_valid(self) -> bool:
        """False from an automatic reset until re-converged."""
        return self._invalid_left == 0

    @guarded
    def _on_joint_states(self, msg) -> None:
        """``msg``: a decoded joint_states JointState (:class:`~eaob_teleop.bag.cdr.JointStateView`)."""
        ok, dt = self.gate.check(stamp_ns(msg.header.stamp), now_ns(self), position=msg.position,
                                 effort=msg.effort)
        if not ok:
            return
        if dt is None:                       # first sample (or after a gap): re-initialize
            self.est.reset()
            # the runner's first step takes the scenario's period; the IEAOB's first step only
            # initializes (dt unused), the KFSO and the other baselines need dt > 0
            dt = self.cfg.dt if self.cfg is not None else 0.0
        # else: dt is the true interval since the last sample taken, skipped ones included
        try:
            e = self.est.step(np.asarray(msg.position, dtype=float), np.asarray(msg.effort, dtype=float), dt)
        except NUMERIC_ERRORS as exc:
            # a diverged estimate (e.g. a non-finite state reaching the model) must not take the
            # node down: count it, publish nothing for this sample (the device watchdog covers the
            # gap) and restart the filter from x0/P0 on the next sample
            self.estimator_errors += 1
            self._auto_reset(f"step_failed: {type(exc).__name__}: {exc}")
            return
        cause = self._divergence(e)
        if cause is not None:
            self._auto_reset(cause)
            return                           # nothing published: the controller sees a gap
        valid = self._invalid_left == 0
        if not valid:
            self._invalid_left -= 1          # one more healthy step since the reset
        self._last = e
        h = msg.header
        vectors = (e.q.tolist(), e.qd.tolist(), e.qdd.tolist(), e.te.tolist(),   # ESTIMATE_VECTORS
                   e.te_derivs.ravel().tolist(), e.tf.tolist(), np.asarray(e.theta).tolist(),
                   np.asarray(e.vv).tolist(), np.asarray(e.vc).tolist(), e.p_diag.tolist(),
                   np.asarray(e.innovation).tolist())
        self.pub.publish(self._encoder.encode(h.stamp.sec, h.stamp.nanosec, h.frame_id, vectors,
                                              float(e.nis), bool(e.contact),
                                              bool(e.healthy) and valid))

    @guarded
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = self.model.name
        healthy = self._last is None or self._last.healthy
        if not self.estimates_valid:
            status.level = DiagnosticStatus.ERROR
            status.message = (f"estimates invalid until re-converged ({self._invalid_left} healthy "
                              f"steps to go) after a reset: {self.last_reset_cause}")
        elif not healthy:
            status.level = DiagnosticStatus.ERROR
            status.message = "estimate unhealthy (non-finite or indefinite)"
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        problems, graph = graph_health(self, {"joint_states": 1})
        if problems:
            status.level = DiagnosticStatus.ERROR
            status.message = "; ".join([status.message] + problems)
        values = {"steps": getattr(self.est, "k", self.gate.accepted), "accepted": self.gate.accepted,
                  "kernel": getattr(self.est, "kernel", None),
                  "skipped_samples": self.skips.skipped, "input_depth": self.input_depth,
                  "rejected_malformed": self.skips.malformed,
                  "last_malformed": self.skips.last_malformed,
                  "scenario": self.cfg.name if self.cfg is not None else "",
                  "estimator_errors": self.estimator_errors,
                  "estimates_valid": self.estimates_valid,
                  "resets_total": sum(self.resets.values()),
                  **{f"resets_{k}": v for k, v in sorted(self.resets.items())},
                  "last_reset_cause": self.last_reset_cause,
                  "last_rejection": self.gate.rejected.last_reason,
                  **self.gate.rejected.as_dict(), **graph, **callback_error_values(self),
                  **auth_refusal_values(self)}
        if self._last is not None:
            values["nis"] = round(float(self._last.nis), 6)
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(ObserverNode, args)


if __name__ == "__main__":
    main()
