"""Safety shared by the nodes (no rclpy): bad input is rejected and counted, never passed on.

The device is the last line of defence: nothing a message says may switch it off, and no value a
message carries reaches a law or a plant unchecked. Four pieces:

- :class:`InputGate` checks time-stamped samples (observer and controller inputs): sizes,
  finite entries, physical bounds (:class:`PhysicalBounds`), the stamp against the receiving
  node's clock in both directions (older than ``max_age_s`` is stale, newer than ``now +
  future_tolerance_s`` is rejected), order (strictly newer than the last accepted) and gaps.
  A rejected stamp is never remembered, so the newest-seen stamp never moves past the node's
  clock plus the tolerance: no message can lock a gate for longer than that tolerance.
- :class:`PacketGate` does the same for teleoperation packets, whose sequence numbers carry a
  per-start session epoch (:func:`make_seq`): a restarted peer is recognized and accepted at
  once, a wild sequence number from a stranger is rejected and cannot lock out the real sender.
- :class:`DeviceSafety` (with :class:`TorqueLimiter`, :class:`Watchdog`,
  :class:`HardwareLimits`) is the ``device`` node's core: torque limits bounded by hardware
  maxima, a command watchdog on the device's own clock, a latched e-stop that always emits
  zero torque, and a slew-limited hand-back from the device's safe torque to the controller's.
- :class:`PhysicalBounds`: the intervals every position, velocity, acceleration and torque field
  must lie in (joint range plus a margin, stated maxima), from the model.

Counters say why each rejection happened (``Rejections``); the nodes publish them on /diagnostics,
with the last reason (field, index, value).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["InputGate", "Rejections", "PhysicalBounds", "BOUND_DEFAULTS", "PacketGate", "make_seq", "split_seq",
           "session_epoch", "SEQ_COUNTER_BITS", "MAX_EPOCH", "check_fields", "prepare_bounds", "stamp_problem",
           "HardwareLimits",
           "TorqueLimiter", "Watchdog", "DeviceSafety", "SafetyCounts", "STAMP_DEFAULTS", "PERIOD_WINDOW"]

#: defaults of the stamp checks against the node clock (s): a few control periods at 1 kHz
STAMP_DEFAULTS = {"future_tolerance_s": 0.005}


@dataclass
class Rejections:
    """Counts of rejected samples by reason, and the last reason in words."""

    size: int = 0
    non_finite: int = 0
    bound: int = 0
    out_of_order: int = 0
    gap: int = 0
    future: int = 0
    stale: int = 0
    last_reason: str = ""

    @property
    def total(self) -> int:
        return (self.size + self.non_finite + self.bound + self.out_of_order + self.gap
                + self.future + self.stale)

    def as_dict(self) -> dict[str, int]:
        return {"rejected_size": self.size, "rejected_non_finite": self.non_finite,
                "rejected_bound": self.bound, "rejected_out_of_order": self.out_of_order,
                "rejected_gap": self.gap, "rejected_future": self.future,
                "rejected_stale": self.stale}


def prepare_bounds(sizes: dict[str, int], bounds: dict) -> dict[str, tuple[list, list]]:
    """``bounds`` (per field ``(lo, hi)``, scalars or arrays) as per-index float lists of each
    field's size: what :func:`check_fields` reads (plain floats: a 1 kHz gate must not pay for
    numpy on a handful of numbers). Fields without a size in ``sizes`` are dropped."""
    out = {}
    for name, (lo, hi) in bounds.items():
        n = sizes.get(name)
        if n is None:
            continue
        out[name] = (np.broadcast_to(np.asarray(lo, dtype=float), (n,)).tolist(),
                     np.broadcast_to(np.asarray(hi, dtype=float), (n,)).tolist())
    return out


def check_fields(sizes: dict[str, int], bounds: dict, fields: dict) -> tuple[str, str] | None:
    """``(kind, reason)`` of the first problem of ``fields`` or None.

    kind is ``"size"`` (a field missing or of the wrong length), ``"non_finite"`` or ``"bound"``
    (an entry outside ``bounds[name] = (lo, hi)``, per-index lists from :func:`prepare_bounds`);
    the reason names the field, the index and the value.
    """
    for name, n in sizes.items():
        v = fields.get(name)
        if v is None or len(v) != n:
            got = "none" if v is None else f"{len(v)} values"
            return "size", f"{name}: expected {n} values, got {got}"
    isfinite = math.isfinite
    for name in sizes:
        v = fields[name]
        b = bounds.get(name)
        if b is None:
            for i, x in enumerate(v):
                if not isfinite(x):
                    return "non_finite", f"{name}[{i}] = {x!r} is not finite"
            continue
        lo, hi = b
        for i, x in enumerate(v):
            if not lo[i] <= x <= hi[i]:          # NaN fails both comparisons
                if not isfinite(x):
                    return "non_finite", f"{name}[{i}] = {x!r} is not finite"
                return "bound", f"{name}[{i}] = {float(x)!r} outside [{lo[i]:g}, {hi[i]:g}]"
    return None


def stamp_problem(stamp_ns: int, now_ns: int | None, future_tol_ns: int | None,
                  max_age_ns: int | None) -> tuple[str, str] | None:
    """``("future" | "stale", reason)`` of a stamp against the clock ``now_ns`` (None: not
    checked): later than ``now + future_tol_ns`` or older than ``now - max_age_ns`` (a None
    limit: that side not checked), or None."""
    if now_ns is None:
        return None
    if future_tol_ns is not None and stamp_ns > now_ns + future_tol_ns:
        return "future", (f"stamp {stamp_ns * 1e-9:.9f} s is {(stamp_ns - now_ns) * 1e-9:.6g} s "
                          f"ahead of the clock (tolerance {future_tol_ns * 1e-9:g} s)")
    if max_age_ns is not None and now_ns - stamp_ns > max_age_ns:
        return "stale", (f"stamp {stamp_ns * 1e-9:.9f} s is {(now_ns - stamp_ns) * 1e-9:.6g} s "
                         f"old (max age {max_age_ns * 1e-9:g} s)")
    return None


def _ns_or_none(seconds: float | None) -> int | None:
    if seconds is None or not math.isfinite(seconds):
        return None
    return int(round(float(seconds) * 1e9))


@dataclass
class InputGate:
    """Accept or reject time-stamped vector samples.

    Args:
        sizes: expected length per field name, e.g. ``{"position": 3, "effort": 3}``.
        max_gap_s: largest accepted interval since the last accepted sample (s); a larger one is
            rejected and resets the stream (the next sample is treated as the first).
        bounds: per field ``(lo, hi)`` (scalars or arrays of the field's length) every entry
            must lie in; fields without an entry are only size- and finiteness-checked.
        future_tolerance_s: with a clock (``check(..., now_ns=...)``), a stamp later than
            ``now + future_tolerance_s`` is rejected (``future``); None: not checked.
        max_age_s: with a clock, a stamp older than ``now - max_age_s`` is rejected (``stale``);
            None: not checked.
    """

    sizes: dict[str, int]
    max_gap_s: float = 0.1
    bounds: dict = field(default_factory=dict)
    future_tolerance_s: float | None = None
    max_age_s: float | None = None
    rejected: Rejections = field(default_factory=Rejections)
    accepted: int = 0
    last_stamp_ns: int | None = None

    def __post_init__(self) -> None:
        self._bounds = prepare_bounds(self.sizes, self.bounds)
        self._tol_ns = _ns_or_none(self.future_tolerance_s)
        self._age_ns = _ns_or_none(self.max_age_s)

    def _reject(self, kind: str, reason: str) -> tuple[bool, None]:
        setattr(self.rejected, kind, getattr(self.rejected, kind) + 1)
        self.rejected.last_reason = f"{kind}: {reason}"
        return False, None

    def check(self, stamp_ns: int, now_ns: int | None = None, **fields) -> tuple[bool, float | None]:
        """Return (accepted, dt since the last accepted sample or None for the first).

        ``now_ns`` is the receiving node's clock (ns, the same time base as the stamps); without
        it the stamp is only checked against the last accepted one.
        """
        problem = check_fields(self.sizes, self._bounds, fields)
        if problem is not None:
            return self._reject(*problem)
        problem = stamp_problem(stamp_ns, now_ns, self._tol_ns, self._age_ns)
        if problem is not None:
            return self._reject(*problem)
        if self.last_stamp_ns is not None:
            if stamp_ns <= self.last_stamp_ns:
                return self._reject("out_of_order", f"stamp {stamp_ns} ns not newer than the last "
                                                    f"accepted {self.last_stamp_ns} ns")
            dt = (stamp_ns - self.last_stamp_ns) * 1e-9
            if dt > self.max_gap_s:
                self.last_stamp_ns = None
                return self._reject("gap", f"{dt:.6g} s since the last sample > max_gap_s "
                                           f"{self.max_gap_s:g}")
        else:
            dt = None
        self.last_stamp_ns = stamp_ns
        self.accepted += 1
        return True, dt

    def reset(self) -> None:
        self.last_stamp_ns = None


def as_array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)


# ---------------------------------------------------------------------------------------------
# physical bounds of the values on the graph
# ---------------------------------------------------------------------------------------------

#: defaults of :meth:`PhysicalBounds.for_model` (rad, rad/s, rad/s^2, N m); measured maxima of
#: every bilateral scenario here are far inside them (docs/NOTES.md, 2026-12-17)
BOUND_DEFAULTS = {"position_margin": 1.0, "max_velocity": 50.0, "max_acceleration": 1.0e5,
                  "max_torque": 20.0}
#: |theta_i| of an estimate may not exceed this many times the model's largest nominal |theta|
THETA_FACTOR = 100.0


@dataclass(frozen=True)
class PhysicalBounds:
    """Intervals per joint for the fields that reach a law or a plant.

    Attributes:
        q_lo, q_hi: position range (rad): the model's joint range widened by a margin.
        qd_max, qdd_max: |velocity| and |acceleration| maxima.
        tau_max: |torque| maximum for every torque field (external, friction, commanded), and
            for the friction coefficients (Coulomb in N m, viscous in N m s/rad).
        theta_max: |theta_i| maximum of an inertial-parameter estimate: :data:`THETA_FACTOR`
            times the model's largest nominal |theta|.
    """

    q_lo: np.ndarray
    q_hi: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray
    tau_max: np.ndarray
    theta_max: float = math.inf

    @classmethod
    def for_model(cls, model, *, position_margin: float | None = None,
                  max_velocity: float | None = None, max_acceleration: float | None = None,
                  max_torque=None) -> "PhysicalBounds":
        """Bounds from ``model.joint_limits()`` plus ``position_margin`` and the stated maxima
        (:data:`BOUND_DEFAULTS` for each one not given); each must be finite and > 0."""
        d = dict(BOUND_DEFAULTS)
        for k, v in (("position_margin", position_margin), ("max_velocity", max_velocity),
                     ("max_acceleration", max_acceleration), ("max_torque", max_torque)):
            if v is not None:
                d[k] = v
        n = int(model.n)
        vals = {}
        for k, v in d.items():
            arr = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
                raise ValueError(f"{k}: expected finite values > 0, got {arr.tolist()!r}")
            vals[k] = arr
        lo, hi = (np.asarray(x, dtype=float) for x in model.joint_limits())
        m = vals["position_margin"]
        nominal = np.abs(np.asarray(getattr(model, "theta_nominal", []), dtype=float))
        theta_max = THETA_FACTOR * float(nominal.max()) if nominal.size and nominal.max() > 0 else math.inf
        return cls(lo - m, hi + m, vals["max_velocity"], vals["max_acceleration"], vals["max_torque"],
                   theta_max)

    def interval(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` of ``"position"``, ``"velocity"``, ``"acceleration"``, ``"torque"`` or
        ``"theta"``."""
        if kind == "position":
            return self.q_lo, self.q_hi
        if kind == "theta":
            return -self.theta_max, self.theta_max
        m = {"velocity": self.qd_max, "acceleration": self.qdd_max, "torque": self.tau_max}[kind]
        return -m, m

    def fields(self, kinds: dict[str, str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{field: (lo, hi)}`` for ``{field: kind}`` (an :class:`InputGate`'s ``bounds``)."""
        return {name: self.interval(kind) for name, kind in kinds.items()}


# ---------------------------------------------------------------------------------------------
# teleoperation packets: sequence numbers with a session epoch
# ---------------------------------------------------------------------------------------------

#: a packet's ``seq`` is ``epoch << SEQ_COUNTER_BITS | counter``
SEQ_COUNTER_BITS = 32
_COUNTER_MASK = (1 << SEQ_COUNTER_BITS) - 1
#: epochs are below 2**31, so every seq fits an int64 (the analysis tools' type)
MAX_EPOCH = (1 << 31) - 1


def session_epoch(now_ns: int) -> int:
    """The epoch of a sender whose first packet is stamped ``now_ns``: that time in ms, modulo
    :data:`MAX_EPOCH` + 1. A graph in lockstep starts at sim time 0, so its epoch is 0 and its
    sequence numbers are the plain counters 0, 1, 2, ... of the offline runner; a controller
    restarted later gets the epoch of its first sample's time."""
    return int(now_ns // 1_000_000) % (MAX_EPOCH + 1)


def make_seq(epoch: int, counter: int) -> int:
    """``seq`` of the ``counter``-th packet of the session ``epoch``."""
    return (int(epoch) << SEQ_COUNTER_BITS) | (int(counter) & _COUNTER_MASK)


def split_seq(seq: int) -> tuple[int, int]:
    """``(epoch, counter)`` of a ``seq``."""
    seq = int(seq)
    return seq >> SEQ_COUNTER_BITS, seq & _COUNTER_MASK


class PacketGate:
    """Accept or reject the other side's teleoperation packets (no rclpy).

    A packet is accepted if every field has the expected size, is finite and inside its bounds,
    its send stamp is not ahead of the receiver's clock by more than ``future_tolerance_s`` nor
    older than ``max_age_s``, the stamp is newer than the last accepted packet's, its epoch is a
    valid one (< 2**31), and within one epoch its counter has not jumped further ahead than the
    stamps allow (``2 + 2 * ceil(dstamp / period)``). A packet of another epoch (or whose counter
    went back, e.g. two starts in the same millisecond) with a newer stamp is a new session of the
    sender (a restart): accepted at once and counted in ``sessions``. Since a rejected packet is never remembered and no accepted stamp is
    later than the clock plus the tolerance, no packet can lock the real sender out for longer
    than the tolerance.

    Args:
        sizes, bounds: as :class:`InputGate`.
        period_s: the sender's control period (s), for the counter-jump bound.
        future_tolerance_s, max_age_s: as :class:`InputGate` (None: not checked).
    """

    def __init__(self, sizes: dict[str, int], bounds: dict | None = None, *, period_s: float,
                 future_tolerance_s: float | None = STAMP_DEFAULTS["future_tolerance_s"],
                 max_age_s: float | None = None) -> None:
        self.sizes = dict(sizes)
        self.bounds = prepare_bounds(self.sizes, dict(bounds or {}))
        self.period_ns = max(1, int(round(float(period_s) * 1e9)))
        self.future_tolerance_s = future_tolerance_s
        self.max_age_s = max_age_s
        self._tol_ns, self._age_ns = _ns_or_none(future_tolerance_s), _ns_or_none(max_age_s)
        self.rejected = Rejections()
        self.rejected_seq = 0
        self.accepted = 0
        self.sessions = 0
        self.epoch: int | None = None
        self.counter: int | None = None
        self.last_send_ns: int | None = None

    def _reject(self, kind: str, reason: str) -> bool:
        if kind == "seq":
            self.rejected_seq += 1
        else:
            setattr(self.rejected, kind, getattr(self.rejected, kind) + 1)
        self.rejected.last_reason = f"{kind}: {reason}"
        return False

    @property
    def rejected_total(self) -> int:
        return self.rejected.total + self.rejected_seq

    def counts(self) -> dict[str, int]:
        return {"packets_accepted": self.accepted, "packet_sessions": self.sessions,
                "packets_rejected_seq": self.rejected_seq,
                **{f"packets_{k}": v for k, v in self.rejected.as_dict().items()}}

    def check(self, now_ns: int | None, seq: int, send_ns: int, **fields) -> bool:
        """True if the packet is accepted (and becomes the newest one)."""
        problem = check_fields(self.sizes, self.bounds, fields)
        if problem is not None:
            return self._reject(*problem)
        problem = stamp_problem(send_ns, now_ns, self._tol_ns, self._age_ns)
        if problem is not None:
            return self._reject(*problem)
        epoch, counter = split_seq(seq)
        if epoch > MAX_EPOCH:
            return self._reject("seq", f"seq {seq} has no valid epoch ({epoch} > {MAX_EPOCH})")
        new_session = False
        if self.last_send_ns is not None:
            if send_ns <= self.last_send_ns:
                return self._reject("out_of_order", f"send stamp {send_ns} ns not newer than the "
                                                    f"last accepted {self.last_send_ns} ns")
            if epoch == self.epoch and counter > self.counter:
                allowed = 2 + 2 * -(-(send_ns - self.last_send_ns) // self.period_ns)
                if counter - self.counter > allowed:
                    return self._reject("seq", f"seq counter jumped by {counter - self.counter} "
                                               f"(at most {allowed} for the stamps)")
            else:
                new_session = True       # another epoch, or the counter restarted: a restart
        if new_session:
            self.sessions += 1
        self.epoch, self.counter, self.last_send_ns = epoch, counter, send_ns
        self.accepted += 1
        return True

    def reset(self) -> None:
        """Forget the last packet (the next accepted one starts a new session silently)."""
        self.epoch = self.counter = self.last_send_ns = None


# ---------------------------------------------------------------------------------------------
# device safety: torque limits, watchdog, e-stop (the ``device`` node's core)
# ---------------------------------------------------------------------------------------------


class TorqueLimiter:
    """Per-joint saturation ``tau_i <- clip(tau_i, -limit_i, limit_i)``; counts clipped samples.

    Args:
        limits: per-joint limit (n,) in N m, each > 0 (``inf`` = no limit on that joint).

    Attributes:
        clipped: number of samples in which at least one joint was saturated.
    """

    def __init__(self, limits) -> None:
        arr = np.asarray(limits, dtype=float).ravel()
        if arr.size == 0 or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
            raise ValueError(f"torque_limits: expected positive values (inf = none), got {arr.tolist()!r}")
        self.limits = arr
        self.n = int(arr.size)
        self.clipped = 0

    def __call__(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        out = np.clip(tau, -self.limits, self.limits)
        if np.any(out != tau):
            self.clipped += 1
        return out


#: time comparisons tolerate float rounding of stamps (ns -> s) up to this (s)
_EPS_S = 1e-9


class Watchdog:
    """No command for more than ``timeout_s`` -> tripped.

    Time is the caller's clock (the device node: its own node clock at each arrival, never a
    message stamp, so no stamp can stop it). Before :meth:`arm` or the first :meth:`command` it
    is idle (never tripped). An age of exactly ``timeout_s`` (within 1 ns, the rounding of
    stamps) is not yet a trip: the device arms it with its first encoder sample, so a
    controller that never starts trips it ``timeout_s`` later. ``trips`` counts the transitions
    into the tripped state; a new command clears it.

    Args:
        timeout_s: largest accepted age of the last command (s), > 0.
    """

    def __init__(self, timeout_s: float) -> None:
        timeout_s = float(timeout_s)
        if not math.isfinite(timeout_s) or timeout_s <= 0.0:
            raise ValueError(f"watchdog_timeout_s: expected a finite value > 0, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self.last: float | None = None
        self.trips = 0
        self._tripped = False

    def reset(self) -> None:
        """Back to idle (not armed, not tripped); the trip count is kept."""
        self.last = None
        self._tripped = False

    def arm(self, t: float) -> None:
        """Start counting from ``t`` if no command was seen yet."""
        if self.last is None:
            self.last = float(t)

    def trip(self) -> None:
        """Trip now, whatever the age of the last command (the controller's answer arrived too
        late to be applied); the next valid command clears it."""
        if not self._tripped:
            self.trips += 1
        self._tripped = True

    def command(self, t: float) -> None:
        """A (valid) command at time ``t``; clears a trip."""
        self.last = float(t) if self.last is None else max(self.last, float(t))
        self._tripped = False

    @property
    def is_tripped(self) -> bool:
        """The state after the last :meth:`tripped` / :meth:`command` call."""
        return self._tripped

    def tripped(self, t: float) -> bool:
        """True if more than ``timeout_s`` passed since the last command (or the arming)."""
        if self.last is None:
            return False
        if float(t) - self.last > self.timeout_s + _EPS_S:
            if not self._tripped:
                self.trips += 1
            self._tripped = True
        return self._tripped


@dataclass(frozen=True)
class HardwareLimits:
    """The device's hardware maxima: what no run-time setting may exceed (read-only at run time).

    Attributes:
        max_torque: per joint (N m), finite, > 0: ``torque_limits`` must stay <= it.
        max_damping: per joint (N m s/rad), finite, >= 0: ``damping`` must stay <= it.
        max_watchdog_timeout_s: ``watchdog_timeout_s`` must stay <= it (finite, > 0).
        position_lo, position_hi: the encoder's physical range (rad) plus a margin; a sample
            outside it is rejected as a sensor fault.
    """

    max_torque: np.ndarray
    max_damping: np.ndarray
    max_watchdog_timeout_s: float
    position_lo: np.ndarray
    position_hi: np.ndarray

    @classmethod
    def make(cls, n: int, max_torque, max_damping, max_watchdog_timeout_s: float,
             position_lo=-2 * math.pi, position_hi=2 * math.pi) -> "HardwareLimits":
        t = _per_joint("max_torque_limits", max_torque, n)
        if not np.all(np.isfinite(t)) or np.any(t <= 0.0):
            raise ValueError(f"max_torque_limits: expected finite values > 0, got {t.tolist()!r}")
        b = _per_joint("max_damping", max_damping, n)
        if not np.all(np.isfinite(b)) or np.any(b < 0.0):
            raise ValueError(f"max_damping: expected finite values >= 0, got {b.tolist()!r}")
        w = float(max_watchdog_timeout_s)
        if not math.isfinite(w) or w <= 0.0:
            raise ValueError(f"max_watchdog_timeout_s: expected a finite value > 0, got {w!r}")
        lo, hi = _per_joint("position_lower", position_lo, n), _per_joint("position_upper", position_hi, n)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ValueError(f"position range: expected finite lower < upper, got {lo.tolist()!r}, "
                             f"{hi.tolist()!r}")
        return cls(t, b, w, lo, hi)


@dataclass
class SafetyCounts:
    """What :class:`DeviceSafety` rejected, clipped, tripped, blocked (for /diagnostics)."""

    commands_accepted: int = 0
    commands_rejected_size: int = 0
    commands_rejected_non_finite: int = 0
    commands_rejected_bound: int = 0
    commands_rejected_out_of_order: int = 0
    commands_rejected_future: int = 0
    commands_rejected_stale: int = 0
    commands_blocked_estop: int = 0
    #: stale commands newer than the last accepted one: each tripped the watchdog at once
    commands_absent: int = 0
    encoder_rejected: int = 0
    encoder_rejected_future: int = 0
    encoder_rejected_stale: int = 0
    encoder_rejected_bound: int = 0
    #: stale encoder samples that got a zero torque (the watchdog had timed out: a starved chain)
    stale_safe_outputs: int = 0
    clipped: int = 0
    slewed: int = 0
    watchdog_trips: int = 0
    estops: int = 0
    outputs: int = 0
    safe_outputs: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


#: encoder intervals the device's control-period estimate is the minimum of (samples)
PERIOD_WINDOW = 64


class DeviceSafety:
    """The safety layer between a controller's torque command and the device (no rclpy).

    Inputs carry a stamp ``t`` (s, the sample they belong to) and arrive at the device's own clock
    ``now`` (s; the node clock; ``now`` omitted = ``t``, for offline use). Per device:

    - Commands of the wrong size, with NaN/inf entries, beyond the hardware maximum torque, with
      a stamp ahead of ``now`` by more than ``future_tolerance_s`` or older than
      ``max_command_age_s``, or not newer than the last accepted one are rejected and counted;
      accepted ones are limited per joint (:class:`TorqueLimiter`) and passed on. A stale command
      newer than the last accepted one is the controller's next answer, arriving too late to be
      applied: it counts as absent (``commands_absent``) and the watchdog trips at once
      (:meth:`Watchdog.trip`), so the safe torque is applied from the next encoder sample on
      instead of the last command being held for the watchdog's timeout, and the next valid
      command is handed back slew-limited. A controller that falls behind (a loaded host: a
      command older than a few control periods is a delayed feedback that destabilises the
      damping loop) thus degrades to the safe torque and back, sample by sample. While the
      controller keeps up, its last accepted stamp is within a period of the clock, so no
      stale stamp is newer than it: a stranger's old-stamped message cannot trip the device.
      Every other rejection (size, NaN/inf, beyond the maximum, future, repeated stamp) is only
      ignored, since anyone can send it (a stranger, a clock fault, a replay): it cannot
      interrupt the genuine commands; a controller that sends nothing usable meets the
      watchdog's timeout.
    - Encoder samples of the wrong size, non-finite, outside the hardware position range, ahead
      of ``now`` or older than ``max_sample_age_s``, or not newer than the last are rejected.
    - Watchdog (:class:`Watchdog`, time = ``now`` at arrival, never a stamp): if no valid
      command arrived for ``watchdog_timeout_s``, the device outputs zero command torque plus
      damping, ``tau = -B qd`` (limited), at every encoder sample until a valid command arrives.
      ``qd`` is the backward finite difference of the last two accepted encoder samples,
      ``qd_k = (y_k - y_{k-1}) / (t_k - t_{k-1})``, kept inside the device (zero until two
      samples were seen); deliberately simple, unfiltered and independent of any observer.
    - Hand-back: the first outputs after the device's own safe torque (a watchdog trip, a
      cleared e-stop) are slew-limited towards the controller's command, at most
      ``torque_limits / resume_ramp_s`` per second per joint, until they meet it, so a restarted
      controller (or observer) cannot step the torque.
    - E-stop: :meth:`estop` latches zero torque; it returns the zero torque to send at once, and
      every following encoder sample (accepted or not) gets a zero torque, whatever state the
      gates are in. Commands are blocked (counted). Only :meth:`clear_estop` releases it; after
      a clear the watchdog is re-armed, so stale controllers still get caught.
    - Run-time limits (:meth:`set_torque_limits`, :meth:`set_damping`,
      :meth:`set_watchdog_timeout`) are refused beyond the :class:`HardwareLimits`.
    - ``ready``: True once an encoder sample was accepted and no e-stop is latched.

    One output per sample stamp: a torque is emitted either for a command (stamped as the
    command) or, while blocked, for an encoder sample (stamped as the sample), never twice for
    the same stamp (:attr:`last_out_t`) except under e-stop, where every encoder message gets
    its zero (a second zero for a stamp is harmless: the lockstep simulator counts it as a
    duplicate); a valid command for an already-served stamp still feeds the watchdog (the
    controller is alive) but emits nothing. ``applied`` is the last torque
    emitted: the device reports it as the effort of the next encoder sample.

    Args:
        n: number of joints.
        limits: per-joint torque limits (N m), scalar or (n,).
        watchdog_timeout_s: command timeout (s).
        damping: B, scalar or (n,), N m s / rad, >= 0.
        hardware: the hardware maxima; None (offline use): no torque maximum, the given damping
            and timeout are the maxima, the position range is +/- 2 pi.
        future_tolerance_s, max_command_age_s, max_sample_age_s: the stamp checks (None: off).
        command_age_periods: with ``max_command_age_s`` None, a command older than this many
            control periods is stale, the period being the smallest stamp interval of two
            consecutive accepted encoder samples among the last :data:`PERIOD_WINDOW` (a faster
            sample than the period cannot come; a slow or skipping stream only has longer
            intervals; one odd stamp is forgotten after the window), so "a few control periods"
            holds at any rate; no check before the second sample. None: off.
        resume_ramp_s: time for the hand-back slew to cross a full torque limit (s, > 0).
    """

    def __init__(self, n: int, limits, watchdog_timeout_s: float, damping=0.0, *,
                 hardware: HardwareLimits | None = None,
                 future_tolerance_s: float | None = STAMP_DEFAULTS["future_tolerance_s"],
                 max_command_age_s: float | None = None, max_sample_age_s: float | None = None,
                 command_age_periods: float | None = None,
                 resume_ramp_s: float = 0.5) -> None:
        self.n = int(n)
        if self.n < 1:
            raise ValueError(f"n: expected >= 1 joint, got {n!r}")
        lim = _per_joint("torque_limits", limits, self.n)
        B = _per_joint("damping", damping, self.n)
        if hardware is None:
            hw_t = np.full(self.n, np.finfo(float).max)       # no maximum: limits only clip
            hardware = HardwareLimits.make(self.n, hw_t, np.where(np.isfinite(B) & (B >= 0), B, 0.0),
                                           watchdog_timeout_s if math.isfinite(float(watchdog_timeout_s))
                                           and float(watchdog_timeout_s) > 0 else 1.0)
        self.hardware = hardware
        self.limiter = TorqueLimiter(lim)
        self._check_torque_limits(lim)
        self.watchdog = Watchdog(watchdog_timeout_s)
        self._check_watchdog(float(watchdog_timeout_s))
        self._check_damping(B)
        self.B = B
        ramp = float(resume_ramp_s)
        if not math.isfinite(ramp) or ramp <= 0.0:
            raise ValueError(f"resume_ramp_s: expected a finite value > 0, got {ramp!r}")
        self.resume_ramp_s = ramp
        self.future_tolerance_s = future_tolerance_s
        self.max_command_age_s = max_command_age_s
        self.max_sample_age_s = max_sample_age_s
        self._tol_ns = _ns_or_none(future_tolerance_s)
        self._cmd_age_ns = _ns_or_none(max_command_age_s)
        if command_age_periods is not None:
            command_age_periods = float(command_age_periods)
            if not math.isfinite(command_age_periods) or command_age_periods <= 0.0:
                raise ValueError(f"command_age_periods: expected a finite value > 0, got "
                                 f"{command_age_periods!r}")
        self.command_age_periods = command_age_periods if max_command_age_s is None else None
        self.period_s: float | None = None      # the smallest of the last PERIOD_WINDOW intervals
        self._intervals: deque[float] = deque(maxlen=PERIOD_WINDOW)
        self._sample_age_ns = _ns_or_none(max_sample_age_s)
        self._pos_lo = hardware.position_lo.tolist()
        self._pos_hi = hardware.position_hi.tolist()
        self._max_torque = hardware.max_torque.tolist()
        self.counts = SafetyCounts()
        self.estopped = False
        self.applied = np.zeros(self.n)
        self.last_out_t: float | None = None
        self.qd = np.zeros(self.n)
        self.last_reason = ""
        self._y: np.ndarray | None = None
        self._t_y: float | None = None
        self._last_cmd_t: float | None = None
        self._resuming = False
        self._was_blocked = False

    # --- run-time limits, bounded by the hardware ------------------------------------------
    def _check_torque_limits(self, lim: np.ndarray) -> None:
        if lim.shape != (self.n,) or np.any(np.isnan(lim)) or np.any(lim <= 0.0):
            raise ValueError(f"torque_limits: expected {self.n} values > 0, got {lim.tolist()!r}")
        over = lim > self.hardware.max_torque
        if over.any():
            raise ValueError(f"torque_limits: {lim.tolist()!r} exceeds the hardware maximum "
                             f"{self.hardware.max_torque.tolist()!r} (max_torque_limits)")

    def _check_damping(self, B: np.ndarray) -> None:
        if B.shape != (self.n,) or not np.all(np.isfinite(B)) or np.any(B < 0):
            raise ValueError(f"damping: expected finite values >= 0, got {B.tolist()!r}")
        if np.any(B > self.hardware.max_damping):
            raise ValueError(f"damping: {B.tolist()!r} exceeds the hardware maximum "
                             f"{self.hardware.max_damping.tolist()!r} (max_damping)")

    def _check_watchdog(self, timeout_s: float) -> None:
        if not math.isfinite(timeout_s) or timeout_s <= 0.0:
            raise ValueError(f"watchdog_timeout_s: expected a finite value > 0, got {timeout_s!r}")
        if timeout_s > self.hardware.max_watchdog_timeout_s:
            raise ValueError(f"watchdog_timeout_s: {timeout_s!r} exceeds the hardware maximum "
                             f"{self.hardware.max_watchdog_timeout_s!r} (max_watchdog_timeout_s)")

    def limits_problem(self, name: str, value) -> str | None:
        """Why ``name`` (torque_limits, damping, watchdog_timeout_s) cannot take ``value``."""
        try:
            if name == "torque_limits":
                self._check_torque_limits(_per_joint(name, value, self.n))
            elif name == "damping":
                self._check_damping(_per_joint(name, value, self.n))
            elif name == "watchdog_timeout_s":
                self._check_watchdog(float(value))
        except (ValueError, TypeError) as exc:
            return str(exc)
        return None

    def set_torque_limits(self, value) -> None:
        lim = _per_joint("torque_limits", value, self.n)
        self._check_torque_limits(lim)
        clipped = self.limiter.clipped
        self.limiter = TorqueLimiter(lim)
        self.limiter.clipped = clipped

    def set_damping(self, value) -> None:
        B = _per_joint("damping", value, self.n)
        self._check_damping(B)
        self.B = B

    def set_watchdog_timeout(self, value: float) -> None:
        self._check_watchdog(float(value))
        self.watchdog.timeout_s = float(value)

    # --- state ----------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self._y is not None and not self.estopped

    @property
    def resuming(self) -> bool:
        """True while the hand-back slew limits the output."""
        return self._resuming

    def blocked(self, now: float) -> bool:
        """True if commands do not reach the device at time ``now`` (e-stop or watchdog)."""
        tripped = self.watchdog.tripped(now)
        self.counts.watchdog_trips = self.watchdog.trips
        return self.estopped or tripped

    def estop(self, now: float | None = None) -> tuple[float, np.ndarray]:
        """Latch zero torque (until :meth:`clear_estop`).

        Returns:
            ``(t, zeros)`` to send now: stamped as the last encoder sample if that sample's
            output has not been sent yet, else ``now`` (or the last output's stamp); a zero
            torque is always sent at once, whatever the gates saw.
        """
        if not self.estopped:
            self.counts.estops += 1
        self.estopped = True
        if self._t_y is not None and (self.last_out_t is None or self.last_out_t < self._t_y):
            t = self._t_y
        elif now is not None:
            t = float(now)
        else:
            t = self.last_out_t if self.last_out_t is not None else 0.0
        return t, self._emit(t, np.zeros(self.n), safe=True)

    def clear_estop(self, now: float | None = None) -> None:
        """Release the e-stop; the watchdog restarts from ``now`` (or from the last sample), and
        the next command is handed back slew-limited from the zero torque."""
        if self.estopped:
            self._resuming = True
        self.estopped = False
        t0 = now if now is not None else self._t_y
        if t0 is not None:
            self.watchdog.reset()
            self.watchdog.arm(t0)

    def _emit(self, t: float, tau: np.ndarray, *, safe: bool = False) -> np.ndarray:
        n_clip = self.limiter.clipped
        out = self.limiter(tau)
        self.counts.clipped += self.limiter.clipped - n_clip
        self.applied = out
        self.last_out_t = t
        self.counts.outputs += 1
        if safe:
            self.counts.safe_outputs += 1
        return out

    def _fail(self, counter: str, reason: str) -> None:
        setattr(self.counts, counter, getattr(self.counts, counter) + 1)
        self.last_reason = reason

    # --- inputs ---------------------------------------------------------------------------
    def encoder(self, t: float, position, now: float | None = None) -> tuple[bool, np.ndarray | None]:
        """An encoder sample stamped ``t`` (s) arriving at ``now`` (s).

        Returns:
            (accepted, torque): ``torque`` is what to send to the device now if commands are
            blocked (zero under e-stop, ``-B qd`` under a tripped watchdog), else None (the
            controller's command for this sample is awaited). Under e-stop a rejected sample
            still gets a zero torque (stamped ``now``), and so does a stale one once the
            watchdog has timed out (``stale_safe_outputs``).
        """
        now = float(t) if now is None else float(now)
        reason = self._encoder_problem(t, position, now)
        if reason is not None:
            kind, why = reason
            self.counts.encoder_rejected += 1
            if kind in ("future", "stale", "bound"):
                self._fail(f"encoder_rejected_{kind}", f"encoder {why}")
            else:
                self.last_reason = f"encoder {why}"
            if self.estopped:
                return False, self._emit(now, np.zeros(self.n), safe=True)
            if kind == "stale" and self._y is not None and self.blocked(now):
                # the device's own input lags (every sample arrives too old) and no valid command
                # came for the watchdog's timeout: zero torque now (the position is not known
                # fresh, so no damping from a stale velocity), so a starved chain never leaves a
                # period without a torque (the hog test: 3 samples in a second, all stale)
                self.counts.stale_safe_outputs += 1
                return False, self._emit(now, np.zeros(self.n), safe=True)
            return False, None
        y = np.array(position, dtype=float)
        if self._y is not None:
            dt = t - self._t_y
            self.qd = (y - self._y) / dt                        # backward difference
            if self.command_age_periods is not None:
                self._intervals.append(dt)
                period = min(self._intervals)
                if period != self.period_s:
                    self.period_s = period
                    self._cmd_age_ns = _ns(self.command_age_periods * period)
        self._y, self._t_y = y, float(t)
        self.watchdog.arm(now)
        blocked = self.blocked(now)
        if blocked:
            self._was_blocked = True
        if self.estopped:                            # zero for every sample, served or not
            return True, self._emit(t, np.zeros(self.n), safe=True)
        if not blocked or self._served(t, now):
            return True, None
        return True, self._emit(t, -self.B * self.qd, safe=True)

    def _served(self, t: float, now: float) -> bool:
        """True if the stamp ``t`` already got its output; an output stamp ahead of the clock
        (possible only with the stamp checks off) is not trusted, so it cannot silence the
        device's own safe torque."""
        last = self.last_out_t
        if last is None or t > last:
            return False
        return last <= now + (self.future_tolerance_s or 0.0) + _EPS_S

    def _encoder_problem(self, t: float, position, now: float) -> tuple[str, str] | None:
        if position is None or len(position) != self.n:
            return "size", f"position: expected {self.n} values, got {0 if position is None else len(position)}"
        lo, hi = self._pos_lo, self._pos_hi
        for i, x in enumerate(position):             # plain floats: a few numbers at 1 kHz
            if not lo[i] <= x <= hi[i]:               # NaN fails both comparisons
                if not math.isfinite(x):
                    return "non_finite", f"position[{i}] = {x!r} not finite"
                return "bound", (f"position[{i}] = {x!r} outside the hardware range "
                                 f"[{lo[i]:g}, {hi[i]:g}]")
        p = stamp_problem(_ns(t), _ns(now), self._tol_ns, self._sample_age_ns)
        if p is not None:
            return p
        if self._t_y is not None and t <= self._t_y:
            return "out_of_order", f"stamp {t!r} not newer than {self._t_y!r}"
        return None

    def command(self, t: float, effort, now: float | None = None) -> np.ndarray | None:
        """A torque command stamped ``t`` arriving at ``now``; returns the torque to send, or None.

        None: rejected (size, non-finite, beyond the hardware maximum, ahead of the clock, stale,
        out of order: counted), blocked by the e-stop (counted), or its stamp was already served
        by a blocked-state output.
        """
        now = float(t) if now is None else float(now)
        if effort is None or len(effort) != self.n:
            got = 0 if effort is None else len(effort)
            self._fail("commands_rejected_size", f"command: expected {self.n} values, got {got}")
            return None
        for i, (x, m) in enumerate(zip(effort, self._max_torque)):
            if not -m <= x <= m:                      # NaN fails both comparisons
                if not math.isfinite(x):
                    self._fail("commands_rejected_non_finite", f"command[{i}] = {x!r} not finite")
                else:
                    self._fail("commands_rejected_bound", f"command[{i}] = {x!r} beyond the "
                                                          f"hardware maximum {m:g} N m")
                return None
        tau = np.array(effort, dtype=float)
        p = stamp_problem(_ns(t), _ns(now), self._tol_ns, self._cmd_age_ns)
        if p is not None:
            self._fail(f"commands_rejected_{p[0]}", f"command {p[1]}")
            if p[0] == "stale" and (self._last_cmd_t is None or t > self._last_cmd_t):
                self._absent()                       # the controller's next answer, too late
            return None
        if self._last_cmd_t is not None and t <= self._last_cmd_t:
            self._fail("commands_rejected_out_of_order",
                       f"command stamp {t!r} not newer than {self._last_cmd_t!r}")
            return None
        self._last_cmd_t = float(t)
        self.counts.commands_accepted += 1
        if self.estopped:
            self.counts.commands_blocked_estop += 1
            return None
        if self._was_blocked:                        # a trip is seen (and noted) in encoder()
            self._resuming = True                    # hand back from the safe torque
            self._was_blocked = False
        self.watchdog.command(now)
        if self.last_out_t is not None and t <= self.last_out_t:
            return None
        if self._resuming:
            tau = self._slew(float(t), tau)
        return self._emit(float(t), tau)

    def _absent(self) -> None:
        """This sample's command is absent: the safe torque from the next encoder sample on."""
        self.watchdog.trip()
        self.counts.watchdog_trips = self.watchdog.trips
        self.counts.commands_absent += 1
        self._was_blocked = True

    def _slew(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The hand-back: move from the last output towards ``tau`` by at most the slew rate."""
        lim = np.where(np.isfinite(self.limiter.limits), self.limiter.limits, self.hardware.max_torque)
        dt = 0.0 if self.last_out_t is None else max(0.0, t - self.last_out_t)
        step = lim * (dt / self.resume_ramp_s)
        prev = self.applied
        d = np.asarray(tau, dtype=float) - prev
        if np.all(np.abs(d) <= step):
            self._resuming = False                   # caught up: the command passes from now on
            return tau
        self.counts.slewed += 1
        return prev + np.clip(d, -step, step)


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def _per_joint(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.ravel()
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or {n} values, got {arr.tolist()!r}")
    return arr
