"""A stranger on the ROS domain attacks the running graph (lockstep, so every run is repeatable).

A foreign rclpy node publishes on the graph's own topics against the real nodes (attack_graph.py:
every node of run_all.sh --lockstep in one process). Each attack asserts: rejected and counted by
the node it targets, the devices' torque within their limits, no node died (no callback error,
every step simulated), and the bag complete (every message of the graph and of the stranger).

``gates`` (one graph, many attacks at distinct steps): every attack is rejected at a gate, so the
attacked graph must stay BIT-IDENTICAL to the offline runner: the strongest "it had no effect".
The e-stop run and the restart run change the trajectory by design and assert what must hold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from std_srvs.srv import Trigger

from rosgraph_msgs.msg import Clock

from attack_graph import DT_NS, LIMIT, SIDES, AttackGraph, ns_of, offline, stamp

BIG = 1e300
FUTURE = 1_000_000 * 1_000_000_000          # +1e6 s


def _t(k: int) -> int:
    return k * DT_NS


# every attack: (step k at which it is sent, what it does); the step is after both sides engaged
# (first packets arrive at ~0.19 s)
ATTACKS = {
    # device: torque_cmd
    200: lambda g: g.joint_state("/slave/torque_cmd", _t(200) + FUTURE, effort=[0.3, -0.3]),
    203: lambda g: g.joint_state("/slave/torque_cmd", _t(203) + 50 * DT_NS, effort=[0.3, -0.3]),
    206: lambda g: g.joint_state("/master/torque_cmd", _t(206), effort=[BIG, 0.0]),
    209: lambda g: g.joint_state("/master/torque_cmd", _t(209), effort=[0.1]),
    # device: hw/encoder
    212: lambda g: g.joint_state("/slave/hw/encoder", _t(212) + FUTURE, position=[0.0, 0.0]),
    215: lambda g: g.joint_state("/slave/hw/encoder", _t(215), position=[BIG, 0.0]),
    218: lambda g: g.joint_state("/master/hw/encoder", _t(218), position=[0.0, 0.0, 0.0]),
    # observer: joint_states
    221: lambda g: g.joint_state("/slave/joint_states", _t(221) + FUTURE, position=[0.0, 0.0],
                                 effort=[0.0, 0.0]),
    224: lambda g: g.joint_state("/slave/joint_states", _t(224), position=[BIG, 0.0], effort=[0.0, 0.0]),
    227: lambda g: g.joint_state("/master/joint_states", _t(227), position=[0.0, 0.0], effort=[0.0]),
    # controller: estimate
    230: lambda g: g.estimate("slave", _t(230) + FUTURE),
    233: lambda g: g.estimate("slave", _t(233), position=[BIG, 0.0]),
    236: lambda g: g.estimate("master", _t(236), friction_torque=[0.0]),       # wrong length
    239: lambda g: g.estimate("master", _t(239), friction_torque=[BIG, 0.0]),
    # controller: inbound packets (straight to the controller, past the relay)
    242: lambda g: g.packet("/slave/inbound", 242, _t(242) + FUTURE),
    245: lambda g: g.packet("/slave/inbound", 2**64 - 1, _t(245)),
    248: lambda g: g.packet("/master/inbound", 248, _t(248), position=[BIG, 0.0]),
    251: lambda g: g.packet("/master/inbound", 251, _t(251), torque=[0.0]),
    # relay input: a future send stamp would hold its FIFO channel for good; a wild seq
    254: lambda g: g.packet("/master/outbound", 254, _t(254) + FUTURE),
    257: lambda g: g.packet("/slave/outbound", 2**64 - 1, _t(257)),
    # phantom_sim (the plant): hw/torque
    260: lambda g: g.joint_state("/slave/hw/torque", _t(260), effort=[BIG, 0.0]),
    263: lambda g: g.joint_state("/master/hw/torque", _t(263), effort=[0.1]),
    # relay input: absurd and wrong-length arrays (dropped before they take a channel's draw)
    266: lambda g: g.packet("/master/outbound", 266, _t(266), velocity=[BIG, 0.0]),
    269: lambda g: g.packet("/slave/outbound", 269, _t(269), acceleration=[0.0]),
    # controller: absurd inertial parameters and friction coefficients in an estimate
    272: lambda g: g.estimate("slave", _t(272), theta=[BIG] * 8),
    275: lambda g: g.estimate("master", _t(275), coulomb=[BIG, 0.0]),
    # controllers: a relay tick far ahead (it would open their lockstep gate for every later step)
    278: lambda g: g.pub["/relay/tick"].publish(Clock(clock=stamp(_t(278) + FUTURE))),
}
DURATION = 0.35


@pytest.fixture(scope="module")
def gates(tmp_path_factory):
    ref = offline(DURATION)
    g = AttackGraph(tmp_path_factory.mktemp("bags"), duration=DURATION)
    try:
        g.run(ATTACKS)
        state = dict(
            device={s: g.device[s].safety.counts.as_dict() for s in SIDES},
            device_errors={s: dict(getattr(g.device[s], "callback_errors", {})) for s in SIDES},
            observer={s: g.observer[s].gate.rejected.as_dict() for s in SIDES},
            observer_resets={s: dict(g.observer[s].resets) for s in SIDES},
            controller={s: {**g.controller[s].counts, **g.controller[s].pkt_gate.counts(),
                            **{"est_" + k: v for k, v in g.controller[s].est_gate.rejected.as_dict().items()}}
                        for s in SIDES},
            relay=dict(g.relay.rejected), relay_stats={d: ch.stats.as_dict() for d, ch in g.relay.channels.items()},
            sim=dict(g.sim.counts), applied={s: g.applied(s) for s in SIDES},
            errors={n.get_name() + n.get_namespace(): dict(getattr(n, "callback_errors", {})) for n in g.nodes},
            recorder=dict(g.recorder.counts), attacks=set(g.done_attacks),
            last_counter={s: g.controller[s].pkt_gate.counter for s in SIDES})
    finally:
        g.close()
    state["bag"] = g.bag()
    state["ref"], state["N"] = ref, g.N
    return state


def test_every_attack_was_sent_and_no_node_died(gates):
    assert gates["attacks"] == set(ATTACKS)
    assert gates["sim"]["steps"] == gates["N"] and gates["sim"]["diverged"] == 0
    assert all(not e for e in gates["errors"].values()), gates["errors"]     # no callback raised


def test_the_attacked_graph_equals_the_offline_runner(gates):
    """Every attack was rejected at a gate: the plants got exactly the runner's torques."""
    ref, N = gates["ref"], gates["N"]
    for s in SIDES:
        tau = ref.loops[s].arrays["tau"]
        applied = gates["applied"][s]
        assert sorted(applied) == [_t(k) for k in range(N)]
        got = np.array([applied[_t(k)] for k in range(N)])
        np.testing.assert_array_equal(got, tau[:N])
        assert np.max(np.abs(got)) <= LIMIT


