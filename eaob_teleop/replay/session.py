"""A recorded session (a bag written by the ``recorder`` through scripts/run_all.sh) as numpy
time series, per side, aligned by ``header.stamp`` (the sample time), never by log time.

What each topic carries (DESIGN "ROS graph"; the node docstrings are the reference):

- ``/<side>/joint_states`` (device): ``position`` = the encoder sample y_k, ``effort`` = the torque
  the device applied over the interval that ENDS at this sample (tau_{k-1}; zero before the
  first), stamp t_k. This is exactly what the observer's ``step(y_k, tau_{k-1}, dt)`` consumed.
- ``/<side>/hw/encoder`` (phantom_sim): ``position`` = y_k. ``/<side>/hw/torque`` (device, after
  limits): ``effort`` = tau_k, applied over [t_k, t_k+1], stamp t_k. ``/<side>/torque_cmd``
  (controller): ``effort`` = T_c,k before the device's limits.
- ``/<side>/truth`` (phantom_sim, metrics only): ``position`` = q(t_k), ``velocity`` = qd(t_k),
  ``effort`` = the true external torque T_ext(t_k, q, qd) of (3.9): T_e (environment) on the
  slave, -T_h (the operator's torque, negated) on the master.
- ``/<side>/estimate`` (observer, eaob_teleop_msgs/Estimate): every field, stamped t_k.
- ``/<side>/outbound`` (controller) and ``/<side>/inbound`` (relay -> controller),
  eaob_teleop_msgs/TeleopPacket: ``seq``, ``send_stamp`` (= the sender's sample t_k),
  ``header.stamp`` (outbound: t_k; inbound: the relay's delivery time), q, qd, qdd, torque.
- ``/relay/stats`` (RelayStats, per direction) and ``/clock``.

A topic that is missing from the bag gives ``None`` in its slot and a line in
:attr:`Session.notes` (a partial session, not an error); a command that needs it calls
:meth:`Session.require`, which raises :class:`MissingTopicError` naming the topic.

Which scenario produced the session (:func:`resolve_scenario`): ``bags/<session>/scenario.yaml``
(written by scripts/run_all.sh in the format of ``eaob-scenario run``'s DIR/scenario.yaml) when
present; a ``--params FILE`` (a scenario file, or an ``observer`` node parameter file of
config/nodes/) and ``--set key=value`` overrides take precedence for the estimator
(:func:`resolve_estimator`, built exactly as the observer node and the offline runner build it:
:func:`eaob_teleop.scenario.assemble.build_side_estimator`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..scenario import Scenario, load_scenario, load_yaml, parse_value
from ..errors import ConfigError
from ..bag.cdr import decode as _decode_fast
from ..bag.errors import BagError
from ..bag.reader import BagReader
from ..bag.schema import ESTIMATE_FIELDS

__all__ = ["Session", "SideData", "MissingTopicError", "load_session", "resolve_scenario",
           "resolve_estimator", "EstimatorSetup", "estimate_to_dict", "align", "times_s",
           "truth_contact", "SIDES",
           "SIDE_TOPICS", "ESTIMATE_FIELDS", "SCENARIO_FILE"]

SIDES = ("master", "slave")
#: the bag's copy of the resolved scenario (scripts/run_all.sh writes it)
SCENARIO_FILE = "scenario.yaml"
#: slot name -> topic below /<side>/
SIDE_TOPICS = {"joint_states": "joint_states", "encoder": "hw/encoder", "torque": "hw/torque",
               "torque_cmd": "torque_cmd", "truth": "truth", "estimate": "estimate",
               "inbound": "inbound", "outbound": "outbound"}
#: Estimate message field -> core :class:`~eaob_teleop.estimation.base.Estimate` attribute
_JOINT_STATE_FIELDS = {"joint_states": ("position", "effort"), "encoder": ("position",),
                       "torque": ("effort",), "torque_cmd": ("effort",),
                       "truth": ("position", "velocity", "effort")}
_PACKET_FIELDS = ("position", "velocity", "acceleration", "torque")
_RELAY_FIELDS = ("sent", "delivered", "dropped", "delay_min", "delay_mean", "delay_max", "delay_last")
_SCENARIO_NAME = re.compile(r"^#\s*resolved scenario '([^']+)'")


class MissingTopicError(BagError):
    """A topic a command needs is not in the bag (or has no message)."""


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _stack(rows: list, topic: str, name: str, notes: list[str]) -> np.ndarray:
    """Rows of equal length -> (T, n) floats; ragged rows are NaN-padded (with a note)."""
    if not rows:
        return np.zeros((0, 0))
    sizes = {len(r) for r in rows}
    if len(sizes) == 1:
        return np.asarray(rows, dtype=float).reshape(len(rows), sizes.pop())
    width = max(sizes)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    notes.append(f"{topic}: {name} has {len(sizes)} different lengths {sorted(sizes)}; "
                 f"shorter rows padded with NaN")
    return out


def _sorted(series: dict[str, Any], topic: str, notes: list[str], *,
            repeats_ok: bool = False) -> dict[str, Any]:
    """Sort every array of a series by ``stamp_ns`` (stable); note out-of-order and repeated
    stamps (the recorder logs in receive order, which is not always the stamp order)."""
    st = series["stamp_ns"]
    if st.size > 1:
        d = np.diff(st)
        if np.any(d < 0):
            order = np.argsort(st, kind="stable")
            series = {k: (v[order] if isinstance(v, np.ndarray) and v.shape[:1] == st.shape else v)
                      for k, v in series.items()}
            notes.append(f"{topic}: {int(np.sum(d < 0))} messages out of stamp order (sorted)")
        dups = int(np.sum(np.diff(series["stamp_ns"]) == 0))
        if dups and not repeats_ok:
            notes.append(f"{topic}: {dups} repeated stamps")
    return series


@dataclass
class SideData:
    """One side's series; each is a dict of arrays with ``stamp_ns`` (T,) int64 sorted by stamp,
    or None when the topic is not in the bag.

    - ``joint_states``: ``position`` (y_k), ``effort`` (tau_{k-1}); ``encoder``: ``position``;
      ``torque`` (hw/torque) and ``torque_cmd``: ``effort``; ``truth``: ``position`` (q),
      ``velocity`` (qd), ``effort`` (T_ext of (3.9)); all (T, n).
    - ``estimate``: every Estimate field (vectors (T, k), ``nis`` (T,), ``contact``/``healthy``
      (T,) bool), ``estimator`` and ``role`` (str of the first message).
    - ``inbound`` / ``outbound``: ``seq`` (T,) int64, ``send_ns`` (T,) int64, ``log_ns``,
      ``position``, ``velocity``, ``acceleration``, ``torque`` (T, n); ``stamp_ns`` is
      ``header.stamp`` (inbound: the delivery time).
    """

    side: str
    joint_states: dict | None = None
    encoder: dict | None = None
    torque: dict | None = None
    torque_cmd: dict | None = None
    truth: dict | None = None
    estimate: dict | None = None
    inbound: dict | None = None
    outbound: dict | None = None

    @property
    def n(self) -> int | None:
        """Joint count (from joint_states, else truth, else estimate), None if none is there."""
        for slot in ("joint_states", "truth", "estimate", "encoder"):
            s = getattr(self, slot)
            if s is not None and s["stamp_ns"].size:
                return int(s["position"].shape[1])
        return None


@dataclass
class Session:
    """A loaded session.

    Attributes:
        path: the bag directory (or MCAP file) given.
        bag_dir: the bag's directory (where ``scenario.yaml`` is looked for).
        counts: messages per topic in the bag.
        sides: ``{"master": SideData, "slave": SideData}``.
        relay_stats: ``{direction: {"stamp_ns", "sent", "delivered", "dropped", "delay_*"}}``
            (arrays, in stamp order), empty when /relay/stats is missing.
        clock_ns: /clock values (int64), or None.
        notes: what is missing or odd (partial session), one line each.
    """

    path: Path
    bag_dir: Path
    counts: dict[str, int]
    sides: dict[str, SideData]
    relay_stats: dict[str, dict] = field(default_factory=dict)
    clock_ns: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def require(self, side: str, slot: str) -> dict:
        """The series ``slot`` of ``side``; raises :class:`MissingTopicError` naming the topic
        when it is missing or empty."""
        if side not in self.sides:
            raise BagError(f"side: expected master or slave, got {side!r}")
        s = getattr(self.sides[side], slot)
        topic = f"/{side}/{SIDE_TOPICS[slot]}"
        if s is None:
            raise MissingTopicError(f"{self.path}: topic {topic} is not in the bag "
                                    f"(needed here); topics: {sorted(self.counts)}")
        if s["stamp_ns"].size == 0:
            raise MissingTopicError(f"{self.path}: topic {topic} has no message")
        return s

    @property
    def t0_ns(self) -> int:
        """The earliest sample stamp of any side's joint_states / truth (0 in lockstep)."""
        firsts = [s["stamp_ns"][0] for sd in self.sides.values()
                  for s in (sd.joint_states, sd.truth) if s is not None and s["stamp_ns"].size]
        return int(min(firsts)) if firsts else 0

    def sample_dt(self) -> float | None:
        """The median stamp interval of the joint_states (s), None without samples."""
        for sd in self.sides.values():
            s = sd.joint_states if sd.joint_states is not None else sd.truth
            if s is not None and s["stamp_ns"].size > 1:
                return float(np.median(np.diff(s["stamp_ns"]))) * 1e-9
        return None


