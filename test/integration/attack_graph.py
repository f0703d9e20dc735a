"""The whole node graph in lockstep with a stranger on the domain (for test_graph_attacks.py).

Every node of ``scripts/run_all.sh --lockstep`` (phantom_sim for both devices, the relay, device +
observer + controller per side, the recorder) in ONE process on a private rclpy Context and ONE
SingleThreadedExecutor, as test_graph_lockstep.py builds it, plus a foreign node ``stranger``
that publishes on the graph's own topics. :meth:`AttackGraph.run` calls each attack once, when
phantom_sim has published the sample it is keyed on, so every run is deterministic: an attack
the gates reject leaves the graph bit-identical to the offline runner.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eaob_teleop.bag import BagReader
from eaob_teleop.scenario import load_scenario
from eaob_teleop.nodes.controller import ControllerNode
from eaob_teleop.nodes.delay_relay import DelayRelayNode
from eaob_teleop.nodes.device import DeviceNode
from eaob_teleop.nodes.observer import ObserverNode
from eaob_teleop.nodes.phantom_sim import PhantomSimNode
from eaob_teleop.nodes.recorder import RecorderNode
from eaob_teleop.run.bilateral import run_bilateral
from eaob_teleop_msgs.msg import Estimate as EstimateMsg
from eaob_teleop_msgs.msg import TeleopPacket

SCENARIO = "thesis_5_4_3"
SIDES = ("master", "slave")
DT_NS = 1_000_000
LIMIT = 1.0                    # the devices' torque limit (N m), as config/nodes/device_*.yaml


def stamp(ns: int) -> Time:
    t = Time()
    t.sec, t.nanosec = divmod(int(ns), 1_000_000_000)
    return t


def ns_of(t) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


def offline(duration: float):
    """The offline runner on the same scenario and duration (what an unharmed graph equals)."""
    r = run_bilateral(load_scenario(SCENARIO, overrides=[f"duration_s={duration}"]), progress=False)
    assert r.stable, r.failure
    return r


class AttackGraph:
    """The lockstep graph plus a ``stranger`` node with publishers on the graph's topics.

    Args:
        bag_dir: the recorder's folder (a tmpfs for the disk-full test).
        duration: simulated seconds (the scenario is shortened to it).
        lockstep_timeout_s: phantom_sim's wait for a missing torque (wall s).
        chunk_interval_s: the recorder's chunk interval (s of sim time).
    """

    def __init__(self, bag_dir, duration: float = 0.4, lockstep_timeout_s: float = 10.0,
                 chunk_interval_s: float = 0.5, key_file: str | None = None) -> None:
        self.duration = duration
        #: devices and controllers sign and check with this session key file (None: unsigned)
        self.auth = {} if key_file is None else {"auth_key_file": str(key_file)}
        self.overrides = [f"duration_s={duration}"]
        self.N = int(round(duration / 1e-3)) + 1
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        c = self.ctx
        self.scen = dict(scenario=SCENARIO, scenario_overrides=self.overrides)
        self.recorder = RecorderNode(context=c, parameter_overrides=self.P(
            bag_dir=str(bag_dir), session="attack", chunk_interval_s=chunk_interval_s,
            use_sim_time=True))
        self.relay = DelayRelayNode(context=c, parameter_overrides=self.P(**self.scen, use_sim_time=True))
        self.device, self.observer, self.controller = {}, {}, {}
        for s in SIDES:
            self.device[s] = DeviceNode(context=c, namespace=f"/{s}", parameter_overrides=self.P(
                role=s, joint_names=["joint1", "joint3"], torque_limits=[LIMIT, LIMIT],
                damping=[0.005, 0.005], watchdog_timeout_s=0.05, use_sim_time=True, **self.auth))
            self.observer[s] = ObserverNode(context=c, namespace=f"/{s}", parameter_overrides=self.P(
                role=s, **self.scen, use_sim_time=True))
            self.controller[s] = self.make_controller(s)
        self.sim = PhantomSimNode(context=c, parameter_overrides=self.P(**{
            **self.scen, "role": "both", "mode": "lockstep", "lockstep_timeout_s": lockstep_timeout_s,
            "lockstep_start_delay_s": 0.5}))
        self.stranger = rclpy.create_node("stranger", context=c)
        self.pub = {}
        for s in SIDES:
            for topic, cls in (("torque_cmd", JointState), ("hw/encoder", JointState),
                               ("joint_states", JointState), ("hw/torque", JointState),
                               ("estimate", EstimateMsg), ("inbound", TeleopPacket),
                               ("outbound", TeleopPacket)):
                self.pub[f"/{s}/{topic}"] = self.stranger.create_publisher(cls, f"/{s}/{topic}", 10)
        self.pub["/clock"] = self.stranger.create_publisher(Clock, "/clock", 10)
        self.pub["/relay/tick"] = self.stranger.create_publisher(Clock, "/relay/tick", 10)
        self.hw = {s: [] for s in SIDES}          # every hw/torque the plants were sent
        for s in SIDES:
            self.stranger.create_subscription(JointState, f"/{s}/hw/torque", self.hw[s].append, 100)
        self.nodes = [self.recorder, self.relay, *self.device.values(), *self.observer.values(),
                      *self.controller.values(), self.sim, self.stranger]
        self.ex = SingleThreadedExecutor(context=c)
        for n in self.nodes:
            self.ex.add_node(n)
        self.done_attacks: set = set()

    @staticmethod
    def P(**kw) -> list[Parameter]:
        return [Parameter(k, value=v) for k, v in kw.items()]

    def make_controller(self, side: str) -> ControllerNode:
        return ControllerNode(context=self.ctx, namespace=f"/{side}", parameter_overrides=self.P(
            role=side, **self.scen, use_sim_time=True, lockstep_wait_relay=True, **self.auth))

    # --- running --------------------------------------------------------------------------
    def spin_until(self, cond, timeout: float, what: str) -> None:
        t_end = time.monotonic() + timeout
        while not cond():
            self.ex.spin_once(timeout_sec=0.01)
            assert time.monotonic() < t_end, f"timed out waiting for {what}"

    def run(self, attacks: dict | None = None, timeout: float = 180.0) -> None:
        """Spin until phantom_sim has simulated every step; ``attacks`` = {k: fn(graph)}: fn is
        called once, right after phantom_sim published sample k."""
        attacks = dict(attacks or {})
        expected = {f"/{s}/{t}" for s in SIDES for t in ("hw/encoder", "truth", "joint_states",
                    "estimate", "torque_cmd", "hw/torque", "outbound", "inbound")} | {"/clock"}
        self.spin_until(lambda: (self.recorder._discover() or True) and expected <= set(self.recorder._subs),
                        20.0, "the recorder to discover every topic")
        t_end = time.monotonic() + timeout
        while not self.sim.finished:
            for k in sorted(attacks):
                if k not in self.done_attacks and self.sim.k >= k:
                    self.done_attacks.add(k)
                    attacks[k](self)
            self.ex.spin_once(timeout_sec=0.01)
            assert time.monotonic() < t_end, "timed out: the lockstep run did not finish"
        # drain the last sample into the bag (and the relay's last deliveries)
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.01)

    def settle(self, seconds: float = 0.2) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.recorder.close()
        self.ex.shutdown()
        for n in self.nodes:
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001 - a node the test already destroyed
                pass
        self.ctx.try_shutdown()

    # --- the stranger's messages --------------------------------------------------------------
    def now_ns(self) -> int:
        """The graph's sim time: phantom_sim's last published sample."""
        return max(self.sim.k, 0) * DT_NS

    def joint_state(self, topic: str, ns: int, *, position=None, effort=None, frame_id: str = "") -> None:
        m = JointState()
        m.header.stamp = stamp(ns)
        m.header.frame_id = frame_id
        if position is not None:
            m.position = [float(x) for x in position]
        if effort is not None:
            m.effort = [float(x) for x in effort]
        self.pub[topic].publish(m)

    def estimate(self, side: str, ns: int, **fields) -> None:
        m = EstimateMsg()
        m.header.stamp = stamp(ns)
        m.role = side
        n = 2
        base = dict(position=[0.0] * n, velocity=[0.0] * n, acceleration=[0.0] * n,
                    external_torque=[0.0] * n, friction_torque=[0.0] * n, theta=[0.001] * 8,
                    viscous=[0.0] * n, coulomb=[0.0] * n, healthy=True)
        base.update(fields)
        for k, v in base.items():
            setattr(m, k, v if isinstance(v, bool) else [float(x) for x in v])
        self.pub[f"/{side}/estimate"].publish(m)

    def packet(self, topic: str, seq: int, send_ns: int, frame_id: str = "stranger", mac: str = "",
               **fields) -> None:
        m = TeleopPacket()
        m.header.stamp = stamp(send_ns)
        m.header.frame_id = frame_id
        m.mac = mac
        m.seq = int(seq)
        m.send_stamp = stamp(send_ns)
        base = dict(position=[0.0, 0.0], velocity=[0.0, 0.0], acceleration=[0.0, 0.0],
                    torque=[0.0, 0.0])
        base.update(fields)
        for k, v in base.items():
            setattr(m, k, [float(x) for x in v])
        self.pub[topic].publish(m)

    # --- what happened ------------------------------------------------------------------------
    def bag(self) -> dict:
        """Every recorded message by topic (decoded) and the bag's counts."""
        reader = BagReader(Path(self.recorder.path))
        msgs: dict[str, list] = {}
        for m in reader.decoded_messages():
            msgs.setdefault(m.topic, []).append(m.msg)
        counts = reader.counts() if callable(reader.counts) else reader.counts
        reader.close()
        return {"msgs": msgs, "counts": dict(counts)}

    def applied(self, side: str) -> dict[int, np.ndarray]:
        """stamp ns -> the hw/torque the side's plant received (the last one per stamp)."""
        return {ns_of(m.header.stamp): np.asarray(m.effort, dtype=float) for m in self.hw[side]}