def test_future_commands_are_rejected_and_genuine_commands_applied(gates):
    d = gates["device"]["slave"]
    assert d["commands_rejected_future"] == 2          # +1e6 s and +50 ms
    assert d["commands_accepted"] == gates["N"]        # every genuine command, none after was lost
    assert d["watchdog_trips"] == 0 and d["safe_outputs"] == 0


def test_absurd_and_wrong_length_commands_are_rejected(gates):
    d = gates["device"]["master"]
    assert d["commands_rejected_bound"] == 1 and d["commands_rejected_size"] == 1
    assert d["commands_accepted"] == gates["N"]


def test_future_absurd_and_wrong_length_encoder_samples_are_rejected(gates):
    s, m = gates["device"]["slave"], gates["device"]["master"]
    assert s["encoder_rejected_future"] == 1 and s["encoder_rejected_bound"] == 1
    assert s["encoder_rejected"] == 2 and m["encoder_rejected"] == 1
    # every genuine sample went on to the observer (+ the stranger's own two joint_states)
    assert gates["bag"]["counts"]["/slave/joint_states"] == gates["N"] + 2


def test_bad_joint_states_never_reach_the_observer(gates):
    o = gates["observer"]
    assert o["slave"]["rejected_future"] == 1 and o["slave"]["rejected_bound"] == 1
    assert o["master"]["rejected_size"] == 1
    assert gates["observer_resets"] == {"master": {}, "slave": {}}


def test_bad_estimates_never_reach_a_law(gates):
    c = gates["controller"]
    assert c["slave"]["est_rejected_future"] == 1 and c["slave"]["est_rejected_bound"] == 2
    assert c["master"]["est_rejected_size"] == 1 and c["master"]["est_rejected_bound"] == 2
    for s in SIDES:
        assert c[s]["estimates"] == c[s]["torques"] == gates["N"]


def test_bad_packets_are_rejected_and_the_real_sender_is_not_locked_out(gates):
    c = gates["controller"]
    assert c["slave"]["packets_rejected_future"] == 1
    assert c["slave"]["packets_rejected_seq"] >= 1          # seq 2**64-1 straight to the controller
    assert c["master"]["packets_rejected_bound"] == 1 and c["master"]["packets_rejected_size"] == 1
    for s in SIDES:          # not locked out: the newest genuine packet delivered was accepted
        genuine = [int(p.seq) for p in gates["bag"]["msgs"][f"/{s}/inbound"]
                   if p.header.frame_id != "stranger"]
        assert c[s]["packet_sessions"] == 0 and gates["last_counter"][s] == max(genuine)
        assert c[s]["packets_rejected_out_of_order"] == 0