# --------------------------------------------------------------------------------------------
# decoding: the direct little-endian CDR reader of .cdr for the graph's own message types (~10x
# the generic mcap_ros2 decoder, which a 12 s session of 200 k messages takes ~30 s with); any
# other type, or a big-endian payload, goes through the bag's own schemas
# (BagReader.decoded_messages)
# --------------------------------------------------------------------------------------------


def _read(reader: BagReader, topics: list[str]) -> dict[str, list]:
    """``{topic: [(log_ns, message), ...]}`` in log-time order, fast-decoded where possible."""
    raw: dict[str, list] = {t: [] for t in topics}
    slow: set[str] = set()
    for bm in reader.messages(topics):
        if bm.topic in slow:
            continue
        msg = _decode_fast(bm.type, bm.data)
        if msg is None:
            slow.add(bm.topic)
            continue
        raw[bm.topic].append((bm.t_ns, msg))
    if slow:                                   # the generic decoder, for the whole topic
        for t in slow:
            raw[t] = []
        for m in reader.decoded_messages(sorted(slow)):
            raw[m.topic].append((m.t_ns, m.msg))
    return raw


def load_session(path: str | os.PathLike, sides: Sequence[str] = SIDES,
                 slots: Iterable[str] | None = None, *, relay: bool = True,
                 allow_incomplete: bool = False) -> Session:
    """Read a recorded session into per-side numpy series (see the module docstring).

    Args:
        path: bag directory or its MCAP file.
        sides: which sides to read.
        slots: which per-side series (keys of :data:`SIDE_TOPICS`); default all.
        relay: also read /relay/stats and /clock.
        allow_incomplete: read a bag whose recorder was killed (up to its last complete chunk).

    Returns:
        a :class:`Session`; missing topics are None with a note.

    Raises:
        BagNotFoundError, BagIncompleteError, BagCorruptError, BagMetadataError: as
        :class:`~eaob_teleop.bag.BagReader`.
        BagError: ``sides`` names something other than master / slave.
    """
    for s in sides:
        if s not in SIDES:
            raise BagError(f"side: expected master or slave, got {s!r}")
    slots = list(SIDE_TOPICS) if slots is None else list(slots)
    for slot in slots:
        if slot not in SIDE_TOPICS:
            raise BagError(f"unknown series {slot!r}; known: {', '.join(SIDE_TOPICS)}")
    with BagReader(path, allow_incomplete=allow_incomplete) as reader:
        counts = reader.counts
        notes: list[str] = []
        if not reader.complete:
            notes.append(f"{reader.mcap_path}: incomplete bag (recorder killed?): read up to the "
                         "last complete chunk")
        wanted: dict[str, tuple[str, str]] = {}
        for side in sides:
            for slot in slots:
                topic = f"/{side}/{SIDE_TOPICS[slot]}"
                if topic in counts:
                    wanted[topic] = (side, slot)
                else:
                    notes.append(f"topic {topic} is not in the bag")
        extra = [t for t in ("/relay/stats", "/clock") if relay and t in counts]
        if relay:
            notes.extend(f"topic {t} is not in the bag" for t in ("/relay/stats", "/clock")
                         if t not in counts)
        raw = _read(reader, list(wanted) + extra)
        bag_dir = reader.bag_dir
    session = Session(path=Path(path), bag_dir=bag_dir, counts=counts,
                      sides={s: SideData(s) for s in sides}, notes=notes)
    for topic, (side, slot) in wanted.items():
        setattr(session.sides[side], slot, _series(slot, topic, raw[topic], notes))
    if "/clock" in raw:
        session.clock_ns = np.array([_ns(m.clock) for _, m in raw["/clock"]], dtype=np.int64)
    if "/relay/stats" in raw:
        session.relay_stats = _relay(raw["/relay/stats"], notes)
    return session


