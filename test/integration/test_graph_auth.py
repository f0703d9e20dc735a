"""Authenticated teleop packets and torque commands (network/auth.py) on the whole lockstep graph
with a stranger on the domain sending PLAUSIBLE messages: current stamps, the right sizes,
values within every physical bound, which no gate can tell from the real ones.

- a foreign torque publisher: [0.9, -0.9] N m on /slave/torque_cmd at every step for 100 steps;
- a command signed with a wrong key on /master/torque_cmd;
- an unsigned packet and a wrongly signed one on /slave/inbound, each with a newer seq;
- a replay: a genuine signed packet the relay delivered to /slave/inbound, captured, sent again.

With a session key on every device and controller, each is rejected and counted where it lands
and the graph equals the offline runner bit for bit (the plants got exactly the runner's
torques). Without a key (the same attacks) the forged commands reach the plant: the check is
not one that cannot fail.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from attack_graph import DT_NS, SIDES, AttackGraph, offline
from eaob_teleop.network.auth import command_tag, packet_mac
from eaob_teleop_msgs.msg import TeleopPacket

DURATION = 0.35
FOREIGN = (200, 300)                  # the foreign torque publisher's steps
WRONG_KEY = b"not-the-session-key-0123456789"


def _t(k: int) -> int:
    return k * DT_NS


def _attacks(captured: list, delivered: list, foreign=FOREIGN) -> dict:
    def newer(g) -> int:
        return captured[-1].seq + 1000           # newer than anything the master sent so far

    attacks = {k: (lambda g, k=k: g.joint_state("/slave/torque_cmd", _t(k), effort=[0.9, -0.9]))
               for k in range(*foreign)}
    attacks[150] = lambda g: g.joint_state(
        "/master/torque_cmd", _t(150), effort=[0.2, 0.2],
        frame_id=command_tag(WRONG_KEY, "master", _t(150), ["joint1", "joint3"], [0.2, 0.2]))
    attacks[310] = lambda g: g.packet("/slave/inbound", newer(g), _t(310), frame_id="master",
                                      position=[0.3, 0.3])
    attacks[320] = lambda g: g.packet(
        "/slave/inbound", newer(g), _t(320), frame_id="master", position=[0.3, 0.3],
        mac=packet_mac(WRONG_KEY, "master", newer(g), _t(320), [0.3, 0.3], [0.0] * 2, [0.0] * 2, [0.0] * 2))

    def replay(g):
        old = delivered[len(delivered) // 2]     # genuine, signed, delivered long ago
        g.pub["/slave/inbound"].publish(old)
    attacks[330] = replay
    return attacks


def _run(tmp_path, key_file):
    # without a key the forgeries wreck the session (that is the point): 5 steps of them, the run
    # ends 5 steps later, and phantom_sim waits 1 s, not 10, for a torque a wrecked chain misses
    g = AttackGraph(tmp_path / ("bags_key" if key_file else "bags_nokey"),
                    duration=DURATION if key_file else _t(FOREIGN[0] + 10) / 1e9,
                    key_file=key_file, lockstep_timeout_s=10.0 if key_file else 1.0)
    captured: list = []                          # what the master sent (the stranger listens)
    delivered: list = []                         # what the relay delivered to the slave
    g.stranger.create_subscription(TeleopPacket, "/master/outbound", captured.append, 1000)
    g.stranger.create_subscription(TeleopPacket, "/slave/inbound", delivered.append, 1000)
    try:
        g.run(_attacks(captured, delivered, FOREIGN if key_file else (FOREIGN[0], FOREIGN[0] + 5)))
        return dict(
            applied={s: g.applied(s) for s in SIDES},
            device={s: (g.device[s].commands_unauthenticated, g.device[s].last_unauthenticated) for s in SIDES},
            controller={s: {**g.controller[s].counts, **g.controller[s].pkt_gate.counts()} for s in SIDES},
            signed=[bool(p.mac) for p in captured], N=g.N,
            errors={n.get_name(): dict(getattr(n, "callback_errors", {})) for n in g.nodes})
    finally:
        g.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("auth")
    key = tmp / "session.key"
    key.write_bytes(os.urandom(32).hex().encode())
    key.chmod(0o600)
    return {"ref": offline(DURATION), "key": _run(tmp, str(key)), "nokey": _run(tmp, None)}


def _applied(run, side):
    N = run["N"]
    a = run["applied"][side]
    assert sorted(a) == [_t(k) for k in range(N)]
    return np.array([a[_t(k)] for k in range(N)])


def test_with_a_key_every_plausible_forgery_is_rejected_and_the_graph_is_the_runners(runs):
    r, ref = runs["key"], runs["ref"]
    assert all(not e for e in r["errors"].values()), r["errors"]
    for s in SIDES:
        np.testing.assert_array_equal(_applied(r, s), ref.loops[s].arrays["tau"][:r["N"]], err_msg=s)
    assert all(r["signed"]) and len(r["signed"]) == r["N"]           # every genuine packet signed
    slave_dev, master_dev = r["device"]["slave"], r["device"]["master"]
    assert slave_dev[0] == FOREIGN[1] - FOREIGN[0] and "unsigned" in slave_dev[1]
    assert master_dev[0] == 1 and "bad code" in master_dev[1]
    c = r["controller"]["slave"]
    assert c["packets_unsigned"] == 1 and c["packets_bad_mac"] == 1
    assert c["packets_rejected_out_of_order"] == 1                   # the replay: not newer
    assert r["controller"]["master"]["packets_unsigned"] == r["controller"]["master"]["packets_bad_mac"] == 0


def test_without_a_key_the_same_forgeries_reach_the_plant(runs):
    r = runs["nokey"]
    # the plant got the forged torque (the session then goes wrong: not every step is answered)
    forged = [ns for ns, tau in r["applied"]["slave"].items() if np.array_equal(tau, [0.9, -0.9])]
    assert forged and min(forged) >= _t(FOREIGN[0]), sorted(forged)
    assert r["device"]["slave"][0] == 0 and not any(r["signed"])