def test_a_future_relay_tick_is_refused_by_both_controllers(gates):
    """Each controller answered every step on the relay's own tick (none timed out; in one
    process the tick is usually in before the estimate), the stranger's one refused."""
    for s in SIDES:
        c = gates["controller"][s]
        assert c["relay_ticks_rejected"] == 1 and c["relay_tick_timeouts"] == 0, (s, c)
        assert c["relay_tick_waits"] <= gates["N"] == c["torques"]


def test_the_relay_drops_future_stamps_and_wild_seqs(gates):
    r = gates["relay"]
    assert r["master_to_slave"]["future"] == 1 and r["slave_to_master"]["seq"] == 1
    assert r["master_to_slave"]["fields"] == 1 and r["slave_to_master"]["fields"] == 1
    fwd = gates["relay_stats"]["master_to_slave"]
    assert fwd["sent"] == gates["N"]                     # the channel saw only the genuine packets


def test_the_plant_rejects_an_absurd_torque(gates):
    sim = gates["sim"]
    assert sim["torque_rejected"] + sim["torque_duplicate"] == 2
    assert sim["lockstep_timeouts_master"] == sim["lockstep_timeouts_slave"] == 0


def test_the_bag_is_complete(gates):
    counts, N = gates["bag"]["counts"], gates["N"]
    assert counts == gates["recorder"]
    for s in SIDES:
        for t in ("truth", "estimate", "hw/torque", "outbound"):
            assert counts[f"/{s}/{t}"] >= N
    # the stranger's messages are in the bag too: genuine + the attacks on each topic
    assert counts["/slave/torque_cmd"] == N + 2 and counts["/master/torque_cmd"] == N + 2
    assert counts["/slave/hw/encoder"] == N + 2 and counts["/master/hw/encoder"] == N + 1
    assert counts["/slave/estimate"] == N + 3 and counts["/master/estimate"] == N + 3


# --- the e-stop after a future stamp ---------------------------------------------------------


def test_estop_after_a_future_stamp_emits_zero_torque_for_every_sample(tmp_path):
    K_FUT, K_STOP, duration = 150, 160, 0.25
    g = AttackGraph(tmp_path, duration=duration)
    answers = []

    def estop(graph):
        cli = graph.stranger.create_client(Trigger, "/slave/device/estop")
        assert cli.wait_for_service(timeout_sec=5.0)
        fut = cli.call_async(Trigger.Request())
        graph.spin_until(fut.done, 5.0, "the e-stop answer")
        answers.append((fut.result(), graph.sim.k))

    attacks = {K_FUT: lambda gr: (gr.joint_state("/slave/torque_cmd", _t(K_FUT) + FUTURE, effort=[0.3, -0.3]),
                                  gr.joint_state("/slave/hw/encoder", _t(K_FUT) + FUTURE, position=[0.0, 0.0])),
               K_STOP: estop}
    try:
        g.run(attacks)
        applied = g.applied("slave")
        counts = g.device["slave"].safety.counts.as_dict()
        errors = [dict(getattr(n, "callback_errors", {})) for n in g.nodes]
        steps = g.sim.counts["steps"]
    finally:
        g.close()
    (resp, k_stop), = answers
    assert resp.success and "zero torque sent" in resp.message
    assert counts["commands_rejected_future"] == 1 and counts["encoder_rejected_future"] == 1
    assert counts["estops"] == 1 and counts["commands_blocked_estop"] > 0
    # from the e-stop on, every sample's torque is exactly zero (the device answers itself)
    later = [applied[_t(k)] for k in range(k_stop + 1, steps)]
    assert len(later) == steps - k_stop - 1 and all(np.all(t == 0.0) for t in later)
    assert max(float(np.max(np.abs(t))) for t in applied.values()) <= LIMIT
    assert steps == g.N and all(not e for e in errors)


# --- a restarted controller --------------------------------------------------------------------


