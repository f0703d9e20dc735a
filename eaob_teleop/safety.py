"""Safety shared by the nodes (no rclpy): bad input is rejected and counted, never passed on.

:class:`InputGate` checks time-stamped samples (observer, controller inputs);
:class:`DeviceSafety` (with :class:`TorqueLimiter` and :class:`Watchdog`) is the ``device`` node's
core: torque limits, command watchdog with damping, latched e-stop.

InputGate:
A sample is accepted only if every vector has the expected length, every entry is finite, and its
stamp is strictly newer than the last accepted one (out-of-order and duplicate stamps rejected)
and not older than ``max_gap_s`` behind it (a stale stamp after a gap means the interval the
sample closes is unknown). Counters say why each rejection happened; the nodes publish them on
/diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["InputGate", "Rejections", "TorqueLimiter", "Watchdog", "DeviceSafety", "SafetyCounts"]


@dataclass
class Rejections:
    """Counts of rejected samples by reason."""

    size: int = 0
    non_finite: int = 0
    out_of_order: int = 0
    gap: int = 0

    @property
    def total(self) -> int:
        return self.size + self.non_finite + self.out_of_order + self.gap

    def as_dict(self) -> dict[str, int]:
        return {"rejected_size": self.size, "rejected_non_finite": self.non_finite,
                "rejected_out_of_order": self.out_of_order, "rejected_gap": self.gap}


@dataclass
class InputGate:
    """Accept or reject time-stamped vector samples.

    Args:
        sizes: expected length per field name, e.g. ``{"position": 3, "effort": 3}``.
        max_gap_s: largest accepted interval since the last accepted sample (s); a larger one is
            rejected and resets the stream (the next sample is treated as the first).
    """

    sizes: dict[str, int]
    max_gap_s: float = 0.1
    rejected: Rejections = field(default_factory=Rejections)
    accepted: int = 0
    last_stamp_ns: int | None = None

    def check(self, stamp_ns: int, **fields) -> tuple[bool, float | None]:
        """Return (accepted, dt since the last accepted sample or None for the first)."""
        for name, n in self.sizes.items():
            v = fields.get(name)
            if v is None or len(v) != n:
                self.rejected.size += 1
                return False, None
        for name in self.sizes:
            if not all(math.isfinite(x) for x in fields[name]):
                self.rejected.non_finite += 1
                return False, None
        if self.last_stamp_ns is not None:
            if stamp_ns <= self.last_stamp_ns:
                self.rejected.out_of_order += 1
                return False, None
            dt = (stamp_ns - self.last_stamp_ns) * 1e-9
            if dt > self.max_gap_s:
                self.rejected.gap += 1
                self.last_stamp_ns = None
                return False, None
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

    Time is whatever the caller uses consistently (the device uses sample stamps, so the watchdog
    behaves the same in realtime and lockstep). Before :meth:`arm` or the first :meth:`command`
    it is idle (never tripped). An age of exactly ``timeout_s`` (within 1 ns, the rounding of
    stamps) is not yet a trip;: the device arms it with its first encoder sample, so a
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


@dataclass
class SafetyCounts:
    """What :class:`DeviceSafety` rejected, clipped, tripped, blocked (for /diagnostics)."""

    commands_accepted: int = 0
    commands_rejected_size: int = 0
    commands_rejected_non_finite: int = 0
    commands_rejected_out_of_order: int = 0
    commands_blocked_estop: int = 0
    encoder_rejected: int = 0
    clipped: int = 0
    watchdog_trips: int = 0
    estops: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class DeviceSafety:
    """The safety layer between a controller's torque command and the device (no rclpy).

    Per device: commands of the wrong size or with NaN/inf entries are rejected and counted, and
    so are commands whose stamp is not newer than the last accepted one; accepted ones are
    limited per joint (:class:`TorqueLimiter`) and passed on.

    - Watchdog (:class:`Watchdog`, time = sample stamps): if no valid command came for
      ``watchdog_timeout_s``, the device outputs zero command torque plus damping,
      ``tau = -B qd`` (limited), at every encoder sample until a valid command arrives again.
      ``qd`` is the backward finite difference of the last two accepted encoder samples,
      ``qd_k = (y_k - y_{k-1}) / (t_k - t_{k-1})``, kept inside the device (zero until two
      samples were seen); it is deliberately simple, unfiltered and independent of any observer.
    - E-stop: :meth:`estop` latches zero torque; commands are blocked (counted) and every encoder
      sample gets a zero torque. Only :meth:`clear_estop` (the node's ``~/clear_estop``
      service) releases it; neither a new command, nor the watchdog, nor time does. After a
      clear the watchdog is re-armed, so stale controllers still get caught.
    - ``ready``: True once an encoder sample was accepted and no e-stop is latched.

    One output per sample stamp: a torque is emitted either for a command (stamped as the
    command) or, while blocked, for an encoder sample (stamped as the sample), never twice for
    the same stamp (:attr:`last_out_t`); a valid command for an already-served stamp still feeds
    the watchdog (the controller is alive) but emits nothing. ``applied`` is the last torque
    emitted: the device reports it as the effort of the next encoder sample (the torque held over
    the interval that ends there).

    Args:
        n: number of joints.
        limits: per-joint torque limits (N m), scalar or (n,).
        watchdog_timeout_s: command timeout (s).
        damping: B, scalar or (n,), N m s / rad, >= 0.
    """

    def __init__(self, n: int, limits, watchdog_timeout_s: float, damping=0.0) -> None:
        self.n = int(n)
        if self.n < 1:
            raise ValueError(f"n: expected >= 1 joint, got {n!r}")
        self.limiter = TorqueLimiter(_per_joint("torque_limits", limits, self.n))
        self.watchdog = Watchdog(watchdog_timeout_s)
        B = _per_joint("damping", damping, self.n)
        if not np.all(np.isfinite(B)) or np.any(B < 0):
            raise ValueError(f"damping: expected finite values >= 0, got {B.tolist()!r}")
        self.B = B
        self.counts = SafetyCounts()
        self.estopped = False
        self.applied = np.zeros(self.n)
        self.last_out_t: float | None = None
        self.qd = np.zeros(self.n)
        self._y: np.ndarray | None = None
        self._t_y: float | None = None
        self._last_cmd_t: float | None = None

    # --- state ----------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self._y is not None and not self.estopped

    def blocked(self, t: float) -> bool:
        """True if commands do not reach the device at time ``t`` (e-stop or watchdog)."""
        tripped = self.watchdog.tripped(t)
        self.counts.watchdog_trips = self.watchdog.trips
        return self.estopped or tripped

    def estop(self) -> tuple[float, np.ndarray] | None:
        """Latch zero torque (until :meth:`clear_estop`).

        Returns:
            ``(t, zeros)`` to send now, stamped as the last encoder sample, if that sample's
            output has not been sent yet; else None (the next sample gets the zero torque).
        """
        if not self.estopped:
            self.counts.estops += 1
        self.estopped = True
        if self._t_y is not None and (self.last_out_t is None or self.last_out_t < self._t_y):
            return self._t_y, self._emit(self._t_y, np.zeros(self.n))
        return None

    def clear_estop(self, t: float | None = None) -> None:
        """Release the e-stop; the watchdog restarts from ``t`` (or from the last sample)."""
        self.estopped = False
        t0 = t if t is not None else self._t_y
        if t0 is not None:
            self.watchdog.reset()
            self.watchdog.arm(t0)

    def _emit(self, t: float, tau: np.ndarray) -> np.ndarray:
        n_clip = self.limiter.clipped
        out = self.limiter(tau)
        self.counts.clipped += self.limiter.clipped - n_clip
        self.applied = out
        self.last_out_t = t
        return out

    # --- inputs ---------------------------------------------------------------------------
    def encoder(self, t: float, position) -> tuple[bool, np.ndarray | None]:
        """An encoder sample at ``t`` (s).

        Returns:
            (accepted, torque): ``torque`` is what to send to the device now if commands are
            blocked (zero under e-stop, ``-B qd`` under a tripped watchdog), else None (the
            controller's command for this sample is awaited).
        """
        y = np.asarray(position, dtype=float).ravel() if position is not None else np.zeros(0)
        if y.shape != (self.n,) or not np.all(np.isfinite(y)) or (self._t_y is not None and t <= self._t_y):
            self.counts.encoder_rejected += 1
            return False, None
        if self._y is not None:
            self.qd = (y - self._y) / (t - self._t_y)          # backward difference
        self._y, self._t_y = y, float(t)
        self.watchdog.arm(t)
        if not self.blocked(t) or (self.last_out_t is not None and t <= self.last_out_t):
            return True, None
        if self.estopped:
            return True, self._emit(t, np.zeros(self.n))
        return True, self._emit(t, -self.B * self.qd)

    def command(self, t: float, effort) -> np.ndarray | None:
        """A torque command stamped ``t``; returns the limited torque to send, or None.

        None: rejected (size, non-finite, out of order: counted), blocked by the e-stop
        (counted), or its stamp was already served by a blocked-state output.
        """
        tau = np.asarray(effort, dtype=float).ravel() if effort is not None else np.zeros(0)
        if tau.shape != (self.n,):
            self.counts.commands_rejected_size += 1
            return None
        if not np.all(np.isfinite(tau)):
            self.counts.commands_rejected_non_finite += 1
            return None
        if self._last_cmd_t is not None and t <= self._last_cmd_t:
            self.counts.commands_rejected_out_of_order += 1
            return None
        self._last_cmd_t = float(t)
        self.counts.commands_accepted += 1
        if self.estopped:
            self.counts.commands_blocked_estop += 1
            return None
        self.watchdog.command(t)
        if self.last_out_t is not None and t <= self.last_out_t:
            return None
        return self._emit(float(t), tau)


def _per_joint(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.ravel()
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or {n} values, got {arr.tolist()!r}")
    return arr
