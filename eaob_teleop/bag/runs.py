"""An offline run as the node graph records it: ``DIR/run.mcap`` + ``DIR/metadata.yaml``.

:func:`write_run_bag` turns a :class:`~eaob_teleop.sim.bilateral.BilateralResult` or a single-arm
:class:`~eaob_teleop.sim.runner.Result` into a bag (:func:`eaob_teleop.bag.write_timeseries_bag`)
so that the tools that read recorded sessions (``eaob-report``, ``eaob-replay``) read an offline
run the same way. Stamps are t_k = k dt in integer ns (log time = header stamp, as the lockstep
recorder stamps with /clock).

Bilateral runs: the topics, types and field filling of ``scripts/run_all.sh --lockstep`` (the
lockstep graph reproduces the offline runner; DESIGN's causal order), per side S:

- ``/S/hw/encoder`` (JointState: name, position = y_k) and ``/S/truth`` (position q, velocity qd,
  effort = T_ext of (3.9): on the master -T_h, on the slave T_e), as phantom_sim publishes them;
- ``/S/joint_states`` (name, position y_k, effort = the torque applied over [k-1, k], 0 at k = 0)
  and ``/S/hw/torque`` (name, effort tau_k), as the device publishes them;
- ``/S/estimate`` (eaob_teleop_msgs/Estimate, every field as the observer fills it:
  :func:`eaob_teleop.bag.session.estimate_to_dict`), ``/S/torque_cmd`` (effort tau_k, no names)
  and ``/S/outbound`` (TeleopPacket seq k, send_stamp t_k, the estimate's q, qd, qdd, T_e;
  frame_id S), as the observer and controller publish them;
- ``/S/inbound``: every packet the channel delivered to S, at the tick it was delivered (header
  stamp = that t_k, frame_id = the sender), as delay_relay forwards it in lockstep;
- ``/relay/stats`` (RelayStats per direction, every 0.1 s of sim time: the channel's counters
  and delays before that tick's packets are sent) and ``/clock``.

The deliveries are not stored by the runner: the scenario's channel (same spec, seed and order
of calls) is run again over the recorded seqs and send times; it depends on nothing else, and
the replay is checked against the run (its latest seq per tick against ``remote_seq``, its
statistics against ``channel_log``; a mismatch raises ValueError).

Single-arm runs: per loop L (estimator key) ``/arm/L/estimate``; for a loop that drove its own
plant also ``/arm/L/hw/encoder``, ``/arm/L/joint_states``, ``/arm/L/hw/torque``,
``/arm/L/torque_cmd`` and ``/arm/L/truth`` (a loop riding along another has only its estimate).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from . import write_timeseries_bag
from .session import estimate_to_dict

__all__ = ["write_run_bag", "run_topics", "replay_channel", "joint_state_dict", "RELAY_STATS_PERIOD_S"]

JS = "sensor_msgs/msg/JointState"
EST = "eaob_teleop_msgs/msg/Estimate"
PKT = "eaob_teleop_msgs/msg/TeleopPacket"
RELAY = "eaob_teleop_msgs/msg/RelayStats"
CLOCK = "rosgraph_msgs/msg/Clock"
#: delay_relay's default stats_rate_hz = 10 (config/nodes/delay_relay.yaml), in sim time
RELAY_STATS_PERIOD_S = 0.1
_DIRECTIONS = {"forward": ("master_to_slave", "master", "slave"),
               "backward": ("slave_to_master", "slave", "master")}


def _stamp(ns: int) -> dict[str, int]:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def joint_state_dict(ns: int, names: list[str], *, position=(), velocity=(), effort=(),
                     frame_id: str = "") -> dict:
    """A sensor_msgs/JointState dict stamped ``ns`` (fields left empty as the nodes leave them)."""
    return {"header": {"stamp": _stamp(ns), "frame_id": frame_id}, "name": names,
            "position": [float(v) for v in position], "velocity": [float(v) for v in velocity],
            "effort": [float(v) for v in effort]}


def _packet(ns_header: int, frame_id: str, seq: int, ns_send: int, a: dict, k: int) -> dict:
    return {"header": {"stamp": _stamp(ns_header), "frame_id": frame_id}, "seq": int(seq),
            "send_stamp": _stamp(ns_send), "position": a["est_q"][k].tolist(),
            "velocity": a["est_qd"][k].tolist(), "acceleration": a["est_qdd"][k].tolist(),
            "torque": a["est_te"][k].tolist()}


def _estimates(a: dict, stamps: list[int], estimator: str, role: str) -> Iterator[tuple[int, dict]]:
    """The recorded estimate series (runner arrays ``est_*``) as Estimate message dicts."""
    n = a["est_q"].shape[1]
    T = len(stamps)
    empty = np.zeros(0)
    td = a.get("est_te_derivs")
    pd = a.get("est_p_diag")
    inn = a.get("est_innovation")
    for k in range(T):
        e = SimpleNamespace(
            q=a["est_q"][k], qd=a["est_qd"][k], qdd=a["est_qdd"][k], te=a["est_te"][k],
            tf=a["est_tf"][k], theta=a["est_theta"][k], vv=a["est_vv"][k], vc=a["est_vc"][k],
            te_derivs=td[k] if td is not None else np.zeros((0, n)),
            p_diag=pd[k] if pd is not None and pd.shape[1] else empty,
            innovation=inn[k] if inn is not None and inn.shape[1] else empty,
            nis=float(a["est_nis"][k]), contact=bool(a["est_contact"][k]),
            # the runners stop a loop at its first unhealthy estimate: what is recorded was healthy
            healthy=bool(np.all(np.isfinite(a["est_q"][k]))))
        yield stamps[k], estimate_to_dict(e, stamps[k], estimator=estimator, role=role)


def replay_channel(result) -> dict[str, dict[str, Any]]:
    """The deliveries of a bilateral run's channel, per direction (``forward`` master -> slave,
    ``backward``): ``{"seq": [...], "tick": [...], "stats": [(k, ChannelStats), ...]}`` with the
    sample index at which each packet was delivered and the statistics every
    :data:`RELAY_STATS_PERIOD_S` (before that tick's sends).

    Raises:
        ValueError: the replayed channel does not reproduce the run (remote_seq, statistics).
    """
    from ..network import Link
    from ..network.packet import Packet

    cfg = result.scenario
    d = cfg.data
    base_dir = cfg.path.parent if cfg.path is not None else None
    link = Link.from_spec(d["channel"], int(d["seed"]), key="channel", base_dir=base_dir)
    ch = {"forward": link.forward, "backward": link.backward}
    for c in ch.values():
        c.record = True
    t = result.t
    T = t.size
    period = max(1, int(round(RELAY_STATS_PERIOD_S / cfg.dt)))
    stats: dict[str, list] = {"forward": [], "backward": []}
    seen = {"master": np.full(T, -1, dtype=np.int64), "slave": np.full(T, -1, dtype=np.int64)}
    fwd, bwd = ch["forward"], ch["backward"]
    empty: dict = {}
    for k in range(T):
        tk = float(t[k])
        if k and k % period == 0:
            for name, c in ch.items():
                stats[name].append((k, c.stats))
        fwd.send(Packet(k, tk, empty), tk)       # the same calls, in the runner's order
        bwd.send(Packet(k, tk, empty), tk)
        p_m, _ = bwd.latest(tk)
        p_s, _ = fwd.latest(tk)
        seen["master"][k] = -1 if p_m is None else p_m.seq
        seen["slave"][k] = -1 if p_s is None else p_s.seq
    for side in ("master", "slave"):
        want = result.loops[side].arrays["remote_seq"]
        if not np.array_equal(seen[side], want):
            k = int(np.flatnonzero(seen[side] != want)[0])
            raise ValueError(f"replayed channel differs from the run: {side} remote_seq[{k}] = "
                             f"{seen[side][k]}, run {want[k]}")
    out = {}
    for name, c in ch.items():
        run_stats = result.channel_log.get(name)
        if result.stable and run_stats is not None and c.stats.as_dict() != run_stats:
            raise ValueError(f"replayed {name} channel statistics {c.stats.as_dict()} != the run's "
                             f"{run_stats}")
        log = c.delivery_log()
        # delivered at the first tick t_k with arrival <= t_k + time_tol (Channel._advance)
        tick = np.searchsorted(t + c.time_tol, log["arrival_time"], side="left")
        out[name] = {"seq": log["seq"].tolist(), "tick": tick.tolist(), "stats": stats[name]}
    return out


def _nan(v) -> float:
    return math.nan if v is None else float(v)


def _bilateral_topics(result, names: list[str]) -> dict:
    T = result.t.size
    dt_ns = int(round(result.scenario.dt * 1e9))
    stamps = [k * dt_ns for k in range(T)]
    topics: dict = {"/clock": (CLOCK, [(ns, {"clock": _stamp(ns)}) for ns in stamps])}
    arrays = {s: result.loops[s].arrays for s in ("master", "slave")}
    for side, a in arrays.items():
        y, tau, q, qd, te = a["y"], a["tau"], a["q"], a["qd"], a["te"]
        zero = np.zeros(tau.shape[1])
        enc, js, hw, cmd, tr, out = [], [], [], [], [], []
        for k, ns in enumerate(stamps):
            enc.append((ns, joint_state_dict(ns, names, position=y[k])))
            js.append((ns, joint_state_dict(ns, names, position=y[k], effort=tau[k - 1] if k else zero)))
            hw.append((ns, joint_state_dict(ns, names, effort=tau[k])))
            cmd.append((ns, joint_state_dict(ns, [], effort=tau[k])))
            tr.append((ns, joint_state_dict(ns, names, position=q[k], velocity=qd[k], effort=te[k])))
            out.append((ns, _packet(ns, side, k, ns, a, k)))
        estimator = result.loops[side].name.split("_", 1)[1]
        for topic, typ, msgs in (("hw/encoder", JS, enc), ("truth", JS, tr), ("joint_states", JS, js),
                                 ("estimate", EST, list(_estimates(a, stamps, estimator, side))),
                                 ("torque_cmd", JS, cmd), ("outbound", PKT, out), ("hw/torque", JS, hw)):
            topics[f"/{side}/{topic}"] = (typ, msgs)
    relay: list = []
    for name, dl in replay_channel(result).items():
        direction, src, dst = _DIRECTIONS[name]
        a = arrays[src]
        topics[f"/{dst}/inbound"] = (PKT, [
            (stamps[k], _packet(stamps[k], src, s, stamps[s], a, s))
            for s, k in zip(dl["seq"], dl["tick"])])
        for k, st in dl["stats"]:
            relay.append((stamps[k], {
                "header": {"stamp": _stamp(stamps[k]), "frame_id": ""}, "direction": direction,
                "sent": st.sent, "delivered": st.delivered, "dropped": st.dropped,
                "delay_min": _nan(st.delay_min), "delay_mean": _nan(st.delay_mean),
                "delay_max": _nan(st.delay_max), "delay_last": _nan(st.delay_last)}))
    topics["/relay/stats"] = (RELAY, relay)
    return topics


def _single_arm_topics(result, names: list[str]) -> dict:
    T = result.t.size
    dt_ns = int(round(result.scenario.dt * 1e9))
    topics: dict = {"/clock": (CLOCK, [(k * dt_ns, {"clock": _stamp(k * dt_ns)}) for k in range(T)])}
    for name, lp in result.loops.items():
        a = lp.arrays
        stamps = [k * dt_ns for k in range(lp.samples)]
        ns_ = f"/arm/{name}"
        topics[f"{ns_}/estimate"] = (EST, list(_estimates(a, stamps, name, "arm")))
        if "y" not in a:              # rides along another loop: no plant of its own
            continue
        y, tau, q, qd, te = a["y"], a["tau"], a["q"], a["qd"], a["te"]
        zero = np.zeros(tau.shape[1])
        topics[f"{ns_}/hw/encoder"] = (JS, [(ns, joint_state_dict(ns, names, position=y[k]))
                                            for k, ns in enumerate(stamps)])
        topics[f"{ns_}/joint_states"] = (JS, [
            (ns, joint_state_dict(ns, names, position=y[k], effort=tau[k - 1] if k else zero))
            for k, ns in enumerate(stamps)])
        topics[f"{ns_}/hw/torque"] = (JS, [(ns, joint_state_dict(ns, names, effort=tau[k]))
                                           for k, ns in enumerate(stamps)])
        topics[f"{ns_}/torque_cmd"] = (JS, [(ns, joint_state_dict(ns, [], effort=tau[k]))
                                            for k, ns in enumerate(stamps)])
        topics[f"{ns_}/truth"] = (JS, [
            (ns, joint_state_dict(ns, names, position=q[k], velocity=qd[k], effort=te[k]))
            for k, ns in enumerate(stamps)])
    return topics


def run_topics(result) -> dict:
    """``{topic: (type, [(t_ns, message dict), ...])}`` of a run (see the module docstring)."""
    n = result.scenario.build_model().n
    names = [f"joint{i + 1}" for i in range(n)]      # as phantom_sim and device name them
    if result.scenario.data.get("type") == "bilateral":
        return _bilateral_topics(result, names)
    return _single_arm_topics(result, names)


def write_run_bag(result, out_dir: str | os.PathLike) -> Path:
    """Write ``out_dir/run.mcap`` and ``out_dir/metadata.yaml`` for a run; returns the MCAP path.
    Existing files there are replaced (a re-run writes the same place)."""
    return write_timeseries_bag(Path(out_dir) / "run.mcap", run_topics(result))