def test_a_restarted_controller_is_accepted_at_once_and_the_torque_does_not_step(tmp_path):
    K_KILL, K_START, duration = 200, 260, 0.6
    g = AttackGraph(tmp_path, duration=duration, lockstep_timeout_s=0.05)
    seen = {}

    def kill(graph):
        old = graph.controller["slave"]
        graph.ex.remove_node(old)
        old.destroy_node()
        graph.nodes.remove(old)

    def start(graph):
        new = graph.make_controller("slave")
        graph.controller["slave"] = new
        graph.nodes.append(new)
        graph.ex.add_node(new)
        seen["node"] = new

    try:
        g.run({K_KILL: kill, K_START: start})
        seen["epoch"] = seen["node"]._epoch
        m = g.controller["master"].pkt_gate
        counts = dict(sim=dict(g.sim.counts), sessions=m.sessions, epoch=m.epoch,
                      accepted=m.accepted, master=dict(g.controller["master"].counts),
                      slave_dev=g.device["slave"].safety.counts.as_dict())
        applied = {s: g.applied(s) for s in SIDES}
    finally:
        g.close()
    inbound = g.bag()["msgs"]["/master/inbound"]
    # the master recognized the new session and took its packets: the first one the relay
    # delivered after the restart was accepted (no lock-out by the old session's seq)
    assert counts["sessions"] == 1 and counts["epoch"] == seen["epoch"] != 0
    new = [ns_of(p.header.stamp) for p in inbound if (int(p.seq) >> 32) == seen["epoch"]]
    assert new, "no packet of the new session was delivered"
    first_delivery_k = min(new) // DT_NS
    assert first_delivery_k - K_START <= 201          # within the channel's 0.2 s + one step
    # the watchdog covered the gap, then the hand-back: no torque step above 10 % of the limit
    assert counts["slave_dev"]["watchdog_trips"] == 1 and counts["slave_dev"]["slewed"] > 0
    for s in SIDES:
        tau = np.array([applied[s][k] for k in sorted(applied[s])])
        steps = np.max(np.abs(np.diff(tau, axis=0)), axis=1)
        assert np.max(np.abs(tau)) <= LIMIT
        assert float(np.max(steps[K_KILL:])) <= 0.1 * LIMIT, (s, float(np.max(steps[K_KILL:])))
    assert counts["sim"]["steps"] == g.N


def test_torque_limits_beyond_the_hardware_are_refused_on_the_running_graph(tmp_path):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    g = AttackGraph(tmp_path, duration=0.05)
    results = []

    def attack(graph):
        cli = graph.stranger.create_client(SetParameters, "/slave/device/set_parameters")
        assert cli.wait_for_service(timeout_sec=5.0)
        for p in (Parameter("torque_limits", value=[1e9, 1e9]),
                  Parameter("torque_limits", value=[math.inf, math.inf]),
                  Parameter("damping", value=[1e9, 1e9]),
                  Parameter("watchdog_timeout_s", value=60.0),
                  Parameter("use_sim_time", value=False)):
            req = SetParameters.Request(parameters=[p.to_parameter_msg()])
            fut = cli.call_async(req)
            graph.spin_until(fut.done, 5.0, "the parameter answer")
            results.append((p.name, fut.result().results[0]))

    try:
        g.run({10: attack})
        limits = g.device["slave"].safety.limiter.limits.tolist()
        B = g.device["slave"].safety.B.tolist()
        wd = g.device["slave"].safety.watchdog.timeout_s
        sim_time = g.device["slave"].get_parameter("use_sim_time").value
        applied = g.applied("slave")
    finally:
        g.close()
    assert [r.successful for _, r in results] == [False] * 5
    assert "hardware maximum" in results[0][1].reason and "use_sim_time" in results[4][1].reason
    assert limits == [LIMIT, LIMIT] and B == [0.005, 0.005] and wd == 0.05 and sim_time is True
    assert max(float(np.max(np.abs(t))) for t in applied.values()) <= LIMIT


# --- a full disk under the recorder ------------------------------------------------------------


def test_a_full_disk_stops_the_recorder_and_the_control_nodes_run_on(tmpfs):
    """The recorder fills a 384 KiB disk part-way through the run; it stops cleanly and counts
    what it could not write, and the control loop, in the same process, is not touched: the
    plants get exactly the runner's torques to the last step."""
    from eaob_teleop.bag import BagReader

    duration = 0.4
    ref = offline(duration)
    g = AttackGraph(tmpfs("384k"), duration=duration, chunk_interval_s=0.02)
    try:
        g.run()
        rec = dict(stopped=g.recorder.stopped, failures=g.recorder.write_failures,
                   dropped=g.recorder.dropped_total, written=sum(g.recorder.counts.values()),
                   reason=g.recorder.stop_reason)
        applied = {s: g.applied(s) for s in SIDES}
        errors = [dict(getattr(n, "callback_errors", {})) for n in g.nodes]
        steps = g.sim.counts["steps"]
    finally:
        g.close()
    assert rec["stopped"] and rec["failures"] == 1 and rec["dropped"] > 0
    assert "No space left" in rec["reason"]
    assert steps == g.N and all(not e for e in errors)
    for s in SIDES:
        got = np.array([applied[s][_t(k)] for k in range(g.N)])
        np.testing.assert_array_equal(got, ref.loops[s].arrays["tau"][:g.N])
    reader = BagReader(g.recorder.path, allow_incomplete=True)      # readable: what was written
    counts = reader.counts() if callable(reader.counts) else reader.counts
    assert sum(counts.values()) == rec["written"] > 0
    reader.close()
