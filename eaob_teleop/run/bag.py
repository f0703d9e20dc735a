"""An offline run as the node graph records it: ``DIR/run.mcap`` + ``DIR/metadata.yaml``.

:func:`write_run_bag` turns a :class:`~eaob_teleop.run.bilateral.BilateralResult` or a single-arm
:class:`~eaob_teleop.run.Result` into a bag (:func:`eaob_teleop.bag.write_timeseries_bag`)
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
  :func:`eaob_teleop.replay.session.estimate_to_dict`), ``/S/torque_cmd`` (name, effort tau_k)
  and ``/S/outbound`` (TeleopPacket seq k, send_stamp t_k, the estimate's q, qd, qdd, T_e;
  frame_id S), as the observer and controller publish them;
- ``/S/inbound``: every packet the channel delivered to S, at the tick it was delivered (header
  stamp = that t_k, frame_id = the sender), as delay_relay forwards it in lockstep;
- ``/relay/stats`` (RelayStats per direction, every 0.1 s of sim time: the channel's counters
  and delays before that tick's packets are sent), ``/clock`` and ``/relay/tick`` (one per
  step, as the lockstep relay answers each /clock once its deliveries are out).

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
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import write_timeseries_bag
from ..bag.cdr import dicts_from_columns, encode_columns
from ..bag.schema import ESTIMATE_FIELDS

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

# A topic is built as batches ``(log_ns (count,) int64, columns)``: the message fields as columns
# (eaob_teleop.bag.cdr.encode_columns: one value for every message, or one row per message), which
# write_run_bag encodes to CDR at once and run_topics turns into message dicts.


def _js(stamps: np.ndarray, names: list[str], *, position=None, velocity=None, effort=None,
        frame_id: str = "") -> tuple[np.ndarray, dict]:
    """JointState columns stamped ``stamps`` (fields left empty as the nodes leave them)."""
    return stamps, {"header.stamp": stamps, "header.frame_id": frame_id, "name": names,
                    "position": position, "velocity": velocity, "effort": effort}


def joint_state_dict(ns: int, names: list[str], *, position=(), velocity=(), effort=(),
                     frame_id: str = "") -> dict:
    """A sensor_msgs/JointState dict stamped ``ns`` (fields left empty as the nodes leave them)."""
    stamps, cols = _js(np.array([ns], dtype=np.int64), names,
                       **{k: np.asarray(v, dtype=float)[None] for k, v in
                          (("position", position), ("velocity", velocity), ("effort", effort))},
                       frame_id=frame_id)
    return dicts_from_columns(JS, 1, cols)[0]


def _packets(header_ns: np.ndarray, frame_id: str, seq: np.ndarray, send_ns: np.ndarray,
             a: dict, rows: Any) -> tuple[np.ndarray, dict]:
    """TeleopPacket columns: seq, send_stamp and the sender's estimate rows ``rows``."""
    return header_ns, {"header.stamp": header_ns, "header.frame_id": frame_id, "seq": seq,
                       "send_stamp": send_ns, "position": a["est_q"][rows],
                       "velocity": a["est_qd"][rows], "acceleration": a["est_qdd"][rows],
                       "torque": a["est_te"][rows], "mac": ""}      # the runner does not sign


def _per_message(x: np.ndarray | None, T: int) -> np.ndarray:
    """A recorded series as (T, width) rows (a (T, a, b) one row-major), (T, 0) when absent."""
    if x is None:
        return np.zeros((T, 0))
    x = x[:T]
    return x.reshape(x.shape[0], int(np.prod(x.shape[1:], dtype=int)))


def _estimates(a: dict, stamps: np.ndarray, estimator: str, role: str) -> tuple[np.ndarray, dict]:
    """The recorded estimate series (runner arrays ``est_*``) as Estimate columns, every field as
    the observer fills it (:func:`eaob_teleop.replay.session.estimate_to_dict`)."""
    T = len(stamps)
    cols: dict[str, Any] = {"header.stamp": stamps, "header.frame_id": "", "estimator": estimator,
                            "role": role}
    for f, attr in ESTIMATE_FIELDS.items():
        if f in ("nis", "contact"):
            cols[f] = a[f"est_{attr}"][:T]
        elif f == "healthy":
            # the runners stop a loop at its first unhealthy estimate: what is recorded was healthy
            cols[f] = np.all(np.isfinite(a["est_q"][:T]), axis=1)
        else:
            cols[f] = _per_message(a.get(f"est_{attr}"), T)
    return stamps, cols


def replay_channel(result) -> dict[str, dict[str, Any]]:
    """The deliveries of a bilateral run's channel, per direction (``forward`` master -> slave,
    ``backward``): ``{"seq": [...], "tick": [...], "stats": [(k, ChannelStats), ...]}`` with the
    sample index at which each packet was delivered and the statistics every
    :data:`RELAY_STATS_PERIOD_S` (before that tick's sends).

    Raises:
        ValueError: the replayed channel does not reproduce the run (remote_seq, statistics).
    """
    from ..network.packet import Packet
    from ..scenario import assemble

    cfg = result.scenario
    d = cfg.data
    link = assemble.build_link(cfg)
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


