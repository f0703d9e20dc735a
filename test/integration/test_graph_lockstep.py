"""The keystone: the whole node graph in lockstep equals the offline bilateral runner, and its bag
holds every topic with exactly the messages the publishers sent.

Launch-free and deterministic: every node of the graph (phantom_sim with both devices, the relay,
device + observer + controller per side, the recorder) in ONE process, on a private rclpy Context
and ONE SingleThreadedExecutor, configured as scripts/run_all.sh --lockstep configures them (the
scenario for phantom_sim, relay, controllers and observers; ``use_sim_time`` for everything but
phantom_sim). The scenario is thesis_5_4_3 (Phantom joints 1+3 pair, IEAOB-1 both sides, uniform
delays [0.04, 0.2] s: every delay >= dt, where the relay's lockstep delivery equals the runner's
``Channel.latest(t_k)``), shortened to DURATION s.

Proves:
(a) /master/estimate and /slave/estimate in the bag equal, sample by sample and field by field,
    the runner's estimates (the runner's estimators are wrapped to keep every Estimate they
    return); hw/torque equals the runner's applied torque; the truth topics equal its plant
    states; the inbound packet each controller used at step k is the runner's ``remote_seq[k]``.
(b) per-topic counts: N samples -> N messages on /clock and on each side's hw/encoder, truth,
    joint_states, estimate, torque_cmd, hw/torque, outbound, with stamps t_0 .. t_{N-1} (and
    outbound seq 0 .. N-1) each exactly once; inbound = the packets the channel delivered (the
    relay's and the runner's channel statistics), their seqs increasing without duplicates;
    the recorder's own counters equal the bag's.
(c) no lockstep timeout, no late / early / duplicate torque, no late delivery, nothing rejected.

Measured: every compared field differs by exactly 0 (bit-identical), 501 steps in ~7 s wall.
What it took: the relay releases FIFO-held packets in bursts (several at one tick); an executor
takes one message per subscription per wait, so a controller answered estimate k between two
packets of a burst (an older packet than the runner's ``latest(t_k)``; ~12 % of deliveries
"late" before the fix). The controller now takes every queued inbound packet before it answers
an estimate (nodes/controller.py ``_drain_inbound``).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from eaob_teleop.bag import BagReader
from eaob_teleop.bag.schema import ESTIMATE_FIELDS
from eaob_teleop.scenario import load_scenario
from lockstep_reference import offline_with_estimates

SCENARIO = "thesis_5_4_3"
DURATION = 0.5
OVERRIDES = [f"duration_s={DURATION}"]
SIDES = ("master", "slave")
TOL = 1e-9
#: the Estimate message fields and the core Estimate attributes they carry (the one mapping)
FIELDS = ESTIMATE_FIELDS
#: topics with one message per sample and side
PER_STEP = ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "hw/torque", "outbound")


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _offline(monkeypatch=None):
    """run_bilateral on the same scenario, seed and duration (this module's SCENARIO and
    OVERRIDES, read at the call); every Estimate each side returned. ``monkeypatch``: unused
    (the wrapping is undone by lockstep_reference itself; kept for callers that pass one)."""
    return offline_with_estimates(load_scenario(SCENARIO, overrides=OVERRIDES))


class Graph:
    """Every node of scripts/run_all.sh --lockstep in one process and one executor."""

    def __init__(self, bag_dir, controller_params: dict | None = None, **sim_params) -> None:
        from eaob_teleop.nodes.controller import ControllerNode
        from eaob_teleop.nodes.delay_relay import DelayRelayNode
        from eaob_teleop.nodes.device import DeviceNode
        from eaob_teleop.nodes.observer import ObserverNode
        from eaob_teleop.nodes.phantom_sim import PhantomSimNode
        from eaob_teleop.nodes.recorder import RecorderNode

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        P = lambda **kw: [Parameter(k, value=v) for k, v in kw.items()]  # noqa: E731
        sim_time = dict(use_sim_time=True)
        scen = dict(scenario=SCENARIO, scenario_overrides=OVERRIDES)
        c = self.ctx
        self.recorder = RecorderNode(context=c, parameter_overrides=P(
            bag_dir=str(bag_dir), session="graph", **sim_time))
        self.relay = DelayRelayNode(context=c, parameter_overrides=P(**scen, **sim_time))
        self.device, self.observer, self.controller = {}, {}, {}
        for s in SIDES:
            ns = f"/{s}"
            self.device[s] = DeviceNode(context=c, namespace=ns, parameter_overrides=P(
                role=s, joint_names=["joint1", "joint3"], torque_limits=[1.0, 1.0],
                damping=[0.005, 0.005], watchdog_timeout_s=0.05, **sim_time))
            self.observer[s] = ObserverNode(context=c, namespace=ns, parameter_overrides=P(
                role=s, **scen, **sim_time))
            self.controller[s] = ControllerNode(context=c, namespace=ns, parameter_overrides=P(
                role=s, **scen, **sim_time, **(controller_params or {})))
        self.sim = PhantomSimNode(context=c, parameter_overrides=P(**{
            **scen, "role": "both", "mode": "lockstep", "lockstep_timeout_s": 10.0,
            "lockstep_start_delay_s": 1.0, **sim_params}))
        self.nodes = [self.recorder, self.relay, *self.device.values(), *self.observer.values(),
                      *self.controller.values(), self.sim]
        self.ex = SingleThreadedExecutor(context=c)
        for n in self.nodes:
            self.ex.add_node(n)

    def spin_until(self, cond, timeout: float, what: str) -> None:
        t_end = time.monotonic() + timeout
        while not cond():
            self.ex.spin_once(timeout_sec=0.01)
            assert time.monotonic() < t_end, f"timed out waiting for {what}"

    def close(self) -> None:
        self.recorder.close()
        self.ex.shutdown()
        for n in self.nodes:
            n.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture(scope="module", params=["free", "sim_waits", "controllers_wait"])
def run(request, tmp_path_factory):
    """The graph run once as run_all.sh --lockstep runs it (``controllers_wait``: each controller
    answers estimate k only after the relay's /relay/tick k), once with the simulator holding
    sample k for that tick instead (``sim_waits``, phantom_sim's lockstep_wait_relay) and once
    without either handshake (``free``)."""
    offline, kept = _offline()
    assert offline.stable, offline.failure
    N = len(offline.t)
    wait_relay = request.param != "free"
    g = Graph(tmp_path_factory.mktemp("bags"), lockstep_wait_relay=request.param == "sim_waits",
              controller_params=dict(lockstep_wait_relay=request.param == "controllers_wait"))
    try:
        expected = {f"/{s}/{t}" for s in SIDES for t in PER_STEP + ("inbound",)} | {
            "/clock", "/diagnostics", "/relay/stats"}  # /relay/tick comes with the relay's first tick
        # the recorder discovers the graph (its own discovery timer runs on sim time, which
        # stands still until phantom_sim starts): subscribed to every topic before step 0
        g.spin_until(lambda: (g.recorder._discover() or True) and expected <= set(g.recorder._subs),
                     10.0, "the recorder to discover every topic")
        assert g.sim.k < 0, "phantom_sim started before the recorder subscribed"
        t0 = time.monotonic()
        g.spin_until(lambda: g.sim.finished, 120.0, "the lockstep run to finish")
        wall = time.monotonic() - t0
        # drain: the last sample's messages (and a /relay/stats, /diagnostics) into the bag
        g.spin_until(lambda: all(g.recorder.counts.get(f"/{s}/hw/torque", 0) >= N for s in SIDES),
                     10.0, "the last hw/torque in the bag")
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            g.ex.spin_once(timeout_sec=0.01)
        state = {
            "sim": dict(g.sim.counts), "published": dict(g.sim.published),
            "controller": {s: dict(g.controller[s].counts) for s in SIDES},
            "pkt_rejected": {s: (g.controller[s].pkt_gate.rejected.total, g.controller[s].pkt_gate.rejected_seq,
                                 g.controller[s].est_gate.rejected.total) for s in SIDES},
            "observer_rejected": {s: g.observer[s].gate.rejected.total for s in SIDES},
            "device": {s: g.device[s].safety.counts.as_dict() for s in SIDES},
            "tripped": {s: g.device[s].safety.watchdog.is_tripped for s in SIDES},
            "relay": {d: ch.stats.as_dict() for d, ch in g.relay.channels.items()},
            "recorder": g.recorder.counts, "wall": wall,
        }
    finally:
        g.close()
    bag = BagReader(g.recorder.path)
    msgs: dict[str, list] = {}
    for m in bag.decoded_messages():
        msgs.setdefault(m.topic, []).append(m.msg)
    counts = bag.counts() if callable(bag.counts) else bag.counts
    bag.close()
    return dict(offline=offline, kept=kept, N=N, msgs=msgs, counts=counts, wait_relay=wait_relay,
                gate=request.param,
                **state)


def test_estimates_and_torques_equal_the_offline_runner(run, record_property):
    N, msgs, off = run["N"], run["msgs"], run["offline"]
    worst = {}
    for s in SIDES:
        est = msgs[f"/{s}/estimate"]
        assert len(est) == N == len(run["kept"][s])
        for k, (m, ref) in enumerate(zip(est, run["kept"][s])):
            assert _ns(m.header.stamp) == k * 1_000_000 and m.role == s
            for field, attr in FIELDS.items():
                got = np.array(getattr(m, field), dtype=float).ravel()
                assert got.shape == ref[attr].shape, (s, k, field)
                d = float(np.max(np.abs(got - ref[attr]))) if got.size else 0.0
                worst[f"{s}.{field}"] = max(worst.get(f"{s}.{field}", 0.0), d)
        tau = np.array([m.effort for m in msgs[f"/{s}/hw/torque"]])
        assert [_ns(m.header.stamp) for m in msgs[f"/{s}/hw/torque"]] == [k * 1_000_000 for k in range(N)]
        worst[f"{s}.hw_torque"] = float(np.max(np.abs(tau - off.loops[s].arrays["tau"])))
        cmd = np.array([m.effort for m in msgs[f"/{s}/torque_cmd"]])
        worst[f"{s}.torque_cmd"] = float(np.max(np.abs(cmd - off.loops[s].arrays["tau"])))
        truth = msgs[f"/{s}/truth"]
        worst[f"{s}.truth_q"] = float(np.max(np.abs(np.array([m.position for m in truth])
                                                    - off.loops[s].arrays["q"])))
        worst[f"{s}.truth_qd"] = float(np.max(np.abs(np.array([m.velocity for m in truth])
                                                     - off.loops[s].arrays["qd"])))
        enc = np.array([m.position for m in msgs[f"/{s}/hw/encoder"]])
        worst[f"{s}.encoder"] = float(np.max(np.abs(enc - off.loops[s].arrays["y"])))
    record_property("max_abs_difference", worst)
    print("max |graph - offline| per field:", {k: f"{v:.3g}" for k, v in worst.items()})
    bad = {k: v for k, v in worst.items() if not v <= TOL}
    assert not bad, f"graph differs from the offline runner: {bad}"


def test_each_controller_used_the_runners_packet(run):
    """The newest inbound delivered (header.stamp = delivery time) by t_k is the packet the runner
    read at step k (``remote_seq``), for every k."""
    N, msgs, off = run["N"], run["msgs"], run["offline"]
    for s in SIDES:
        inbound = msgs[f"/{s}/inbound"]
        seen = np.full(N, -1)
        i, last = 0, -1
        for k in range(N):
            while i < len(inbound) and _ns(inbound[i].header.stamp) <= k * 1_000_000:
                last = inbound[i].seq
                i += 1
            seen[k] = last
        np.testing.assert_array_equal(seen, off.loops[s].arrays["remote_seq"], err_msg=s)
        assert (seen >= 0).any(), "no packet delivered: the delays are longer than the run"


def test_bag_holds_every_topic_with_the_publishers_counts(run):
    N, msgs, counts = run["N"], run["msgs"], run["counts"]
    stamps = [k * 1_000_000 for k in range(N)]
    assert [_ns(m.clock) for m in msgs["/clock"]] == stamps
    assert run["sim"]["steps"] == N and run["published"] == {"master": N, "slave": N}
    for s in SIDES:
        for t in PER_STEP:
            topic = f"/{s}/{t}"
            assert counts[topic] == N, (topic, counts[topic])
            key = (lambda m: _ns(m.send_stamp)) if t == "outbound" else (lambda m: _ns(m.header.stamp))
            assert [key(m) for m in msgs[topic]] == stamps, topic
        assert [m.seq for m in msgs[f"/{s}/outbound"]] == list(range(N))
        c = run["controller"][s]
        assert c["estimates"] == c["torques"] == c["packets_sent"] == N
        dev = run["device"][s]
        assert dev["commands_accepted"] == N and dev["watchdog_trips"] == dev["clipped"] == 0
        assert sum(v for k, v in dev.items() if "rejected" in k or "blocked" in k) == 0
    # inbound = what the channel delivered: relay and runner statistics, and the seqs themselves
    for direction, (src, dst) in {"master_to_slave": ("master", "slave"),
                                  "slave_to_master": ("slave", "master")}.items():
        st = run["relay"][direction]
        off = run["offline"].channel_log["forward" if direction == "master_to_slave" else "backward"]
        seqs = [m.seq for m in msgs[f"/{dst}/inbound"]]
        assert counts[f"/{dst}/inbound"] == st["delivered"] == off["delivered"] == len(seqs) > 0
        assert st["sent"] == off["sent"] == N
        assert seqs == sorted(set(seqs)) and set(seqs) <= set(range(N))   # FIFO, no duplicate
        assert st["dropped"] == 0 and st["sent"] == st["delivered_unique"] + st["in_flight"]
    # the lockstep relay answers every /clock tick once, after its deliveries (phantom_sim waits
    # for it with the handshake)
    assert [_ns(m.clock) for m in msgs["/relay/tick"]] == stamps
    # the graph's other topics are there too; the recorder's counters are the bag's
    assert counts["/diagnostics"] > 0 and counts["/relay/stats"] > 0
    assert {t: c for t, c in run["recorder"].items()} == dict(counts)


def test_no_lockstep_timeouts_and_nothing_rejected(run):
    sim = run["sim"]
    assert sim["lockstep_timeouts_master"] == sim["lockstep_timeouts_slave"] == 0
    assert sim["relay_tick_timeouts"] == 0
    for k in ("torque_late", "torque_early", "torque_duplicate", "torque_rejected"):
        assert sim[k] == 0, (k, sim[k])
    for s in SIDES:
        c = run["controller"][s]
        assert c["late_deliveries"] == 0
        # with the controllers' handshake every tick came in time, none was refused
        assert c["relay_tick_timeouts"] == c["relay_ticks_rejected"] == 0
        if run["gate"] != "controllers_wait":
            assert c["relay_tick_waits"] == 0
        assert run["pkt_rejected"][s] == (0, 0, 0)
        assert run["observer_rejected"][s] == 0
        assert not run["tripped"][s]
    print(f"lockstep graph: {run['N']} steps in {run['wall']:.2f} s wall")
