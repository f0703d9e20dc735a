"""phantom_sim in lockstep (and realtime) against the core Plant + Encoder driven offline.

Launch-free: the simulator and a fake "controller" share a private rclpy Context and one
executor; the controller answers every hw/encoder sample with a hw/torque stamped the same, a
deterministic function of the sample, so the offline replay can recompute every torque.
"""

import math
import os

import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from eaob_teleop.scenario import load_scenario
from eaob_teleop.models import make_model
from eaob_teleop.nodes.phantom_sim import PhantomSimNode, wall_lag
from eaob_teleop.sim.environment import NoEnvironment, build_environment
from eaob_teleop.sim.operator import build_operator
from eaob_teleop.sim.plant import Plant
from eaob_teleop.sim.sensors import Encoder

from node_harness import NodeHarness

SIDES = ("master", "slave")

SINGLE_ARM = {
    "description": "test: planar 2-DOF, noisy quantized encoder, one-sided wall",
    "type": "single_arm",
    "model": "planar_2dof",
    "dt": 0.001,
    "duration_s": 1.0,
    "seed": 3,
    "plant": {"theta": [1.0, 2.0], "vv": [0.065, 0.065], "vc": [0.013, 0.013], "q0": [0.29, 0.1],
              "qd0": [0.5, -0.2], "substeps": 2},
    "sensor": {"resolution": [1e-4, 2e-4], "noise_var": [1e-6, 4e-6]},
    "desired": [{"offset": 0.0, "sines": [{"amp": 0.5, "freq": 1.0}]},
                {"offset": 0.0, "sines": [{"amp": 0.7, "freq": 1.0}]}],
    "controller": {"law": "computed_torque", "Kp": [49.0, 49.0], "Kd": [14.0, 14.0]},
    "environment": [{"type": "spring_wall", "stiffness": [50.0, 10.0], "position": [0.3, 0.3]}],
    "estimators": {"ieaob1": {"kind": "ieaob", "order": 1}},
}


def law(side: str, k: int, y) -> np.ndarray:
    """The fake controller's torque: depends on the sample, the step and the side."""
    y = np.asarray(y, dtype=float)
    sign = 1.0 if side == "master" else -1.0
    return -0.5 * y + sign * 0.05 * np.array([math.sin(0.02 * k + i) for i in range(y.size)])


#: a DDS domain of this test process's own: other test processes on the host (default domain) do
#: not cross-talk with these fixed topic names (/clock, /slave/hw/torque, ...)
DOMAIN_ID = 1 + os.getpid() % 100


class Harness(NodeHarness):
    spin_period = 0.01
    spin_timeout = 30.0

    def __init__(self, params: dict, prefix="/", skip=()):
        super().__init__(lambda c: PhantomSimNode(
            context=c, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]),
            domain_id=DOMAIN_ID, helper="fake_controller")
        self.sim = self.node
        self.dt_ns = self.sim.dt_ns
        self.skip = set(skip)
        self.enc = {s: [] for s in SIDES}
        self.truth = {s: [] for s in SIDES}
        self.sent = {s: [] for s in SIDES}
        self.clock: list[int] = []
        self.diag: list[DiagnosticArray] = []
        self.pub = {}
        for s in self.sim.sides:
            base = f"{prefix}{s}/" if self.sim.role == "both" else prefix
            self.pub[s] = self.h.create_publisher(JointState, f"{base}hw/torque", 10)
            self.h.create_subscription(JointState, f"{base}hw/encoder", lambda m, s=s: self._answer(s, m), 10)
            self.h.create_subscription(JointState, f"{base}truth", self.truth[s].append, 10)
        self.h.create_subscription(ClockMsg, "/clock",
                                   lambda m: self.clock.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec), 10)
        self.h.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, 10)

    def _answer(self, side, msg):
        self.enc[side].append(msg)
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        k = len(self.enc[side]) - 1
        if (side, k) in self.skip:
            self.sent[side].append(None)
            return
        tau = law(side, k, msg.position)
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.effort = [float(x) for x in tau]
        self.sent[side].append(tau)
        assert ns == (k * self.dt_ns if self.sim.mode == "lockstep" else ns)
        self.pub[side].publish(out)


