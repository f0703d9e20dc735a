"""Control laws: pure objects of (local estimate, latest remote packet, time, gains) -> torque.

Single arm: :class:`ComputedTorque` (thesis (3.39), (3.46), (5.12)).

Bilateral (one object per side, ``torque(est, remote, t) -> T_c``):

=========================  ===========================================  ==========================
``type``                   law                                          equations
=========================  ===========================================  ==========================
``force_position``         :class:`EaobForcePosition`                   thesis (4.8)-(4.10)
``four_channel``           :class:`IeaobFourChannel`                    thesis (4.21)-(4.23)
``delayed_force_position`` :class:`DelayedForcePosition`                thesis (4.27), P+d of [162]
``passivity_pd``           :class:`PassivityPD`                         seed 001 (7.6)-(7.9), (6.2)
``acceleration_bilateral`` :class:`AccelerationBilateral`               seed 001 ch. 8 (modal)
``wave_variables``         :class:`WaveVariables`                       Niemeyer & Slotine 1991/2004
``tdpa``                   :class:`TimeDomainPassivity`                 Ryu & Preusche 2007 on (4.27)
=========================  ===========================================  ==========================

Sign convention (one for the whole package)
-------------------------------------------
Every device obeys thesis (3.9), ``M qdd + C qd + g + T_f = T_c - T_ext``, and every observer
estimates ``Estimate.te = T_ext_hat`` of its own device, the torque the outside world takes away
from the joints:

- slave: ``T_ext = T_e``, the environment's torque (thesis (4.5b), (4.20b), (4.24b):
  ``... = T_s - T_e``). A wall pushed into gives T_e with the sign of the penetration.
- master: ``T_ext = -T_h``, where T_h is the operator's torque, positive when the hand pushes
  along +q (thesis (4.5a), (4.20a), (4.24a) write ``... = T_m + T_h``). So the master's
  observer's ``te`` is minus the human torque, and ``T_h_hat = -est.te``.

The laws are written in the thesis' symbols and convert at the boundary: on the master
``T_h_hat = -est.te`` (task space: ``J_m^T f_h_hat = -est.te``), on the slave
``T_e_hat = est.te``. A packet's ``torque`` is always the sender's ``est.te`` unchanged (on the
slave's packets T_e_hat; on the master's -T_h_hat), and a law converts it. The acceleration-
based laws ((4.23), seed 001) add the two reaction torques, ``te_m + te_s = T_e - T_h``, which
is what "T_h_hat + T_e_hat -> 0" means in their action-reaction form. The simulator's truth
(:mod:`eaob_teleop.sim.operator`: ``human_torque`` is T_h; ``Environment.torque`` is T_e) is for
metrics only and never reaches a law.

Remote data and safety
----------------------
Remote data reach a law only as :class:`RemoteSample` (the latest delivered packet's q, qd, qdd,
torque and its age; :meth:`RemoteSample.from_latest` takes ``Channel.latest(t)``); ``None``
before the first packet (or when older than ``max_age_s``) gives the safe output
``g(q_hat) - B qd_hat``. Each law checks its stability condition at construction and logs a
WARNING on ``"eaob_teleop.control"`` with the numbers when it is violated (never a refusal).
"""

from __future__ import annotations

import inspect

from ..errors import ConfigError
from ._common import (ENGAGE_MAX_STEP, ENGAGE_RAMP_S, LOGGER_NAME, BilateralLaw, RemoteSample,
                      delay_margin, parse_delay_bounds)
from .acceleration_bilateral import AccelerationBilateral
from .computed_torque import ComputedTorque
from .delayed_force_position import DelayedForcePosition
from .force_position import EaobForcePosition
from .four_channel import IeaobFourChannel
from .passivity_pd import FirPrefilter, PassivityPD
from .tdpa import TimeDomainPassivity
from .wave_variables import WaveVariables

__all__ = [
    "ENGAGE_MAX_STEP",
    "ENGAGE_RAMP_S",
    "LOGGER_NAME",
    "LAW_TYPES",
    "AccelerationBilateral",
    "BilateralLaw",
    "ComputedTorque",
    "DelayedForcePosition",
    "EaobForcePosition",
    "FirPrefilter",
    "IeaobFourChannel",
    "PassivityPD",
    "RemoteSample",
    "TimeDomainPassivity",
    "WaveVariables",
    "build_law",
    "delay_margin",
    "parse_delay_bounds",
]

#: scenario ``controller.type`` -> law class
LAW_TYPES: dict[str, type[BilateralLaw]] = {
    cls.name: cls for cls in (EaobForcePosition, IeaobFourChannel, DelayedForcePosition,
                              PassivityPD, AccelerationBilateral, WaveVariables,
                              TimeDomainPassivity)
}

