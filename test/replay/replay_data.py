"""Test data for the replay / report tests: a session bag written from an offline bilateral run
(the runner defines what the lockstep graph records, DESIGN), and the sample bag's location."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from eaob_teleop.bag import write_timeseries_bag
from eaob_teleop.replay.session import estimate_to_dict
from eaob_teleop.scenario import load_scenario
from eaob_teleop.scenario import assemble as A
from eaob_teleop.scenario import assemble as A
from eaob_teleop.run import bilateral as B

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "sample"
JS = "sensor_msgs/msg/JointState"
EST = "eaob_teleop_msgs/msg/Estimate"
PKT = "eaob_teleop_msgs/msg/TeleopPacket"


def _stamp(ns: int) -> dict:
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def _js(ns: int, **fields) -> dict:
    return {"header": {"stamp": _stamp(ns), "frame_id": ""}, "name": [],
            "position": [], "velocity": [], "effort": [], **{k: list(map(float, v)) for k, v in fields.items()}}


#: thesis_5_4_3 with the block's plane through the slave's start (x = 0): four contacts in 0.3 s
CONTACT = ["environment.0.point=[0.0,-0.011,0.015]"]


def run_offline(scenario: str = "thesis_5_4_3", duration_s: float = 0.3, overrides=()):
    """run_bilateral with every Estimate each side returned kept (its estimators wrapped)."""
    kept = {s: [] for s in B.SIDES}
    real = A.build_side_estimator

    def recording(cfg, side, model=None, kernel=None):
        est, kind, params = real(cfg, side, model, kernel)
        step = est.step

        def keep(y, tau, dt):
            e = step(y, tau, dt)
            kept[side].append(e)
            return e

        est.step = keep
        return est, kind, params

    cfg = load_scenario(scenario, overrides=[f"duration_s={duration_s}", *overrides])
    A.build_side_estimator = recording
    try:
        result = B.run_bilateral(cfg, progress=False)
    finally:
        A.build_side_estimator = real
    return cfg, result, kept


def write_session(path: Path, cfg, result, kept, *, drop: tuple[str, ...] = (),
                  scenario_file: bool = True) -> Path:
    """The topics the lockstep graph records, from an offline run (stamps t_k = k dt in ns):
    joint_states (y_k, tau_{k-1}), hw/encoder, hw/torque and torque_cmd (tau_k), truth (q, qd,
    T_ext), estimate (every field), outbound packets (seq k, send t_k) and, per sample where the
    packet used changed, an inbound delivery at t_k of that packet; /clock. ``drop``: topics to
    leave out. With ``scenario_file``: BAG/scenario.yaml as scripts/run_all.sh writes it."""
    dt_ns = int(round(cfg.dt * 1e9))
    topics: dict = {"/clock": ("rosgraph_msgs/msg/Clock", [])}
    T = result.t.size
    stamps = [k * dt_ns for k in range(T)]
    topics["/clock"][1].extend((ns, {"clock": _stamp(ns)}) for ns in stamps)
    other = {"master": "slave", "slave": "master"}
    for side in B.SIDES:
        a = result.loops[side].arrays
        name = result.loops[side].name.split("_", 1)[1]
        prev = np.zeros(a["tau"].shape[1])
        js, enc, tq, cmd, tr, est, out, inb = [], [], [], [], [], [], [], []
        for k, ns in enumerate(stamps):
            js.append((ns, _js(ns, position=a["y"][k], effort=prev)))
            enc.append((ns, _js(ns, position=a["y"][k])))
            tq.append((ns, _js(ns, effort=a["tau"][k])))
            cmd.append((ns, _js(ns, effort=a["tau"][k])))
            tr.append((ns, _js(ns, position=a["q"][k], velocity=a["qd"][k], effort=a["te"][k])))
            e = kept[side][k]
            est.append((ns, estimate_to_dict(e, ns, estimator=name, role=side)))
            out.append((ns, {"header": {"stamp": _stamp(ns), "frame_id": side}, "seq": k,
                             "send_stamp": _stamp(ns), "position": e.q.tolist(),
                             "velocity": e.qd.tolist(), "acceleration": e.qdd.tolist(),
                             "torque": e.te.tolist()}))
            prev = a["tau"][k]
        # deliveries to this side: the packet of the other side it used, when it changed
        seq = a["remote_seq"]
        o = kept[other[side]]
        for k, ns in enumerate(stamps):
            s = int(seq[k])
            if s >= 0 and (k == 0 or s != int(seq[k - 1])):
                e = o[s]
                inb.append((ns, {"header": {"stamp": _stamp(ns), "frame_id": other[side]}, "seq": s,
                                 "send_stamp": _stamp(stamps[s]), "position": e.q.tolist(),
                                 "velocity": e.qd.tolist(), "acceleration": e.qdd.tolist(),
                                 "torque": e.te.tolist()}))
        for topic, typ, msgs in (("joint_states", JS, js), ("hw/encoder", JS, enc), ("hw/torque", JS, tq),
                                 ("torque_cmd", JS, cmd), ("truth", JS, tr), ("estimate", EST, est),
                                 ("outbound", PKT, out), ("inbound", PKT, inb)):
            topics[f"/{side}/{topic}"] = (typ, msgs)
    for t in drop:
        topics.pop(t)
    path = Path(path)
    write_timeseries_bag(path, topics)
    if scenario_file:
        (path / "scenario.yaml").write_text(
            f"# resolved scenario {cfg.name!r} (defaults filled, overrides applied)\n"
            + yaml.safe_dump(cfg.data, sort_keys=False), encoding="utf-8")
    return path


def replay_main(argv, monkeypatch=None) -> int:
    """``eaob-replay`` through its dispatcher (eaob_teleop.cli.replay.main), with only the
    subcommand modules that exist (the repair module may not be committed yet)."""
    import importlib.util

    from eaob_teleop.cli import replay

    have = tuple(c for c in replay._SUBCOMMANDS
                 if importlib.util.find_spec(f"eaob_teleop.cli._replay_{c}") is not None)
    if monkeypatch is not None and have != replay._SUBCOMMANDS:
        monkeypatch.setattr(replay, "_SUBCOMMANDS", have)
    return replay.main(argv)
