"""``phantom_sim`` node: the simulated device(s) of a scenario, in realtime or lockstep.

Thin: the physics is :class:`eaob_teleop.sim.plant.Plant` (RK4 substeps, ZOH torque, external
torque per stage), the measurement :class:`eaob_teleop.sim.sensors.Encoder`, the master's human
torque :func:`eaob_teleop.sim.operator.build_operator` and the slave's environment
:func:`eaob_teleop.sim.environment.build_environment`, all built from a scenario file
(:func:`eaob_teleop.scenario.load_scenario`) by the offline runners' own builder
(:func:`eaob_teleop.scenario.assemble.build_devices`). This module only schedules steps and
translates messages.

Scenario -> devices (:func:`build_devices`):
- ``type: bilateral``: master = ``plant.master`` + ``sensor.master`` with the ``operator`` as its
  external torque (T_ext = -T_h); slave = ``plant.slave`` + ``sensor.slave`` + ``environment``.
  Encoder noise from ``numpy.random.default_rng([seed, 2])`` (master) and ``[seed, 3]`` (slave)
  (:func:`eaob_teleop.scenario.assemble.encoder_rng`, the runner's streams).
- ``type: single_arm``: each simulated side is the scenario's arm (``plant``, ``sensor``), the
  slave with the ``environment``, the master in free motion (no operator in that schema); the
  encoder noise of each from ``default_rng(seed)``, as :func:`eaob_teleop.run.run_scenario`.

Topics (relative; with ``role: both`` the node runs in the root namespace and prefixes
``master/`` and ``slave/``, with ``master`` or ``slave`` it runs inside ``-r __ns:=/<side>``):
- pub ``hw/encoder`` (sensor_msgs/JointState: ``position`` = y_k, quantized + noise as the
  scenario's ``sensor`` says; ``header.stamp`` = t_k).
- pub ``truth`` (sensor_msgs/JointState: ``position`` = q(t_k), ``velocity`` = qd(t_k),
  ``effort`` = the true external torque T_ext(t_k, q, qd) of (3.9): T_e on the slave, -T_h on the
  master). For metrics and recording only; no observer or controller may read it.
- sub ``hw/torque`` (sensor_msgs/JointState: ``effort``), from the ``device`` node. A torque of
  the wrong size, with NaN/inf or beyond ``max_torque`` (the simulated actuators' physical maximum)
  is rejected and counted (zero / the last good one is applied); in realtime also one stamped
  more than 5 ms ahead of the system clock (``torque_future``).
- Serialized messages: ``hw/torque`` is taken raw and decoded by
  :func:`eaob_teleop.bag.cdr.decode_joint_state` (a payload that is no JointState is counted,
  ``torque_malformed`` / ``last_torque_malformed``, and never applied); ``hw/encoder`` and
  ``truth`` go out as CDR bytes (:class:`eaob_teleop.bag.cdr.JointStateEncoder`), the messages
  rclpy would write (the wire types are unchanged).
- pub ``/clock`` (rosgraph_msgs/Clock), lockstep only.
- pub ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), 1 Hz wall time: the counters; in
  realtime also the sensor-to-torque latency of every ``hw/torque`` that reaches the simulator
  (receive time on the system clock minus the stamp, i.e. the encoder sample's), since the start,
  per side: ``torque_latency_{n,p50_us,p99_us,max_us}_<side>`` (5 us bins).

Modes (parameter ``mode``):
- ``realtime``: a wall-clock timer at 1/dt. Each tick integrates every plant over one period with
  the latest accepted ``hw/torque`` (held, ZOH), then publishes the new sample stamped with the
  node's clock (system time). Late torque is simply applied from the next period on. With
  ``realtime_wait_graph`` the first sample waits until the graph is up, as lockstep's step 0
  does (below); ``realtime_overruns`` counts from the first sample.
- ``lockstep``: the simulator owns ``/clock``. Step k (t_k = k dt, stamps t_k in integer ns):
  1. publish ``/clock`` = t_k, then ``hw/encoder`` stamped t_k for every side, then ``truth``;
  2. wait until, for every side, a ``hw/torque`` with ``header.stamp == t_k`` has arrived (older
     stamps are counted as late and ignored, newer ones as early and ignored; a second torque for
     a side already answered is ignored);
  3. integrate every plant over [t_k, t_k+1] with its torque held, k += 1, go to 1.
  If the torques of a step have not all arrived ``lockstep_timeout_s`` (wall time) after the
  encoders were published, the missing sides are counted (``lockstep_timeouts_<side>``), a
  warning is logged, and the step proceeds with ZERO torque on those sides (the safe value: no
  commanded torque; the device's own watchdog adds damping once it trips, and from then on the
  device answers every sample itself, so a dead controller costs ``watchdog_timeout_s / dt``
  timeouts, not one per remaining step). Over a timed-out step the device's ``joint_states``
  effort (the last torque it sent) is not what was applied; the timeout counters say so. The run ends after
  ``max_steps`` samples (0 = the scenario's duration: round(duration_s / dt) + 1 samples, like
  the offline runner, which also does not integrate past its last sample); ``finished`` is set.
  Before step 0 the simulator waits (wall time) until every ``hw/encoder`` has a subscriber and
  every ``hw/torque`` a publisher, then ``lockstep_start_delay_s`` more for the rest of discovery
  (recorder, /clock users), so the first samples are not lost; with ``lockstep_wait_graph``
  and ``lockstep_wait_recorder`` (what run_all.sh sets) until every side's chain publishes and
  the recorder subscribes to every topic that has a publisher.

Why lockstep simulates both devices in one process (``role: both``): a ROS graph may have only
one ``/clock`` owner, and the two sides of a bilateral pair must advance together: with two
simulators each waiting for its own torque, nothing would order master step k against slave
step k, and two /clock publishers would fight. One process gives one clock, one step counter and
a fixed order (master then slave) for publishing, integrating and drawing encoder noise, so the
graph's trajectory is deterministic and equal to the offline runner's for the same seed.

Time for the other nodes: in lockstep run them with ``use_sim_time:=true``; they act on message
stamps (the encoder's t_k, copied through joint_states, estimate and torque_cmd into hw/torque),
never on their own clocks, so the graph computes the same values at any wall speed. phantom_sim
itself never uses sim time: its pacing and timeout timers run on the steady (wall) clock.
"""