# side-specific flat names -> constructor names (the thesis' K_m / P_m vs K_s / P_s)
_SIDE_ALIASES = {
    "delayed_force_position": {"master": {"Km": "K", "Pm": "P"}, "slave": {"Ks": "K", "Ps": "P"}},
}
_RESERVED = {"type", "master", "slave"}


def build_law(spec: dict, model, side: str, delay_bounds=None, *, key: str = "controller"
              ) -> BilateralLaw:
    """Build one side's law from a scenario's ``controller`` mapping.

    The mapping has ``type`` (a key of :data:`LAW_TYPES`), options shared by both sides, and
    optional ``master:`` / ``slave:`` sub-mappings whose entries override them for that side::

        {type: delayed_force_position, variant: pd, Km: [0.9, 0.9], Pm: [1.4, 0.9],
         Ks: [0.9, 0.9], Ps: [1.4, 0.9]}
        {type: force_position, master: {Kf: 0.5, Kfi: 1.4, Kv: 200, Kp: 5000},
         slave: {Kv: 40, Kp: 400}}
        {type: four_channel, Kp: 25, Kv: 10, Kf: 12}

    For ``delayed_force_position`` the flat ``Km``/``Pm`` (master) and ``Ks``/``Ps`` (slave) are
    read by the side they belong to (the other side's pair is ignored).

    Args:
        spec: the mapping.
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        delay_bounds: the channel's bounds (``Link.stability_bounds()``, ``Link.delay_bounds``
            or ``(t1max, t2max)``), for the stability checks. A ``delay_bounds`` entry of the spec
            (shared or in the side's sub-mapping) is a bound the user states and wins over the
            channel's (e.g. a known network bound, or a design bound to check the gains
            against); it must be finite and is checked under its own key. The law's
            ``delay_bounds_source`` says which: ``"<key>[.<side>].delay_bounds"``, ``"channel"`` or None
            (neither given: an ideal channel, (0, 0)).
        key: the dotted key errors name.

    Raises:
        ConfigError: unknown type, unknown or invalid key, missing gain (naming ``key.<name>``).
    """
    if not isinstance(spec, dict):
        raise ConfigError(key, "expected a mapping with 'type'", spec)
    kind = spec.get("type")
    if kind not in LAW_TYPES:
        raise ConfigError(f"{key}.type", f"unknown controller type; known: {', '.join(LAW_TYPES)}",
                          kind)
    if side not in ("master", "slave"):
        raise ConfigError(f"{key}.side", "expected master or slave", side)
    cls = LAW_TYPES[kind]
    opts = {k: v for k, v in spec.items() if k not in _RESERVED}
    for s in ("master", "slave"):
        sub = spec.get(s)
        if sub is not None and not isinstance(sub, dict):
            raise ConfigError(f"{key}.{s}", "expected a mapping of options", sub)
    opts.update(spec.get(side) or {})
    aliases = _SIDE_ALIASES.get(kind, {})
    for s, names in aliases.items():
        for flat, target in names.items():
            if flat in opts:
                value = opts.pop(flat)
                if s == side:
                    if target in opts:
                        raise ConfigError(f"{key}.{flat}", f"given together with {target!r}", value)
                    opts[target] = value
    params = inspect.signature(cls.__init__).parameters
    allowed = {p for p in params if p not in ("self", "model", "side", "prefix")}
    for k in opts:
        if k not in allowed:
            known = sorted(allowed | {a for names in aliases.values() for a in names})
            raise ConfigError(f"{key}.{k}", f"unknown option for {kind}; known: {', '.join(known)}",
                              opts[k])
    stated = (f"{key}.{side}.delay_bounds" if "delay_bounds" in (spec.get(side) or {}) else
              f"{key}.delay_bounds" if "delay_bounds" in opts else None)
    if delay_bounds is not None and not stated:
        opts["delay_bounds"] = delay_bounds
    missing = [p.name for p in params.values()
               if p.default is inspect.Parameter.empty and p.kind is p.POSITIONAL_OR_KEYWORD
               and p.name not in ("self", "model", "side") and p.name not in opts]
    if missing:
        name = missing[0]
        if kind in _SIDE_ALIASES:
            name = {v: k for k, v in _SIDE_ALIASES[kind][side].items()}.get(name, name)
        raise ConfigError(f"{key}.{name}", f"required for {kind} ({side})", has_value=False)
    try:
        law = cls(model, side, prefix=key, **opts)
    except TypeError as exc:  # pragma: no cover - guarded by the checks above
        raise ConfigError(key, str(exc), has_value=False) from None
    law.delay_bounds_source = stated or ("channel" if delay_bounds is not None else None)
    return law