def _series(slot: str, topic: str, msgs: list, notes: list[str]) -> dict:
    stamps = np.array([_ns(m.header.stamp) for _, m in msgs], dtype=np.int64)
    out: dict[str, Any] = {"stamp_ns": stamps, "log_ns": np.array([t for t, _ in msgs], dtype=np.int64)}
    if slot in _JOINT_STATE_FIELDS:
        for f in _JOINT_STATE_FIELDS[slot]:
            out[f] = _stack([list(getattr(m, f)) for _, m in msgs], topic, f, notes)
    elif slot == "estimate":
        for f in ESTIMATE_FIELDS:
            if f in ("nis",):
                out[f] = np.array([float(m.nis) for _, m in msgs])
            elif f in ("contact", "healthy"):
                out[f] = np.array([bool(getattr(m, f)) for _, m in msgs], dtype=bool)
            else:
                out[f] = _stack([list(getattr(m, f)) for _, m in msgs], topic, f, notes)
        out["estimator"] = str(msgs[0][1].estimator) if msgs else ""
        out["role"] = str(msgs[0][1].role) if msgs else ""
    else:  # packets
        out["seq"] = np.array([int(m.seq) for _, m in msgs], dtype=np.int64)
        out["send_ns"] = np.array([_ns(m.send_stamp) for _, m in msgs], dtype=np.int64)
        for f in _PACKET_FIELDS:
            out[f] = _stack([list(getattr(m, f)) for _, m in msgs], topic, f, notes)
    if not msgs:
        notes.append(f"topic {topic} has no message")
    return _sorted(out, topic, notes, repeats_ok=slot in ("inbound", "outbound"))