from __future__ import annotations

import math
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ..bag.cdr import JointStateEncoder, decode_joint_state, encode_clock
from ..scenario import Scenario, assemble, load_scenario
from ..safety import stamp_problem
from .runtime import (SkipCounter, accept_cli_values, callback_error_values, declare_from_scenario,
                      guarded, publish_diagnostics, run_node)

__all__ = ["PhantomSimNode", "SimDevice", "build_devices", "latency_summary", "wall_lag", "progress_line", "main", "SIDES"]

SIDES = ("master", "slave")


class SimDevice:
    """One simulated device: a Plant, its Encoder and its external torque (no rclpy).

    Attributes:
        side: "master" | "slave"; plant, encoder, external (the plant's environment).
    """

    def __init__(self, side: str, plant, encoder) -> None:
        self.side = side
        self.plant = plant
        self.encoder = encoder
        self.external = plant.environment
        self.n = plant.n

    def measure(self) -> np.ndarray:
        """y_k of the current state (one noise draw)."""
        return self.encoder.measure(self.plant.q)

    def truth(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, T_ext(t, q, qd)) now."""
        q, qd = self.plant.q, self.plant.qd
        return q, qd, self.external.torque(t, q, qd)

    def step(self, tau, dt: float, t: float) -> None:
        self.plant.step(tau, dt, t)


#: realtime: the sensor-to-torque latency histogram (per side) of what reaches the simulator,
#: 5 us bins up to 0.5 s (the last bin holds everything later)
_LAT_BIN_NS = 5_000
_LAT_BINS = 100_000
#: realtime: an hw/torque stamped more than this ahead of the system clock is rejected (ns)
_FUTURE_TOL_NS = 5_000_000


def latency_summary(hist: np.ndarray) -> dict:
    """``{"n", "p50_us", "p99_us", "max_us"}`` of a latency histogram (:data:`_LAT_BIN_NS` bins;
    a percentile is the upper edge of the bin it falls in; NaN with no sample)."""
    n = int(hist.sum())
    if n == 0:
        return {"n": 0, "p50_us": math.nan, "p99_us": math.nan, "max_us": math.nan}
    cum = np.cumsum(hist)
    edge = lambda i: (int(i) + 1) * _LAT_BIN_NS / 1e3  # noqa: E731
    return {"n": n, "p50_us": edge(np.searchsorted(cum, 0.5 * n)),
            "p99_us": edge(np.searchsorted(cum, 0.99 * n)), "max_us": edge(np.flatnonzero(hist)[-1])}


#: lockstep: the longest wait (wall s, after lockstep_start_delay_s) for every /clock reader to match
CLOCK_MATCH_WAIT_S = 5.0

#: lockstep: a progress line ("lockstep: K of N steps ...") at most this often (wall s)
PROGRESS_PERIOD_S = 5.0


def progress_line(done: int, total: int, wall_s: float) -> str:
    """``lockstep: DONE of TOTAL steps (R steps/s, ~S s left)`` after ``wall_s`` of stepping."""
    rate = done / wall_s if wall_s > 0 else 0.0
    left = (total - done) / rate if rate > 0 else float("inf")
    return f"lockstep: {done} of {total} steps ({rate:.0f} steps/s, ~{left:.0f} s left)"


def wall_lag(first_ns: int | None, now_ns: int, k: int, dt: float) -> tuple[float, float]:
    """Realtime: how far the simulation (sample k, period dt) is behind the wall clock since the
    first sample (s; >= 0 when it falls behind), and the realtime factor (simulated s per wall s)."""
    if first_ns is None or k <= 0:
        return 0.0, 1.0
    wall = (now_ns - first_ns) * 1e-9
    sim = k * dt
    return wall - sim, (sim / wall if wall > 0 else 1.0)


def build_devices(cfg: Scenario, sides=SIDES, seed: int | None = None) -> dict[str, SimDevice]:
    """The scenario's simulated devices, built by :func:`eaob_teleop.scenario.assemble.build_devices`
    (the offline runners' builder)."""
    return {side: SimDevice(side, d.plant, d.encoder)
            for side, d in assemble.build_devices(cfg, sides, seed).items()}


class PhantomSimNode(Node):
    """The simulator node; ``parameter_overrides`` / ``--params-file`` configure it."""

    def __init__(self, **kwargs) -> None:
        super().__init__("phantom_sim", **kwargs)
        accept_cli_values(self)            # ros2 param load / set: arrays as ros2cli sends them
        self._declare_parameters()
        g = self._settings()
        self._build_world(g)
        self._init_state()
        self._create_interfaces()

    def _declare_parameters(self) -> None:
        ro = dict(read_only=True)
        self.declare_parameter("scenario", "phantom_3dof_delayed", ParameterDescriptor(
            description="scenario name (config/scenarios/NAME.yaml) or path to a scenario file", **ro))
        self.declare_parameter("scenario_overrides", [""], ParameterDescriptor(  # [""] = none; set, so dump works
            description="key=value overrides applied to the scenario (as eaob-scenario --set)", **ro))
        self.declare_parameter("role", "both", ParameterDescriptor(
            description="master | slave | both (both: one process simulates the pair)", **ro))
        self.declare_parameter("mode", "realtime", ParameterDescriptor(
            description="realtime (wall clock at 1/dt) | lockstep (owns /clock, waits for torque)", **ro))
        self.declare_parameter("seed", -1, ParameterDescriptor(
            description="encoder noise seed; -1 = the scenario's seed",
            integer_range=[IntegerRange(from_value=-1, to_value=2**31 - 1, step=1)], **ro))
        self.declare_parameter("lockstep_timeout_s", 1.0, ParameterDescriptor(
            description="lockstep: wall time to wait for a step's torque before applying zero",
            floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=3600.0)]))
        self.declare_parameter("lockstep_start_delay_s", 0.2, ParameterDescriptor(
            description="lockstep: wall time to let discovery settle (recorder, /clock users) once "
                        "every hw/encoder has a subscriber and hw/torque a publisher, before step 0",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=60.0)], **ro))
        self.declare_parameter("lockstep_wait_graph", False, ParameterDescriptor(
            description="lockstep: before step 0 also wait until every side's observer and "
                        "controller publish (estimate, torque_cmd) and, with recorder, until the "
                        "node named recorder subscribes to every topic that has a publisher",
            **ro))
        self.declare_parameter("lockstep_wait_recorder", False, ParameterDescriptor(
            description="lockstep: with lockstep_wait_graph, also wait for the recorder (see there)",
            **ro))
        self.declare_parameter("lockstep_wait_clock_readers", [""], ParameterDescriptor(
            description="lockstep: before step 0 also wait until a node of each of these names "
                        "subscribes to /clock (e.g. a benchmark's measuring probe, which must see "
                        "step 0); empty: none", **ro))
        self.declare_parameter("lockstep_wait_relay", False, ParameterDescriptor(
            description="lockstep: publish sample k only once the delay_relay has delivered the "
                        "packets due at t_k (its /relay/tick k after /clock k), so that every "
                        "controller holds them before estimate k arrives, as in the offline runner "
                        "(without it the relay races the encoder -> device -> observer chain when "
                        "they run in separate processes); a missing tick is waited for "
                        "lockstep_timeout_s, then counted (relay_tick_timeouts) and the sample goes out. "
                        "run_all.sh has the controllers wait for the tick instead (their "
                        "lockstep_wait_relay: the same order, two sequential hops fewer per step); "
                        "either way step 0 waits until the relay is up",
            **ro))
        self.declare_parameter("realtime_wait_graph", False, ParameterDescriptor(
            description="realtime: publish the first sample only once the graph is up, as lockstep "
                        "waits before step 0 (every hw/encoder subscribed and hw/torque published; "
                        "what lockstep_wait_graph / lockstep_wait_recorder add; then "
                        "lockstep_start_delay_s): nothing is lost at the start when the simulator "
                        "is not started last (every node in one process, run_all.sh --composed all)",
            **ro))
        self.declare_parameter("max_steps", 0, ParameterDescriptor(
            description="samples to simulate; 0 = the scenario's duration (round(duration_s/dt) + 1)",
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)], **ro))
        self.declare_parameter("max_torque", 10.0, ParameterDescriptor(
            description="the simulated actuators' physical maximum (N m): an hw/torque beyond it "
                        "(or of the wrong size, or non-finite) is rejected and counted", **ro))

    def _settings(self) -> dict:
        """The structural parameters, checked."""
        g = {k: self.get_parameter(k).value for k in ("scenario", "role", "mode", "seed", "max_steps")}
        try:
            g["scenario_overrides"] = [s for s in self.get_parameter("scenario_overrides").value if s]
        except ParameterUninitializedException:        # not given: no overrides
            g["scenario_overrides"] = []
        if g["role"] not in ("master", "slave", "both"):
            raise ValueError(f"role: expected master, slave or both, got {g['role']!r}")
        if g["mode"] not in ("realtime", "lockstep"):
            raise ValueError(f"mode: expected realtime or lockstep, got {g['mode']!r}")
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is ignored: phantom_sim runs on the wall clock "
                                      "(in lockstep it publishes /clock itself)")
        return g

    def _build_world(self, g: dict) -> None:
        """The scenario and its devices (the offline runners' builder)."""
        self.cfg = load_scenario(g["scenario"], overrides=list(g["scenario_overrides"] or []))
        self.role, self.mode = g["role"], g["mode"]
        self.sides = SIDES if self.role == "both" else (self.role,)
        self.devices = build_devices(self.cfg, self.sides, None if g["seed"] < 0 else g["seed"])
        self.dt = self.cfg.dt
        self.dt_ns = int(round(self.dt * 1e9))
        self.n = next(iter(self.devices.values())).n
        # the model's physical joints (joint1, joint3 for the 2-DOF Phantom), as the device says
        model = self.cfg.build_model()
        self.joint_names = list(model.joint_names)
        src = f"scenario {self.cfg.name}"
        declare_from_scenario(self, "model", model.name, f"{src}, model", "the simulated devices' model")
        declare_from_scenario(self, "joint_names", self.joint_names, f"{src}, model {model.name}",
                              "the joints of the JointState messages")
        N = int(round(self.cfg.duration_s / self.dt)) + 1
        self.max_steps = int(g["max_steps"]) or N

    def _init_state(self) -> None:
        """The step counter, the torques held, the counters."""
        # k = index of the sample last published (-1: none yet)
        self.k = -1
        self.finished = False
        self.published = {s: 0 for s in self.sides}
        self.tau = {s: np.zeros(self.n) for s in self.sides}       # realtime: latest accepted
        self._pending: set[str] = set()
        self._got: dict[str, np.ndarray] = {}
        self._deadline_ns = 0
        self._start_ns = None
        self.last_torque_rejection = ""
        self.counts = {"steps": 0, "torque_rejected": 0, "torque_future": 0, "torque_late": 0,
                       "torque_early": 0,
                       "torque_duplicate": 0, "realtime_overruns": 0, "diverged": 0,
                       "relay_tick_timeouts": 0,
                       **{f"lockstep_timeouts_{s}": 0 for s in self.sides}}
        self._await_tick: int | None = None          # lockstep: sample k waiting for /relay/tick k
        self._progress_t0_ns: int | None = None      # lockstep: wall time of the first step
        self._progress_last_ns = 0
        self._max_torque = float(self.get_parameter("max_torque").value)
        if not math.isfinite(self._max_torque) or self._max_torque <= 0:
            raise ValueError(f"max_torque: expected a finite value > 0, got {self._max_torque!r}")
        runner = self.cfg.data.get("runner") or {}
        self._divergence_bound = float(runner.get("divergence_bound", 50.0))

    def _create_interfaces(self) -> None:
        """Publishers, subscriptions and timers of the configured role and mode."""
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        prefix = {s: (f"{s}/" if self.role == "both" else "") for s in self.sides}
        self.enc_pub = {s: self.create_publisher(JointState, f"{prefix[s]}hw/encoder", 10) for s in self.sides}
        self.truth_pub = {s: self.create_publisher(JointState, f"{prefix[s]}truth", 10) for s in self.sides}
        # hw/torque taken raw (decode_joint_state; a payload that is no JointState is counted in
        # torque_malformed, never applied), hw/encoder and truth published as CDR bytes
        self._torque_in = {s: SkipCounter() for s in self.sides}
        self._subs = {s: self._torque_in[s].subscribe(self, JointState, f"{prefix[s]}hw/torque",
                                                      lambda m, s=s: self._on_torque(s, m), 10,
                                                      decode=decode_joint_state)
                      for s in self.sides}
        self._encoder = JointStateEncoder(self.joint_names)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10) if self.mode == "lockstep" else None
        self._wait_relay = self.mode == "lockstep" and bool(self.get_parameter("lockstep_wait_relay").value)
        if self._wait_relay:
            self.create_subscription(ClockMsg, "/relay/tick", self._on_relay_tick, 10)
        if self.mode == "lockstep":
            self.create_timer(min(0.01, self.get_parameter("lockstep_timeout_s").value / 10),
                              self._lockstep_tick, clock=self._wall)
        else:
            self.create_timer(self.dt, self._realtime_tick, clock=self._wall)
            self._last_tick_ns = None
            self._first_tick_ns = None
            self._rt_wait = bool(self.get_parameter("realtime_wait_graph").value)
        self._lat_hist = {s: np.zeros(_LAT_BINS, dtype=np.int64) for s in self.sides}
        self.create_timer(1.0, self._publish_diagnostics, clock=self._wall)

    # --- common -----------------------------------------------------------------------
    def _check(self, msg: JointState) -> np.ndarray | None:
        """The torque of ``msg``, or None (counted, the reason in ``last_torque_rejection``):
        the wrong size, NaN/inf, beyond ``max_torque``; the reason names the index and value."""
        try:
            tau = np.asarray(msg.effort, dtype=float)
        except (TypeError, ValueError):
            tau = np.zeros(0)
        why = None
        if tau.shape != (self.n,):
            why = f"effort: expected {self.n} values, got {tau.size}"
        else:
            for i, x in enumerate(tau.tolist()):
                if not math.isfinite(x):
                    why = f"effort[{i}] = {x!r} is not finite"
                elif abs(x) > self._max_torque:
                    why = f"effort[{i}] = {x!r} beyond max_torque {self._max_torque:g} N m"
                if why:
                    break
        if why is not None:
            self.counts["torque_rejected"] += 1
            self.last_torque_rejection = why
            return None
        return tau

    def _t(self, k: int) -> float:
        """t_k as the offline runners compute it (k dt rounded to 1e-12 s)."""
        return float(np.round(k * self.dt, 12))

    def _publish_sample(self, k: int, stamp_ns: int) -> None:
        # every side's encoder first, then the truths (recording only): each side's control chain
        # is queued before the truth work; the noise is drawn per side in the same order as ever
        tk = self._t(k)
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        enc = self._encoder.encode
        for s in self.sides:
            self.enc_pub[s].publish(enc(sec, nsec, "", self.devices[s].measure().tolist()))
        for s in self.sides:
            q, qd, te = self.devices[s].truth(tk)
            self.truth_pub[s].publish(enc(sec, nsec, "", q.tolist(), qd.tolist(), te.tolist()))
            self.published[s] += 1
        self.k = k
        self.counts["steps"] = k + 1

    @guarded
    def _on_torque(self, side: str, msg) -> None:
        """``msg``: a decoded hw/torque JointState (:class:`~eaob_teleop.bag.cdr.JointStateView`)."""
        if self.mode == "realtime":
            # sensor-to-torque latency: now (system clock, what the encoder stamps are) minus the
            # stamp, which the device copies from the encoder sample it answers
            now = time.time_ns()
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if stamp_problem(stamp_ns, now, _FUTURE_TOL_NS, None) is not None:
                self.counts["torque_future"] += 1    # stamped ahead of the clock: never applied
                return
            lat_ns = now - stamp_ns
            self._lat_hist[side][min(max(lat_ns, 0) // _LAT_BIN_NS, _LAT_BINS - 1)] += 1
            tau = self._check(msg)
            if tau is not None:
                self.tau[side] = tau
            return
        if self.finished or self.k < 0:
            return
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        t_k = self.k * self.dt_ns
        if ns < t_k:
            self.counts["torque_late"] += 1
            return
        if ns > t_k:
            self.counts["torque_early"] += 1
            return
        if side not in self._pending:
            self.counts["torque_duplicate"] += 1
            return
        tau = self._check(msg)
        if tau is None:
            return                                  # keep waiting for a good one (or the timeout)
        self._got[side] = tau
        self._pending.discard(side)
        if not self._pending:
            self._advance()

    # --- lockstep ---------------------------------------------------------------------
    def _lockstep_publish(self, k: int) -> None:
        t_ns = k * self.dt_ns
        self.clock_pub.publish(encode_clock(t_ns))   # CDR bytes (bag.cdr), the Clock message
        self._deadline_ns = (self._wall.now().nanoseconds
                             + int(self.get_parameter("lockstep_timeout_s").value * 1e9))
        if self._wait_relay:
            self._await_tick = k                    # the sample goes out on /relay/tick k
            return
        self._release_sample(k)

    def _release_sample(self, k: int) -> None:
        self._await_tick = None
        self._pending = set(self.sides)
        self._got = {}
        self._publish_sample(k, k * self.dt_ns)
        self._deadline_ns = (self._wall.now().nanoseconds
                             + int(self.get_parameter("lockstep_timeout_s").value * 1e9))

    @guarded
    def _on_relay_tick(self, msg: ClockMsg) -> None:
        k = self._await_tick
        if k is not None and msg.clock.sec * 1_000_000_000 + msg.clock.nanosec == k * self.dt_ns:
            self._release_sample(k)

    def _advance(self) -> None:
        k = self.k
        if k + 1 >= self.max_steps:                 # the last sample: no integration past it
            self.finished = True
            self._pending = set()
            self.get_logger().info(f"lockstep: {k + 1} steps done (t = {self._t(k):.6f} s)")
            return
        tk = self._t(k)
        if not self._step_devices({s: self._got.get(s, np.zeros(self.n)) for s in self.sides}, tk):
            return
        self._report_progress(k + 1)
        self._lockstep_publish(k + 1)

    def _report_progress(self, done: int) -> None:
        """Lockstep: a progress line every PROGRESS_PERIOD_S of wall time (demo.sh shows it)."""
        now = self._wall.now().nanoseconds
        if self._progress_t0_ns is None:
            self._progress_t0_ns = self._progress_last_ns = now
            return
        if now - self._progress_last_ns >= PROGRESS_PERIOD_S * 1e9:
            self._progress_last_ns = now
            self.get_logger().info(progress_line(done, self.max_steps, (now - self._progress_t0_ns) * 1e-9))

    def _step_devices(self, taus: dict, tk: float) -> bool:
        """Integrate every device over [t_k, t_k+1]; a diverged plant (non-finite state or |q|
        beyond the scenario's runner.divergence_bound) ends the simulation cleanly (reported,
        counted; nothing more is published), as the offline runners end a diverged loop."""
        for s in self.sides:
            self.devices[s].step(taus[s], self.dt, tk)
        for s in self.sides:
            q, qd = self.devices[s].plant.q, self.devices[s].plant.qd
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or \
                    float(np.max(np.abs(q))) > self._divergence_bound:
                self.finished = True
                self._pending = set()
                self.counts["diverged"] += 1
                self.get_logger().error(
                    f"{s} plant diverged after t = {tk:.6f} s (|q| beyond "
                    f"{self._divergence_bound:g} rad or non-finite): simulation stopped")
                return False
        return True

    def _ready_to_start(self) -> bool:
        if not all(self.enc_pub[s].get_subscription_count() > 0
                   and self.count_publishers(self._subs[s].topic_name) > 0 for s in self.sides):
            return False
        # the relay is up when the sample waits for its tick, or when anyone else does (the
        # controllers' lockstep_wait_relay; the recorder's subscription does not count)
        if self.count_publishers("/relay/tick") == 0 and (
                self._wait_relay or any(i.node_name != "recorder"
                                        for i in self.get_subscriptions_info_by_topic("/relay/tick"))):
            return False
        wanted = {n for n in self.get_parameter("lockstep_wait_clock_readers").value if n}
        if wanted and not wanted <= {i.node_name for i in self.get_subscriptions_info_by_topic("/clock")}:
            return False
        if not self.get_parameter("lockstep_wait_graph").value:
            return True
        # the whole chain of every side is up (so step 0 is answered, not timed out) ...
        for s in self.sides:
            ns = self._subs[s].topic_name.rsplit("/hw/torque", 1)[0]
            if self.count_publishers(f"{ns}/estimate") == 0 or self.count_publishers(f"{ns}/torque_cmd") == 0:
                return False
        # ... and the recorder listens on every topic that has a publisher (nothing lost at start:
        # its discovery runs every discovery_period_s, so "subscribed to the simulator's topics"
        # is not "subscribed to the controllers' and the relay's")
        if self.get_parameter("lockstep_wait_recorder").value:
            return self._recorder_listens()
        return True

    #: topics the recorder leaves out by default (eaob_teleop.nodes.recorder) or that carry no step
    _UNRECORDED = frozenset({"/rosout", "/parameter_events", "/diagnostics"})

    def _recorder_listens(self) -> bool:
        """True once a node named ``recorder`` subscribes to every topic of the graph that has a
        publisher (the simulator's own /clock, hw/encoder and truth included)."""
        if not all(self.enc_pub[s].get_subscription_count() >= 2
                   and self.truth_pub[s].get_subscription_count() >= 1 for s in self.sides):
            return False
        for topic, _types in self.get_topic_names_and_types():
            if topic in self._UNRECORDED or self.count_publishers(topic) == 0:
                continue
            if not any(i.node_name == "recorder" for i in self.get_subscriptions_info_by_topic(topic)):
                return False
        return True

    @guarded
    def _lockstep_tick(self) -> None:
        if self.finished:
            return
        if self._await_tick is not None:            # sample k waits for the relay's tick k
            if self._wall.now().nanoseconds > self._deadline_ns:
                self.counts["relay_tick_timeouts"] += 1
                self.get_logger().warning(
                    f"lockstep: no /relay/tick for t_k = {self._t(self._await_tick):.6f} s within "
                    f"lockstep_timeout_s; publishing the sample without it")
                self._release_sample(self._await_tick)
            return
        if self.k < 0:
            now = self._wall.now().nanoseconds
            if not self._ready_to_start():
                self._start_ns = None
            elif self._start_ns is None:
                self._start_ns = now + int(self.get_parameter("lockstep_start_delay_s").value * 1e9)
            elif now >= self._start_ns:
                # every /clock reader of the graph matched (DDS matching, not only discovered: a
                # relay that missed /clock 0 would deliver and tick nothing for step 0), for at
                # most CLOCK_MATCH_WAIT_S more (a reader that never matches, e.g. a stranger's
                # with an incompatible QoS, must not hold the start for good)
                unmatched = self.count_subscribers("/clock") - self.clock_pub.get_subscription_count()
                if unmatched > 0 and now < self._start_ns + int(CLOCK_MATCH_WAIT_S * 1e9):
                    return
                if unmatched > 0:
                    self.get_logger().warning(f"lockstep: {unmatched} /clock reader(s) still not "
                                              f"matched after {CLOCK_MATCH_WAIT_S:g} s; starting")
                self._lockstep_publish(0)
            return
        if self._pending and self._wall.now().nanoseconds > self._deadline_ns:
            missing = sorted(self._pending)
            for s in missing:
                self.counts[f"lockstep_timeouts_{s}"] += 1
            self.get_logger().warning(
                f"lockstep: no hw/torque stamped t_k = {self._t(self.k):.6f} s from {', '.join(missing)} "
                f"within lockstep_timeout_s; applying zero torque over this step")
            self._pending = set()
            self._advance()

    # --- realtime ---------------------------------------------------------------------
    @guarded
    def _realtime_tick(self) -> None:
        if self.finished:
            return
        now = self._wall.now().nanoseconds
        if self._rt_wait:                           # the first sample only once the graph is up
            if not self._ready_to_start():
                self._start_ns = None
                return
            if self._start_ns is None:
                self._start_ns = now + int(self.get_parameter("lockstep_start_delay_s").value * 1e9)
            if now < self._start_ns:
                return
            self._rt_wait = False                   # overruns count from the first sample on
        if self._last_tick_ns is not None and now - self._last_tick_ns > 1.5 * self.dt_ns:
            self.counts["realtime_overruns"] += 1
        self._last_tick_ns = now
        if self._first_tick_ns is None:
            self._first_tick_ns = now                # the wall time of sample 0
        if self.k + 1 >= self.max_steps:
            self.finished = True
            return
        if self.k >= 0:
            if not self._step_devices({s: self.tau[s] for s in self.sides}, self._t(self.k)):
                return
        self._publish_sample(self.k + 1, self.get_clock().now().nanoseconds)

    # --- diagnostics --------------------------------------------------------------------
    @guarded
    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()
        status.name = self.get_fully_qualified_name()
        status.hardware_id = f"{self.cfg.name} ({self.role}, {self.mode})"
        timeouts = sum(v for k, v in self.counts.items() if k.startswith("lockstep_timeouts_"))
        if timeouts or self.counts["torque_rejected"]:
            status.level = DiagnosticStatus.WARN
            status.message = f"{timeouts} lockstep timeouts, {self.counts['torque_rejected']} torques rejected"
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        values = {"t_s": round(self._t(max(self.k, 0)), 9), "finished": self.finished, **self.counts,
                  "torque_malformed": sum(c.malformed for c in self._torque_in.values()),
                  "last_torque_malformed": next((c.last_malformed for c in self._torque_in.values()
                                                 if c.last_malformed), ""),
                  "last_torque_rejection": self.last_torque_rejection, **callback_error_values(self)}
        if self.mode == "realtime":
            lag, factor = wall_lag(self._first_tick_ns, self._wall.now().nanoseconds, self.k, self.dt)
            values.update({"behind_wall_s": round(lag, 6), "realtime_factor": round(factor, 4)})
            if lag > 0.1 and not self.finished and status.level == DiagnosticStatus.OK:
                status.level = DiagnosticStatus.WARN
                status.message = (f"{lag:.3f} s behind the wall clock (realtime factor {factor:.2f}): "
                                  "the graph cannot keep up with 1/dt")
            for s in self.sides:
                values.update({f"torque_latency_{k}_{s}": v for k, v in latency_summary(self._lat_hist[s]).items()})
        publish_diagnostics(self, self.diag_pub, status, values)


def main(args=None) -> None:
    run_node(PhantomSimNode, args)


if __name__ == "__main__":
    main()