def offline(cfg, sides, seed, N, torques):
    """Core Plant + Encoder driven with the given torques (built here, not by phantom_sim)."""
    d = cfg.data
    model = make_model(d["model"])
    n = model.n
    ys, qs = {s: [] for s in sides}, {s: [] for s in sides}
    for s in sides:
        if d["type"] == "bilateral":
            p, sen = d["plant"][s], d["sensor"][s]
            env = build_operator(d["operator"], model) if s == "master" else build_environment(d["environment"], n, model)
            rng = np.random.default_rng([seed, 2 + SIDES.index(s)])
            sub = d["plant"]["substeps"]
        else:
            p, sen = d["plant"], d["sensor"]
            env = NoEnvironment(n) if s == "master" else build_environment(d["environment"], n)
            rng = np.random.default_rng(seed)
            sub = p["substeps"]
        plant = Plant(model, p["theta"], p["vv"], p["vc"], p["q0"], p["qd0"], substeps=sub, environment=env)
        enc = Encoder(sen["resolution"], sen["noise_var"], rng=rng, n=n)
        for k in range(N):
            ys[s].append(enc.measure(plant.q))
            qs[s].append((plant.q.copy(), plant.qd.copy(), env.torque(round(k * cfg.dt, 12), plant.q, plant.qd)))
            if k < N - 1:
                plant.step(torques[s][k], cfg.dt, float(np.round(k * cfg.dt, 12)))
    return ys, qs


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "lockstep_test.yaml"
    path.write_text(yaml.safe_dump(SINGLE_ARM))
    return path


def _check_against_offline(h, cfg, seed, N, zero=()):
    torques = {s: [np.zeros(cfg.build_model().n) if t is None else t for t in h.sent[s]] for s in h.sim.sides}
    ys, truth = offline(cfg, h.sim.sides, seed, N, torques)
    for s in h.sim.sides:
        assert len(h.enc[s]) == N
        got = np.array([m.position for m in h.enc[s]])
        np.testing.assert_allclose(got, np.array(ys[s]), rtol=0, atol=1e-12)
        h.spin_until(lambda: len(h.truth[s]) == N, timeout=5.0)
        np.testing.assert_allclose([m.position for m in h.truth[s]], [q for q, _, _ in truth[s]], rtol=0, atol=1e-12)
        np.testing.assert_allclose([m.velocity for m in h.truth[s]], [v for _, v, _ in truth[s]], rtol=0, atol=1e-12)
        np.testing.assert_allclose([m.effort for m in h.truth[s]], [e for _, _, e in truth[s]], rtol=0, atol=1e-12)
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in h.enc[s]]
        assert stamps == [k * h.dt_ns for k in range(N)]
    return ys


def test_lockstep_equals_offline_plant_and_encoder(scenario_file):
    N = 60
    h = Harness({"scenario": str(scenario_file), "role": "both", "mode": "lockstep", "seed": 11,
                 "max_steps": N, "lockstep_timeout_s": 5.0})
    try:
        h.spin_until(lambda: h.sim.finished)
        cfg = load_scenario(scenario_file)
        ys = _check_against_offline(h, cfg, 11, N)
        # exactly N samples per side, /clock t_0 ... t_N-1 in steps of dt, no timeout
        assert h.clock == [k * 1_000_000 for k in range(N)]
        assert np.all(np.diff(h.clock) == 1_000_000)
        assert h.sim.published == {"master": N, "slave": N}
        assert all(h.sim.counts[f"lockstep_timeouts_{s}"] == 0 for s in SIDES)
        # the noise and quantization are really there (the comparison is not trivial)
        assert np.std(np.diff(np.array(ys["slave"])[:, 1])) > 1e-4
        # the slave wall (q1 > 0.3) acts: its truth effort is nonzero somewhere, the master's never
        assert max(abs(m.effort[0]) for m in h.truth["slave"]) > 0.0
        assert max(abs(m.effort[0]) for m in h.truth["master"]) == 0.0
    finally:
        h.close()


def test_missing_torque_times_out_is_counted_and_applies_zero(scenario_file):
    N = 12
    h = Harness({"scenario": str(scenario_file), "role": "both", "mode": "lockstep", "max_steps": N,
                 "lockstep_timeout_s": 0.2}, skip={("slave", 4)})
    try:
        h.spin_until(lambda: h.sim.finished, timeout=20.0)
        assert h.sim.counts["lockstep_timeouts_slave"] == 1 and h.sim.counts["lockstep_timeouts_master"] == 0
        cfg = load_scenario(scenario_file)
        _check_against_offline(h, cfg, cfg.seed, N)          # slave step 4 integrated with zero torque
        assert h.clock == [k * 1_000_000 for k in range(N)]
        h.spin_until(lambda: any(kv.key == "lockstep_timeouts_slave" and kv.value == "1"
                                 for d in h.diag for st in d.status for kv in st.values), timeout=5.0)
    finally:
        h.close()


