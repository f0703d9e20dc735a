"""Plumbing shared by the bilateral laws: the remote-data view, gain and option validation, the
safe output, the stability-warning logger and the delay-margin formula.

Remote data reaches a law only as :class:`RemoteSample`, a view of the latest packet a channel
delivered (``Channel.latest(t) -> (packet | None, age_s)``): the sender's q, qd, qdd and torque
as they were when sent, plus the packet's age. A law never sees the true remote state. With no
packet yet (``None``), or one older than the law's ``max_age_s``, every law outputs
:meth:`BilateralLaw.safe_torque`: gravity compensation plus damping, ``g(q_hat) - B qd_hat``.

Stability checks run at construction (:meth:`BilateralLaw.check_stability`). A violated
condition is a WARNING on the logger ``"eaob_teleop.control"`` that states the numbers, and the
messages are kept in ``law.stability_warnings``; the law is still built (the thesis' high-gain
case is a deliberate counter-example).
"""

from __future__ import annotations

import cmath
import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = [
    "LOGGER_NAME",
    "RemoteSample",
    "BilateralLaw",
    "gain",
    "torque_limit",
    "parse_delay_bounds",
    "delay_margin",
    "min_inertia_eigenvalue",
]

LOGGER_NAME = "eaob_teleop.control"
logger = logging.getLogger(LOGGER_NAME)

SIDES = ("master", "slave")

#: defaults of the engagement (:meth:`BilateralLaw.torque`): the largest torque step (N m)
#: allowed at once when the law has no tau_max (else 10 % of it), and the ramp duration (s)
ENGAGE_MAX_STEP = 0.1
ENGAGE_RAMP_S = 1.0


@dataclass(frozen=True)
class RemoteSample:
    """The other side's data as the channel delivered it (the latest packet), never the truth.

    Attributes:
        q, qd, qdd: the sender's estimated position, velocity, acceleration when it sent (n,).
        torque: the sender's estimated external torque ``Estimate.te`` when it sent (n,), in the
            sign of (3.9) on the sender's device (see :mod:`eaob_teleop.control`): on the slave
            T_e_hat, on the master -T_h_hat.
        age_s: receive time minus the packet's send stamp (s), i.e. the delay it has seen so far.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    torque: np.ndarray
    age_s: float = 0.0

    @classmethod
    def from_packet(cls, packet, age_s: float = 0.0) -> "RemoteSample":
        """From a :class:`~eaob_teleop.network.packet.Packet` (anything with ``data`` or ``[]``).

        ``q`` is required; a missing ``qd``, ``qdd`` or ``torque`` is zeros.
        """
        data = getattr(packet, "data", packet)
        q = np.asarray(data["q"], dtype=float)
        z = np.zeros_like(q)
        return cls(q, np.asarray(data.get("qd", z), dtype=float),
                   np.asarray(data.get("qdd", z), dtype=float),
                   np.asarray(data.get("torque", z), dtype=float), float(age_s))

    @classmethod
    def from_latest(cls, latest) -> "RemoteSample | None":
        """From ``Channel.latest(t)``'s ``(packet | None, age_s)``; None before the first packet."""
        packet, age = latest
        return None if packet is None else cls.from_packet(packet, age)


def _key(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def gain(name: str, value, n: int, *, prefix: str = "") -> np.ndarray:
    """A gain as an (n, n) matrix: scalar -> s I, n values -> diag, (n, n) symmetric as given.

    Zero is accepted (the stability check warns where it matters); negative is not.

    Raises:
        ConfigError: wrong shape, non-finite, asymmetric or with a negative eigenvalue; the key
            is ``prefix.name``.
    """
    key = _key(prefix, name)
    if value is None:
        raise ConfigError(key, "required gain missing", has_value=False)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(key, "not numeric", value) from None
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise ConfigError(key, f"expected a scalar, {n} values or a {n}x{n} matrix", value)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, "non-finite entry", value)
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise ConfigError(key, "a full gain matrix must be symmetric", value)
    arr = 0.5 * (arr + arr.T)
    if np.any(np.linalg.eigvalsh(arr) < 0.0):
        raise ConfigError(key, "must be >= 0 (positive semi-definite)", value)
    return arr