def _side_topics(ns_: str, a: dict, stamps: np.ndarray, names: list[str]) -> dict:
    """hw/encoder, joint_states, hw/torque, torque_cmd and truth of a loop that drove a plant."""
    T = len(stamps)
    y, tau, q, qd, te = (a[k][:T] for k in ("y", "tau", "q", "qd", "te"))
    applied = np.vstack([np.zeros((min(T, 1), tau.shape[1])), tau[:-1]])   # tau_{k-1}, 0 at k = 0
    return {f"{ns_}/hw/encoder": (JS, [_js(stamps, names, position=y)]),
            f"{ns_}/truth": (JS, [_js(stamps, names, position=q, velocity=qd, effort=te)]),
            f"{ns_}/joint_states": (JS, [_js(stamps, names, position=y, effort=applied)]),
            f"{ns_}/torque_cmd": (JS, [_js(stamps, names, effort=tau)]),
            f"{ns_}/hw/torque": (JS, [_js(stamps, names, effort=tau)])}


def _bilateral_topics(result, names: list[str]) -> dict:
    T = result.t.size
    dt_ns = int(round(result.scenario.dt * 1e9))
    stamps = np.arange(T, dtype=np.int64) * dt_ns
    topics: dict = {"/clock": (CLOCK, [(stamps, {"clock": stamps})])}
    arrays = {s: result.loops[s].arrays for s in ("master", "slave")}
    k = np.arange(T, dtype=np.int64)
    for side, a in arrays.items():
        sub = _side_topics(f"/{side}", a, stamps, names)
        estimator = result.loops[side].name.split("_", 1)[1]
        # in the order the graph's recorder lists them (the bag's channel order)
        for topic in ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "outbound",
                      "hw/torque"):
            topics[f"/{side}/{topic}"] = (
                (EST, [_estimates(a, stamps, estimator, side)]) if topic == "estimate" else
                (PKT, [_packets(stamps, side, k, stamps, a, slice(0, T))]) if topic == "outbound"
                else sub[f"/{side}/{topic}"])
    relay: list = []
    for name, dl in replay_channel(result).items():
        direction, src, dst = _DIRECTIONS[name]
        seq, tick = np.asarray(dl["seq"], dtype=np.int64), np.asarray(dl["tick"], dtype=np.int64)
        topics[f"/{dst}/inbound"] = (PKT, [_packets(stamps[tick], src, seq, stamps[seq],
                                                    arrays[src], seq)])
        at = stamps[np.array([k for k, _ in dl["stats"]], dtype=np.int64)]
        st = [s for _, s in dl["stats"]]
        relay.append((at, {
            "header.stamp": at, "header.frame_id": "", "direction": direction,
            **{f: np.array([getattr(s, f) for s in st], dtype=np.int64)
               for f in ("sent", "delivered", "dropped")},
            **{f: np.array([_nan(getattr(s, f)) for s in st], dtype=float)
               for f in ("delay_min", "delay_mean", "delay_max", "delay_last")}}))
    topics["/relay/stats"] = (RELAY, relay)
    # the lockstep relay's tick after each /clock's deliveries (phantom_sim's handshake)
    topics["/relay/tick"] = (CLOCK, [(stamps, {"clock": stamps})])
    return topics


def _single_arm_topics(result, names: list[str]) -> dict:
    T = result.t.size
    dt_ns = int(round(result.scenario.dt * 1e9))
    clock = np.arange(T, dtype=np.int64) * dt_ns
    topics: dict = {"/clock": (CLOCK, [(clock, {"clock": clock})])}
    for name, lp in result.loops.items():
        a = lp.arrays
        stamps = np.arange(lp.samples, dtype=np.int64) * dt_ns
        topics[f"/arm/{name}/estimate"] = (EST, [_estimates(a, stamps, name, "arm")])
        if "y" in a:                  # else it rides along another loop: no plant of its own
            sub = _side_topics(f"/arm/{name}", a, stamps, names)
            for topic in ("hw/encoder", "joint_states", "hw/torque", "torque_cmd", "truth"):
                topics[f"/arm/{name}/{topic}"] = sub[f"/arm/{name}/{topic}"]
    return topics


def _run_columns(result) -> dict:
    """``{topic: (type, [(log_ns, columns), ...])}`` of a run (see the module docstring)."""
    names = result.scenario.build_model().joint_names    # the physical joints, as the graph names them
    if result.scenario.data.get("type") == "bilateral":
        return _bilateral_topics(result, names)
    return _single_arm_topics(result, names)


def run_topics(result) -> dict:
    """``{topic: (type, [(t_ns, message dict), ...])}`` of a run (see the module docstring)."""
    return {topic: (typ, [m for log_ns, cols in batches for m in
                          zip(log_ns.tolist(), dicts_from_columns(typ, len(log_ns), cols))])
            for topic, (typ, batches) in _run_columns(result).items()}


def write_run_bag(result, out_dir: str | os.PathLike) -> Path:
    """Write ``out_dir/run.mcap`` and ``out_dir/metadata.yaml`` for a run; returns the MCAP path.
    Existing files there are replaced (a re-run writes the same place). The messages go in as
    CDR encoded a topic at a time (:func:`eaob_teleop.bag.cdr.encode_columns`, the bytes the
    message dicts of :func:`run_topics` encode to)."""
    topics = {topic: (typ, [m for log_ns, cols in batches for m in
                            zip(log_ns.tolist(), encode_columns(typ, len(log_ns), cols))])
              for topic, (typ, batches) in _run_columns(result).items()}
    return write_timeseries_bag(Path(out_dir) / "run.mcap", topics)