def test_lockstep_bilateral_scenario_operator_on_master_environment_on_slave():
    N = 25
    h = Harness({"scenario": "phantom_3dof_delayed", "role": "both", "mode": "lockstep", "max_steps": N,
                 "lockstep_timeout_s": 5.0})
    try:
        h.spin_until(lambda: h.sim.finished)
        cfg = load_scenario("phantom_3dof_delayed")
        _check_against_offline(h, cfg, cfg.seed, N)
        assert max(abs(e) for m in h.truth["master"] for e in m.effort) > 0.0    # -T_h of the hand
    finally:
        h.close()


def test_realtime_single_side_runs_at_dt_and_applies_the_latest_torque(scenario_file):
    N = 40
    h = Harness({"scenario": str(scenario_file), "role": "slave", "mode": "realtime", "max_steps": N},
                prefix="/")
    try:
        h.spin_until(lambda: h.sim.finished and len(h.enc["slave"]) == N, timeout=20.0)
        for _ in range(20):
            h.ex.spin_once(timeout_sec=0.005)
        assert len(h.enc["slave"]) == N and h.sim.published == {"slave": N}
        stamps = np.array([m.header.stamp.sec * 1e9 + m.header.stamp.nanosec for m in h.enc["slave"]])
        assert np.all(np.diff(stamps) > 0)
        period = np.median(np.diff(stamps)) * 1e-9
        assert 0.5e-3 < period < 20e-3                           # paced by the wall clock at ~1/dt
        assert h.sim.clock_pub is None
        # how far behind the wall clock it ran: what the wall clock says against N - 1 periods
        lag, factor = wall_lag(h.sim._first_tick_ns, h.sim._last_tick_ns, h.sim.k, h.sim.dt)
        elapsed = (h.sim._last_tick_ns - h.sim._first_tick_ns) * 1e-9
        assert lag == pytest.approx(elapsed - h.sim.k * h.sim.dt, abs=1e-9)
        assert factor == pytest.approx(h.sim.k * h.sim.dt / elapsed, rel=1e-9)
    finally:
        h.close()


def test_wall_lag():
    assert wall_lag(None, 5, 3, 1e-3) == (0.0, 1.0)                      # nothing simulated yet
    assert wall_lag(0, 4_000_000, 4, 1e-3) == pytest.approx((0.0, 1.0))   # on time
    lag, factor = wall_lag(0, 10_000_000, 4, 1e-3)                         # 4 periods in 10 ms
    assert lag == pytest.approx(6e-3) and factor == pytest.approx(0.4)


def test_params_file_loads_and_bad_role_is_refused():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "config" / "nodes" / "phantom_sim.yaml"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID, args=["--ros-args", "--params-file", str(path)])
    try:
        node = PhantomSimNode(context=ctx)
        assert node.role == "both" and node.mode == "realtime" and node.cfg.name == "phantom_3dof_delayed"
        assert set(node.devices) == set(SIDES) and node.n == 3
        assert node.max_steps == int(round(node.cfg.duration_s / node.dt)) + 1
        node.destroy_node()
        with pytest.raises(ValueError, match="role"):
            PhantomSimNode(context=ctx, parameter_overrides=[Parameter("role", value="left")])
    finally:
        ctx.try_shutdown()