def torque_limit(tau_max, n: int, *, prefix: str = "") -> np.ndarray | None:
    """A symmetric torque limit |T_i| <= tau_max_i as (n,) values (scalar -> every joint);
    None: no limit.

    Raises:
        ConfigError: not a scalar or n values, non-finite or <= 0; the key is ``prefix.tau_max``.
    """
    if tau_max is None:
        return None
    tm = np.asarray(tau_max, dtype=float)
    tm = np.full(n, float(tm)) if tm.ndim == 0 else tm
    if tm.shape != (n,) or not np.all(np.isfinite(tm)) or np.any(tm <= 0):
        raise ConfigError(_key(prefix, "tau_max"), f"expected a scalar or {n} finite values > 0",
                          tau_max)
    return tm


def _number(name: str, value, *, prefix: str = "", minimum: float | None = None,
            strict: bool = False, allow_none: bool = False):
    key = _key(prefix, name)
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(key, "expected a number", value) from None
    if not math.isfinite(v):
        raise ConfigError(key, "must be finite", value)
    if minimum is not None and (v <= minimum if strict else v < minimum):
        raise ConfigError(key, f"must be {'>' if strict else '>='} {minimum:g}", value)
    return v


def _choice(name: str, value, options: tuple[str, ...], *, prefix: str = "") -> str:
    if value not in options:
        raise ConfigError(_key(prefix, name), f"expected one of {', '.join(options)}", value)
    return value


def parse_delay_bounds(value, *, prefix: str = "") -> tuple[float, float]:
    """``(t1max, t2max)``: the largest one-way delays master -> slave (t1) and slave -> master (t2).

    Accepts None (an ideal channel: (0, 0)), ``(t1max, t2max)``, ``((lo1, hi1), (lo2, hi2))``, or
    ``Link.stability_bounds()``'s / ``Link.delay_bounds``'s ``{"forward": (lo, hi), "backward":
    (lo, hi)}``. The bounds must be finite: a channel with an unbounded delay gives its
    ``bound_quantile`` point through ``Link.stability_bounds()`` (what the scenario builder
    passes), so an infinite bound here is one the caller stated.

    Raises:
        ConfigError: anything else, or a negative / non-finite bound (key ``delay_bounds``).
    """
    key = _key(prefix, "delay_bounds")
    if value is None:
        return 0.0, 0.0
    try:
        if isinstance(value, dict):
            pair = [value["forward"], value["backward"]]
        else:
            pair = list(value)
        if len(pair) != 2:
            raise ValueError
        out = []
        for p in pair:
            if np.ndim(p) == 0:
                out.append(float(p))
            else:
                lo, hi = (float(v) for v in p)
                if hi < lo:
                    raise ValueError
                out.append(hi)
    except (KeyError, TypeError, ValueError):
        raise ConfigError(key, "expected (t1max, t2max), ((lo, hi), (lo, hi)) or "
                               "{forward: (lo, hi), backward: (lo, hi)}", value) from None
    if not all(math.isfinite(v) and v >= 0.0 for v in out):
        raise ConfigError(key, "bounds must be finite and >= 0", value)
    return out[0], out[1]


def delay_margin(kp: float, kv: float, d: float = 0.0, a: float = 1.0) -> float:
    """Delay margin of a symmetric delayed PD coupling of two unit-inertia joints.

    Both sides run ``qdd_i = -d qd_i - a (kv (qd_i - qd_j(t - T_j)) + kp (q_i - q_j(t - T_j)))``
    (the acceleration-level (4.23) with ``a = 1``, seed 001's modal law with ``a = 1/2``). The
    characteristic function is ``(s^2 + d s + a P)^2 - a^2 P^2 e^{-s (T_1 + T_2)}`` with
    ``P = kv s + kp``, i.e. the two factors ``s^2 + d s + a P (1 +- e^{-s T})`` with ``T`` the mean
    one-way delay ``(T_1 + T_2) / 2``. On ``s = j w`` the modulus condition of either factor gives
    the only crossing frequency ``w^2 = 2 a kp - d^2 - 2 a d kv``; none (``w^2 <= 0``) means no
    delay destabilizes the loop. Otherwise the phase condition gives the smallest crossing delay
    of each factor, and the smaller is returned (the system is stable at T = 0 and every crossing
    at that single frequency goes the same way, so this is the margin on ``T``).

    Returns:
        The margin on the mean one-way delay (s); ``inf`` if there is none.
    """
    w2 = 2.0 * a * kp - d * d - 2.0 * a * d * kv
    if not (w2 > 0.0) or a <= 0.0 or kp <= 0.0:
        return math.inf
    w = math.sqrt(w2)
    aP = a * complex(kp, kv * w)
    best = math.inf
    for z in ((complex(w2, -d * w)) / aP - 1.0,        # factor with + e^{-sT} (differential)
              1.0 - (complex(w2, -d * w)) / aP):       # factor with - e^{-sT} (common)
        phi = (-cmath.phase(z)) % (2.0 * math.pi)      # e^{-j w T} = z
        if phi <= 1e-12:
            phi = 2.0 * math.pi
        best = min(best, phi / w)
    return best