def _relay(msgs: list, notes: list[str]) -> dict[str, dict]:
    by_dir: dict[str, list] = {}
    for _, m in msgs:
        by_dir.setdefault(str(m.direction), []).append(m)
    out = {}
    for direction, ms in by_dir.items():
        s: dict[str, Any] = {"stamp_ns": np.array([_ns(m.header.stamp) for m in ms], dtype=np.int64)}
        for f in _RELAY_FIELDS:
            s[f] = np.array([getattr(m, f) for m in ms],
                            dtype=np.int64 if f in ("sent", "delivered", "dropped") else float)
        out[direction] = _sorted(s, f"/relay/stats ({direction})", notes)
    return out


def align(stamps: Sequence[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The stamps common to every series and, per series, the row index of each common stamp.

    Args:
        stamps: sorted int64 stamp arrays.

    Returns:
        ``(common, [index into stamps[0], index into stamps[1], ...])``; the first row of a
        repeated stamp is used.
    """
    common = stamps[0]
    for s in stamps[1:]:
        common = np.intersect1d(common, s)
    return common, [np.searchsorted(s, common, side="left") for s in stamps]


# --------------------------------------------------------------------------------------------
# the Estimate message as a dict (what the observer node publishes, without rclpy)
# --------------------------------------------------------------------------------------------


def estimate_to_dict(e, stamp_ns: int, *, estimator: str, role: str, frame_id: str = "") -> dict:
    """A core :class:`~eaob_teleop.estimation.base.Estimate` as an eaob_teleop_msgs/Estimate
    dict for :func:`~eaob_teleop.bag.write_timeseries_bag`, every field filled as the
    ``observer`` node fills its message (``external_torque_derivatives`` row-major, ``nis``
    float, ``contact``/``healthy`` bool)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    out: dict[str, Any] = {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id},
                           "estimator": estimator, "role": role}
    for f, attr in ESTIMATE_FIELDS.items():
        v = getattr(e, attr)
        if f == "nis":
            out[f] = float(v)
        elif f in ("contact", "healthy"):
            out[f] = bool(v)
        else:
            out[f] = np.asarray(v, dtype=float).ravel().tolist()
    return out


# --------------------------------------------------------------------------------------------
# scenario and estimator of a session
# --------------------------------------------------------------------------------------------


def _named(cfg: Scenario) -> Scenario:
    """A scenario loaded from a resolved copy (``scenario.yaml``) under its own name (the first
    line says ``# resolved scenario 'NAME'``), not the file stem."""
    if cfg.path is None or cfg.path.stem != "scenario":
        return cfg
    try:
        first = cfg.path.read_text(encoding="utf-8").split("\n", 1)[0]
    except OSError:
        return cfg
    m = _SCENARIO_NAME.match(first)
    return replace(cfg, name=m.group(1)) if m else cfg


def _node_params(doc: Any) -> dict | None:
    """The ``ros__parameters`` mappings of a ROS parameter file, by node name; None if ``doc``
    is not one."""
    if not isinstance(doc, dict) or not doc:
        return None
    out = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or "ros__parameters" not in body:
            return None
        out[str(node)] = body["ros__parameters"] or {}
    return out


def _pick_node(nodes: dict[str, dict], side: str, where: str) -> dict:
    """The observer entry of ``side`` in a parameter file: its ``role`` is ``side``, or its name
    is ``/<side>/observer``; a file with one entry is that entry."""
    for name, p in nodes.items():
        if p.get("role") == side or name.strip("/") in (f"{side}/observer", "**"):
            return dict(p)
    if len(nodes) == 1:
        return dict(next(iter(nodes.values())))
    raise ConfigError("", f"{where}: no observer entry for side {side!r} (nodes: {list(nodes)})")


def resolve_scenario(session: Session | str | os.PathLike, params: str | os.PathLike | None = None,
                     overrides: Iterable[str] = ()) -> tuple[Scenario | None, str]:
    """The scenario that produced the session (the truth: plant parameters, environment, dt).

    Order: the bag's ``scenario.yaml``; else ``params`` if it is a scenario file, with the
    ``overrides`` applied (the only description of the session there is); else None.

    Returns:
        ``(scenario or None, where it came from)``.

    Raises:
        ConfigError: a file that is there but does not load or validate.
    """
    bag_dir = session.bag_dir if isinstance(session, Session) else Path(session)
    if bag_dir.is_file():
        bag_dir = bag_dir.parent
    copy = bag_dir / SCENARIO_FILE
    if copy.is_file():
        return _named(load_scenario(copy)), str(copy)
    if params is not None:
        doc = load_yaml(Path(params))
        if _node_params(doc) is None:
            return _named(load_scenario(params, overrides=list(overrides))), str(params)
    return None, ""


@dataclass
class EstimatorSetup:
    """The estimator to run over a session, and where its configuration came from.

    Attributes:
        estimator: a fresh estimator (``step(y, tau, dt)``), reset.
        name: the metrics name ``<side>_<estimator.name>`` (DESIGN).
        kind: its kind (``ieaob``, ``nicosia``, ...).
        scenario: the scenario it came from (None for a scenario-free node parameter file).
        source: a one-line description (file, overrides).
        model: the robot model.
        estimates_theta, estimates_friction: whether theta / friction are estimator states.
    """

    estimator: Any
    name: str
    kind: str
    scenario: Scenario | None
    source: str
    model: Any
    estimates_theta: bool
    estimates_friction: bool


def _set_explicit(est, values: dict, where: str) -> None:
    """An observer parameter file's explicit Q / R / x0 / P0 on a scenario-built estimator, as
    the node applies them (Q, R at once; x0, P0 then a reset)."""
    if not values:
        return
    if not hasattr(est, "set_noise"):
        raise ConfigError(where, f"{', '.join(values)}: not parameters of the "
                                 f"{getattr(est, 'name', 'estimator')} estimator")
    try:
        if "Q" in values or "R" in values:
            est.set_noise(Q=values.get("Q"), R=values.get("R"))
        if "x0" in values or "P0" in values:
            est.set_initial(x0=values.get("x0"), P0=values.get("P0"))
    except (ValueError, TypeError) as exc:
        raise ConfigError(where, str(exc), has_value=False) from None
    est.reset()


def _from_node_params(p: dict, side: str, overrides: list[str], where: str) -> EstimatorSetup:
    """An observer node parameter entry -> the estimator the node builds from it."""
    from ..estimation.ieaob import IEAOB
    from ..models import make_model

    p = dict(p)
    for ov in overrides:                      # --set NAME=VALUE sets the node parameter NAME
        key, sep, text = ov.partition("=")
        if not sep or not key:
            raise ConfigError(ov, "expected key=value")
        p[key.strip()] = parse_value(text)
    scenario = p.get("scenario") or ""
    if scenario:
        scen_ov = [s for s in (p.get("scenario_overrides") or []) if s]
        cfg = _named(load_scenario(scenario, overrides=scen_ov))
        setup = _from_scenario(cfg, side, f"{where} (scenario {cfg.name}"
                               + (f", overrides {scen_ov}" if scen_ov else "") + ")")
        _set_explicit(setup.estimator, {k: p[k] for k in ("Q", "R", "x0", "P0") if k in p}, where)
        return setup
    try:
        model = make_model(p.get("model", "phantom_omni_3dof"))
        structure = {k: p[k] for k in ("order", "estimate_theta", "estimate_friction", "form",
                                       "theta", "vv", "vc") if k in p}
        est = IEAOB(model, **structure, **{k: p[k] for k in ("x0", "P0", "Q", "R") if k in p})
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(where, str(exc), has_value=False) from None
    L = est.layout
    return EstimatorSetup(est, f"{side}_{est.name}", "ieaob", None, where, model,
                          bool(L.estimate_theta), bool(L.estimate_friction))


def _from_scenario(cfg: Scenario, side: str, where: str) -> EstimatorSetup:
    from ..scenario import assemble

    if cfg.data.get("type") != "bilateral":
        raise ConfigError("type", f"{where}: a bilateral scenario is needed to re-estimate one "
                                  "side of a session", cfg.data.get("type"))
    model = cfg.build_model()
    try:
        est, kind, params = assemble.build_side_estimator(cfg, side, model)
    except ValueError as exc:
        raise ConfigError(f"estimators.{side}", str(exc), has_value=False) from None
    theta, friction = assemble.estimator_flags(kind, params, est)
    name = getattr(est, "name", None) or kind
    return EstimatorSetup(est, f"{side}_{name}", kind, cfg, where, model, theta, friction)


def resolve_estimator(session: Session | str | os.PathLike, side: str,
                      params: str | os.PathLike | None = None,
                      overrides: Iterable[str] = ()) -> EstimatorSetup:
    """The estimator of ``side`` to run over a session, built as the observer node builds it.

    - ``params`` a scenario file: its ``estimators.<side>`` with the ``overrides`` (``--set``,
      dotted scenario keys as ``eaob-scenario --set``) applied.
    - ``params`` an observer parameter file (config/nodes/observer_*.yaml, or a ``ros2 param
      dump``): the entry whose ``role`` is ``side`` (or named ``/<side>/observer``). With
      ``scenario`` set: that scenario (+ its ``scenario_overrides``), then its explicit
      ``Q``/``R``/``x0``/``P0`` on top, as the node does; without: the explicit parameters
      (model, order, estimate_theta, estimate_friction, form, theta, vv, vc, x0, P0, Q, R) build
      an IEAOB. Here ``overrides`` set node parameters (``--set Q=[...]``; for a scenario
      entry, ``--set scenario_overrides=[...]`` too).
    - no ``params``: the bag's scenario.yaml with the ``overrides``.

    Raises:
        ConfigError: nothing says which estimator (no scenario.yaml and no ``params``), a file
            that does not load, a bad override, a side without an estimator entry.
    """
    if side not in SIDES:
        raise ConfigError("--side", "expected master or slave", side)
    overrides = list(overrides)
    if params is not None:
        path = Path(params)
        doc = load_yaml(path)
        nodes = _node_params(doc)
        if nodes is not None:
            return _from_node_params(_pick_node(nodes, side, str(path)), side, overrides, str(path))
        cfg = _named(load_scenario(path, overrides=overrides))
        return _from_scenario(cfg, side, str(path) + (f" with {overrides}" if overrides else ""))
    bag_dir = session.bag_dir if isinstance(session, Session) else Path(session)
    copy = (bag_dir.parent if bag_dir.is_file() else bag_dir) / SCENARIO_FILE
    if not copy.is_file():
        raise ConfigError("--params", f"{copy} does not exist (a session recorded before "
                                      "run_all.sh saved its scenario): say which estimator with "
                                      "--params FILE (a scenario or an observer parameter file)")
    cfg = _named(load_scenario(copy, overrides=overrides))
    return _from_scenario(cfg, side, str(copy) + (f" with {overrides}" if overrides else ""))


def times_s(stamp_ns: np.ndarray, t0_ns: int = 0) -> np.ndarray:
    """Sample times (s) from stamps, relative to ``t0_ns``, on the offline runner's grid
    (``np.round(k dt, 12)``: in lockstep, stamps are k dt in integer ns and t0 is 0)."""
    return np.round((np.asarray(stamp_ns, dtype=np.int64) - int(t0_ns)) / 1e9, 12)


def truth_contact(cfg: Scenario | None, truth: dict, t: np.ndarray) -> tuple[np.ndarray, str]:
    """The slave's truth contact per sample and joint, (T, n) bool, and how it was found.

    With the scenario: its environment's own contact test on the recorded truth (q, qd), exactly
    as the offline runner records ``contact`` (``env.in_contact(t_k, q, qd)``). Without: a joint is
    in contact where the recorded T_e truth is non-zero (what a spring wall gives; a scenario
    with a time-driven torque and a threshold can differ).
    """
    q, qd = truth["position"], truth["velocity"]
    if cfg is not None and "environment" in cfg.data:
        from ..scenario import assemble

        model = cfg.build_model()
        env = assemble.build_external(cfg, "slave", model)
        out = np.array([env.in_contact(float(tk), qk, qdk)
                        for tk, qk, qdk in zip(t, q, qd)], dtype=bool).reshape(q.shape)
        return out, "scenario environment on the recorded truth (as the offline runner)"
    return truth["effort"] != 0.0, "recorded T_e truth != 0 (no scenario)"