def test_lockstep_through_device_nodes_and_a_dead_controller_trips_the_watchdog(scenario_file):
    """phantom_sim (both) -> device (per side) -> fake controller on joint_states/torque_cmd.

    The controller answers every joint_states with torque_cmd stamped the same until it "dies"
    after sample K_DEAD on the slave. The simulator then times out (zero torque, counted) until
    the slave device's watchdog trips, from where the device answers every sample itself with
    -B qd, stamped as the sample, and the lockstep runs on without timeouts.
    """
    from eaob_teleop.nodes.device import DeviceNode

    N, K_DEAD, WD = 40, 15, 0.004
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    sim = PhantomSimNode(context=ctx, parameter_overrides=[
        Parameter("scenario", value=str(scenario_file)), Parameter("role", value="both"),
        Parameter("mode", value="lockstep"), Parameter("max_steps", value=N),
        Parameter("lockstep_timeout_s", value=0.3)])
    devs = {s: DeviceNode(context=ctx, namespace=f"/{s}", parameter_overrides=[
        Parameter("role", value=s), Parameter("joint_names", value=["j1", "j2"]),
        Parameter("torque_limits", value=[50.0, 50.0]), Parameter("damping", value=[0.5, 0.5]),
        Parameter("max_torque_limits", value=[50.0]), Parameter("max_damping", value=[0.5]),
        Parameter("watchdog_timeout_s", value=WD), Parameter("use_sim_time", value=True)]) for s in SIDES}
    h = rclpy.create_node("fake_controller", context=ctx)
    js = {s: [] for s in SIDES}
    hw = {s: [] for s in SIDES}
    sent = {s: {} for s in SIDES}
    pubs = {s: h.create_publisher(JointState, f"/{s}/torque_cmd", 10) for s in SIDES}

    def answer(side, msg):
        js[side].append(msg)
        k = len(js[side]) - 1
        if side == "slave" and k > K_DEAD:
            return
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.effort = [float(x) for x in law(side, k, msg.position)]
        sent[side][k] = np.array(out.effort)
        pubs[side].publish(out)

    for s in SIDES:
        h.create_subscription(JointState, f"/{s}/joint_states", lambda m, s=s: answer(s, m), 10)
        h.create_subscription(JointState, f"/{s}/hw/torque", hw[s].append, 10)
    ex = SingleThreadedExecutor(context=ctx)
    for node in (sim, *devs.values(), h):
        ex.add_node(node)
    try:
        clock = h.get_clock()
        t0 = clock.now().nanoseconds
        while not (sim.finished and all(len(js[s]) == N for s in SIDES)):
            ex.spin_once(timeout_sec=0.01)
            assert clock.now().nanoseconds - t0 < 30e9, "timed out"
        # the master's loop: joint_states effort k = the torque applied over [k-1, k]
        for k in range(1, N):
            np.testing.assert_array_equal(js["master"][k].effort, sent["master"][k - 1])
        assert list(js["master"][0].effort) == [0.0, 0.0]
        # slave: commands stop after K_DEAD; timeouts until the watchdog trips (WD / dt samples)
        timeouts = sim.counts["lockstep_timeouts_slave"]
        assert timeouts == round(WD / sim.dt) and sim.counts["lockstep_timeouts_master"] == 0
        assert devs["slave"].safety.counts.watchdog_trips == 1
        k_trip = K_DEAD + 1 + timeouts
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in hw["slave"]]
        assert stamps == sorted(set(stamps))                             # one torque per stamp
        assert stamps[-1] == (N - 1) * sim.dt_ns and len(stamps) == K_DEAD + 1 + (N - k_trip)
        # damping: -B qd with qd the device's finite difference of the encoder
        y = np.array([m.position for m in js["slave"]])
        last = hw["slave"][-1]
        np.testing.assert_allclose(last.effort, -0.5 * (y[-1] - y[-2]) / sim.dt, rtol=1e-9, atol=1e-15)
        # and the trajectory is still the core plant's with exactly the torques that reached it
        torques = {"master": [sent["master"][k] for k in range(N)],
                   "slave": [np.zeros(2)] * N}
        for m in hw["slave"]:
            k = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) // sim.dt_ns
            torques["slave"][k] = np.array(m.effort)
        ys, _ = offline(load_scenario(scenario_file), SIDES, load_scenario(scenario_file).seed, N, torques)
        for s in SIDES:
            np.testing.assert_allclose([m.position for m in js[s]], ys[s], rtol=0, atol=1e-12)
    finally:
        ex.shutdown()
        for node in (sim, *devs.values(), h):
            node.destroy_node()
        ctx.try_shutdown()