def min_inertia_eigenvalue(model, theta=None, samples: int = 64,
                           seed: int = 0) -> tuple[float, np.ndarray]:
    """The smallest eigenvalue of M(q, theta) over q = 0 and ``samples`` seeded random joint
    configurations inside the model's joint limits; returns ``(lambda_min, q_at_min)``."""
    th = model.theta_nominal if theta is None else np.asarray(theta, dtype=float)
    lo, hi = model.joint_limits()
    rng = np.random.default_rng(seed)
    qs = [np.zeros(model.n)] + [rng.uniform(lo, hi) for _ in range(samples)]
    best, qbest = math.inf, qs[0]
    for q in qs:
        lam = float(np.linalg.eigvalsh(model.inertia(q, th))[0])
        if lam < best:
            best, qbest = lam, q
    return best, qbest


class BilateralLaw:
    """Base of the bilateral laws: ``torque(est, remote, t) -> T_c`` for one side.

    Args:
        model: the robot model this side's controller assumes (its observer's model).
        side: ``"master"`` or ``"slave"``.
        delay_bounds: the channel's delay bounds (see :func:`parse_delay_bounds`), for the checks.
        max_age_s: a packet older than this is treated as no packet (safe output); None: no limit.
        safe_damping: B of the safe output ``g(q_hat) - B qd_hat`` (scalar, (n,) or (n, n));
            None: the law's own default (its velocity gain, in torque units).
        tau_max: symmetric torque limit |T_c,i| <= tau_max_i, scalar or (n,); None: none.
        prefix: the dotted key errors name (``"controller"`` from a scenario file).
    """

    #: the law's name in scenario files (``controller: {type: ...}``)
    name: str = ""
    #: where t1max / t2max came from (set by ``build_law``): ``"controller.delay_bounds"`` (the
    #: user stated them), ``"channel"`` (the channel's bounds, an unbounded delay's quantile), or
    #: None (a law built directly, or without bounds)
    delay_bounds_source: str | None = None

    def __init__(self, model, side: str, *, delay_bounds=None, max_age_s=None, safe_damping=None,
                 tau_max=None, prefix: str = "") -> None:
        self.model = model
        self.n = n = int(model.n)
        self.prefix = prefix
        self.side = _choice("side", side, SIDES, prefix=prefix)
        self.is_master = self.side == "master"
        self.t1max, self.t2max = parse_delay_bounds(delay_bounds, prefix=prefix)
        self.max_age_s = _number("max_age_s", max_age_s, prefix=prefix, minimum=0.0,
                                 allow_none=True)
        self._safe_B = None if safe_damping is None else gain("safe_damping", safe_damping, n,
                                                               prefix=prefix)
        self.tau_max = torque_limit(tau_max, n, prefix=prefix)
        self.stability_warnings: list[str] = []
        #: a packet older than this (s) counts as none when the law has no max_age_s: the link
        #: is taken as lost (liveness); twice the channel's larger upper delay bound, at least 0.25
        #: s, 1 s for an unbounded channel; None (no limit) for a law told nothing of its channel
        hi = max(self.t1max, self.t2max)
        self.link_timeout_s: float | None = (
            None if delay_bounds is None else max(0.25, 2.0 * hi) if math.isfinite(hi) else 1.0)
        #: engage at once when |T_law - T_safe| is within this (N m), else ramp in
        self.engage_max_step: float = (0.1 * float(np.min(self.tau_max))
                                       if self.tau_max is not None else ENGAGE_MAX_STEP)
        #: the engage ramp's duration (s)
        self.engage_ramp_s: float = ENGAGE_RAMP_S
        self.engaged = False
        self.engagements = 0
        self.ramped_engagements = 0
        self._blend = 0.0
        self._t_blend = 0.0
        self._called = False

    # --- construction ---------------------------------------------------------------------
    def _gain(self, name: str, value) -> np.ndarray:
        return gain(name, value, self.n, prefix=self.prefix)

    def _finish(self) -> None:
        """Subclasses call this at the end of ``__init__``: run the stability check."""
        if self._safe_B is None:
            self._safe_B = self.default_safe_damping()
        self.reset()
        self.stability_warnings = self.check_stability()

    def default_safe_damping(self) -> np.ndarray:
        """B of the safe output when ``safe_damping`` is not given (override per law)."""
        return np.eye(self.n)

    def stability_conditions(self) -> list[str]:
        """Messages for every violated stability condition (override per law); [] if none."""
        return []

    def check_stability(self) -> list[str]:
        """Evaluate the law's stability condition; log each violation as a WARNING with the
        numbers on ``eaob_teleop.control``; return the messages (never raises)."""
        msgs = self.stability_conditions()
        for m in msgs:
            logger.warning("%s (%s): %s", self.name, self.side, m)
        return msgs

    def reset(self) -> None:
        """Forget internal state (integrators, filters); stateless laws do nothing."""

    # --- run time -------------------------------------------------------------------------
    def safe_torque(self, est) -> np.ndarray:
        """Gravity compensation plus damping, ``g(q_hat, theta_hat) - B qd_hat``: the output with
        no (or a too old) remote packet."""
        # ndarray.dot: matmul's cblas_dgemv call for a C-contiguous (n, n) B, the same bits
        return self.model.gravity(est.q, est.theta) - self._safe_B.dot(est.qd)

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _no_remote(self, est, t: float) -> None:
        """Hook for stateful laws when the safe output is used (e.g. freeze an integrator)."""

    def torque(self, est, remote: RemoteSample | None, t: float) -> np.ndarray:
        """T_c (n,) from the local :class:`~eaob_teleop.estimation.base.Estimate`, the latest
        remote packet (None before the first one) and the time ``t`` (s).

        Engagement (seed 001's start-up lesson, made continuous): the remote-driven output is
        used only while a packet is usable (not older than ``max_age_s``, or than
        :attr:`link_timeout_s` when the law has no ``max_age_s``) and the local estimate is
        healthy; otherwise the output is :meth:`safe_torque` and the law is disengaged. On
        engaging, if the law's torque is within :attr:`engage_max_step` (inf-norm, N m) of the
        safe torque, or if it engages on its very first call (a channel without delay: the
        start itself, no earlier output to step from), the coupling is on at once (the aligned
        start of every scenario); else it ramps in linearly over :attr:`engage_ramp_s`, ``T_c = T_safe + a (T_law - T_safe)``,
        ``a`` from 0 to 1, so the torque step at engage stays within the step of the safe
        torque plus ``|T_law - T_safe| dt / engage_ramp_s``.
        """
        t = float(t)
        was_called, self._called = self._called, True
        limit = self.packet_age_limit
        if remote is not None and limit is not None and remote.age_s > limit:
            remote = None
        if remote is None or not getattr(est, "healthy", True):
            self.engaged = False
            self._no_remote(est, t)
            tau = self.safe_torque(est)
        else:
            tau = self._torque(est, remote, t)
            if not self.engaged:
                self.engaged = True
                self.engagements += 1
                safe = self.safe_torque(est)
                gap = float(np.max(np.abs(self._clip(tau) - self._clip(safe))))
                # engaged from the very first step (no channel delay): the start, not a step
                # from an earlier output, so it is coupled at once (the thesis' setups)
                first = not was_called
                self._blend = 1.0 if first or gap <= self.engage_max_step else 0.0
                if self._blend < 1.0:
                    self.ramped_engagements += 1
                self._t_blend = t
            elif self._blend < 1.0:
                self._blend = min(1.0, self._blend + max(0.0, t - self._t_blend) / self.engage_ramp_s)
                self._t_blend = t
            if self._blend < 1.0:
                safe = self.safe_torque(est)
                tau = safe + self._blend * (tau - safe)
        return self._clip(tau)

    def _clip(self, tau: np.ndarray) -> np.ndarray:
        if self.tau_max is not None:
            return np.clip(tau, -self.tau_max, self.tau_max)
        return tau

    @property
    def packet_age_limit(self) -> float | None:
        """The age (s) beyond which a packet counts as none: ``max_age_s``, else
        :attr:`link_timeout_s` (None: no limit)."""
        return self.max_age_s if self.max_age_s is not None else self.link_timeout_s

    @property
    def blend(self) -> float:
        """The engage ramp's ``a`` (1 when fully engaged, 0 when disengaged)."""
        return self._blend if self.engaged else 0.0

    __call__ = torque


def fmt(x) -> str:
    """Compact numbers for warning messages."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        return f"{float(arr):.6g}"
    return "[" + ", ".join(f"{v:.6g}" for v in arr.ravel()) + "]"