def test_a_diverging_plant_stops_the_simulation_cleanly():
    """Huge torques drive the plant beyond the scenario's divergence bound: the node reports it,
    stops simulating and publishes nothing more, without raising."""
    from eaob_teleop.nodes.phantom_sim import PhantomSimNode, wall_lag

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    try:
        node = PhantomSimNode(context=ctx, parameter_overrides=[
            rclpy.parameter.Parameter("scenario", value="thesis_5_4_3"),
            rclpy.parameter.Parameter("role", value="both"),
            rclpy.parameter.Parameter("mode", value="lockstep")])
        node.k = 0
        ok = node._step_devices({s: np.full(node.n, 1e9) for s in node.sides}, 0.0)
        assert not ok and node.finished and node.counts["diverged"] == 1
        node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_realtime_rejects_a_torque_stamped_ahead_of_the_clock(scenario_file):
    import time as _time

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    sim = PhantomSimNode(context=ctx, namespace="/slave", parameter_overrides=[
        Parameter("scenario", value=str(scenario_file)), Parameter("role", value="slave"),
        Parameter("mode", value="realtime")])
    try:
        def torque(ns, effort):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
            m.effort = effort
            sim._on_torque("slave", m)

        n = sim.n
        torque(_time.time_ns() + 10**15, [0.5] * n)          # +1e6 s: never applied
        assert sim.counts["torque_future"] == 1 and np.all(sim.tau["slave"] == 0.0)
        torque(_time.time_ns(), [0.25] * n)                   # a current one is
        assert np.all(sim.tau["slave"] == 0.25) and sim.counts["torque_future"] == 1
        # rejected torques say why, with the index and the value
        for effort, why in (([0.1] * (n + 1), f"effort: expected {n} values, got {n + 1}"),
                            ([0.1, math.nan, *[0.0] * (n - 2)], "effort[1] = nan is not finite"),
                            ([0.0] * (n - 1) + [1e3], f"effort[{n - 1}] = 1000.0 beyond max_torque")):
            torque(_time.time_ns(), effort)
            assert sim.last_torque_rejection.startswith(why), sim.last_torque_rejection
        assert sim.counts["torque_rejected"] == 3 and np.all(sim.tau["slave"] == 0.25)
    finally:
        sim.destroy_node()
        ctx.try_shutdown()


def test_malformed_torque_payloads_are_counted_and_never_applied(scenario_file):
    """Bytes on hw/torque that are no JointState (the subscription is raw): counted per side
    (torque_malformed on /diagnostics, the reason in last_torque_malformed), nothing applied,
    no callback error; the lockstep run goes on with the genuine torques, equal to the plant."""
    N = 40
    h = Harness({"scenario": str(scenario_file), "role": "both", "mode": "lockstep", "seed": 11,
                 "max_steps": N, "lockstep_timeout_s": 5.0})
    try:
        h.spin_until(lambda: len(h.enc["slave"]) >= 5)
        garbage = [b"", b"\x00\x01\x00\x00", b"\x00\x00" + bytes(30), bytes(range(256))]
        for data in garbage:
            h.pub["slave"].publish(data)
        h.spin_until(lambda: h.sim.finished)
        assert h.sim._torque_in["slave"].malformed == len(garbage)
        assert h.sim._torque_in["master"].malformed == 0
        assert not getattr(h.sim, "callback_errors", {})
        assert h.sim.counts["torque_rejected"] == 0
        _check_against_offline(h, load_scenario(scenario_file), 11, N)
        h.diag.clear()
        h.spin_until(lambda: any(st.name == "/phantom_sim" for d in h.diag for st in d.status))
        st = next(st for d in h.diag for st in d.status if st.name == "/phantom_sim")
        values = {kv.key: kv.value for kv in st.values}
        assert values["torque_malformed"] == str(len(garbage))
        assert values["last_torque_malformed"].startswith("slave/hw/torque: ")
    finally:
        h.close()


def test_lockstep_step_0_waits_for_the_named_clock_readers(scenario_file):
    """``lockstep_wait_clock_readers``: no /clock (step 0) until a node of each name subscribes
    to /clock; then every step from 0 on reaches it (what eaob-bench lockstep's probe needs)."""
    N = 6
    h = Harness({"scenario": str(scenario_file), "role": "both", "mode": "lockstep", "max_steps": N,
                 "lockstep_start_delay_s": 0.0, "lockstep_wait_clock_readers": ["late_probe"]})
    probe = None
    try:
        h.settle(50)                                          # ~0.5 s: everything else is up
        assert h.clock == [] and h.sim.k < 0 and not h.sim.finished
        probe = rclpy.create_node("late_probe", context=h.ctx)
        got: list[int] = []
        probe.create_subscription(ClockMsg, "/clock",
                                  lambda m: got.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec), 10)
        h.ex.add_node(probe)
        h.spin_until(lambda: h.sim.finished and len(got) == N, timeout=20.0)
        assert got == h.clock == [k * 1_000_000 for k in range(N)]
    finally:
        if probe is not None:
            h.ex.remove_node(probe)
            probe.destroy_node()
        h.close()
