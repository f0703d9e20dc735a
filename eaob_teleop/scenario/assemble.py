"""The one builder of a scenario's world: devices (plant + encoder), estimators, laws, channel.

The offline runners (:mod:`eaob_teleop.run`), the nodes (phantom_sim, observer, controller,
delay_relay), replay and the benchmarks build through these functions only, so the promise
that a lockstep graph equals the offline runner rests on one definition, not on copies:

- a device is :class:`~eaob_teleop.sim.plant.Plant` (the side's truth, with the master's
  operator or the slave's environment as its external torque) plus
  :class:`~eaob_teleop.sim.sensors.Encoder`, whose noise stream is ``default_rng([seed, 2 + i])``
  for side i of a bilateral file and ``default_rng(seed)`` for a single arm;
- a single-arm scenario seen as a device pair (phantom_sim) is its arm on ``slave`` (with the
  environment) and a free copy on ``master``;
- an estimator is :func:`eaob_teleop.estimation.build_estimator` of its entry;
- a law is :func:`eaob_teleop.control.build_law` of ``controller`` with the channel's delay
  bounds; the channel is :meth:`eaob_teleop.network.Link.from_spec` of ``channel`` (trace files
  relative to the scenario's folder).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

import numpy as np

from .schema import EstimatorSpec, Scenario
from .validate import SIDES

__all__ = ["Device", "Side", "estimator_flags", "build_estimator", "build_side_estimator",
           "build_device", "build_devices", "build_external", "build_link", "build_law", "build_arm_controller",
           "build_side", "encoder_rng"]


@dataclass
class Device:
    """A simulated device: the true plant and its encoder."""

    side: str
    plant: Any
    encoder: Any


@dataclass
class Side:
    """One side of a bilateral run, as the offline runner and the node graph build it."""

    name: str
    device: Device
    estimator: Any
    kind: str
    params: dict
    law: Any


def estimator_flags(kind: str, params: dict, est) -> tuple[bool, bool]:
    """Whether the estimator holds theta and the friction coefficients as states."""
    layout = getattr(est, "layout", None)
    if layout is not None and hasattr(layout, "estimate_theta"):
        return bool(layout.estimate_theta), bool(layout.estimate_friction)
    if kind == "ieaob":
        return bool(params.get("estimate_theta", True)), bool(params.get("estimate_friction", True))
    return False, False


def _takes_kernel(kind: str) -> bool:
    from ..estimation import ESTIMATOR_KINDS

    mod, name = ESTIMATOR_KINDS.get(kind, (None, None))
    if mod is None:
        return False
    cls = getattr(importlib.import_module(mod, "eaob_teleop.estimation"), name)
    return "kernel" in inspect.signature(cls).parameters


def build_estimator(spec: EstimatorSpec, model, kernel: str | None = None):
    """The estimator of one entry. ``kernel`` (e.g. ``"numpy"``, the reference path) is passed
    to kinds that take one unless the entry sets it; None builds the entry as written."""
    from ..estimation import build_estimator as build

    params = spec.params
    if kernel is not None and "kernel" not in params and _takes_kernel(spec.kind):
        params = {**params, "kernel": kernel}
    return build(spec.kind, model, **params)


def build_side_estimator(cfg: Scenario, side: str, model=None, kernel: str | None = None):
    """The estimator of one side of a bilateral scenario (its ``estimators.<side>`` entry).

    Returns:
        ``(estimator, kind, params)``: the built estimator, its ``kind`` and the constructor
        keywords (the entry without ``kind``).

    Raises:
        ValueError: ``side`` is not master or slave, or the scenario has no such entry.
    """
    if side not in SIDES:
        raise ValueError(f"side: expected master or slave, got {side!r}")
    entries = cfg.data.get("estimators")
    if not isinstance(entries, dict) or side not in entries:
        raise ValueError(f"scenario {cfg.name!r} has no estimators.{side} entry")
    spec = EstimatorSpec.from_data(side, entries[side])
    model = cfg.build_model() if model is None else model
    return build_estimator(spec, model, kernel), spec.kind, spec.params


def encoder_rng(cfg: Scenario, side: str, seed: int | None = None) -> np.random.Generator:
    """The noise stream of a side's encoder (one definition for runner and graph)."""
    seed = cfg.seed if seed is None else int(seed)
    if cfg.type == "bilateral":
        return np.random.default_rng([seed, 2 + SIDES.index(side)])
    return np.random.default_rng(seed)


def build_external(cfg: Scenario, side: str, model):
    """The external torque source of a side's plant: the operator (bilateral master), the
    environment (bilateral slave, the single arm), none (a single arm's free master copy)."""
    from ..sim.environment import NoEnvironment, build_environment

    spec = cfg.spec
    if cfg.type == "bilateral":
        if side == "master":
            from ..sim.operator import build_operator

            return build_operator(spec.operator, model)
        return build_environment(list(spec.environment), model.n, model)
    if side == "master":
        return NoEnvironment(model.n)
    return build_environment(list(spec.environment), model.n)


def build_device(cfg: Scenario, side: str, model=None, *, seed: int | None = None,
                 fast: bool = True) -> Device:
    """One simulated device: ``side`` is ``master`` / ``slave`` (bilateral, or a single arm as a
    pair) or ``arm`` (a single arm, with its environment). ``fast=False`` runs the plant's
    Python reference step."""
    from ..sim.plant import Plant
    from ..sim.sensors import Encoder

    kind = cfg.type
    if kind not in ("bilateral", "single_arm"):
        raise ValueError(f"scenario type {kind!r}: devices exist for single_arm and bilateral")
    model = cfg.build_model() if model is None else model
    spec = cfg.spec
    p, s = (spec.side(side).plant, spec.side(side).sensor) if kind == "bilateral" else (spec.plant, spec.sensor)
    external = build_external(cfg, side, model)
    plant = Plant(model, p.theta, p.vv, p.vc, p.q0, p.qd0, substeps=p.substeps, environment=external,
                  fast=fast)
    encoder = Encoder(s.resolution, s.noise_var, rng=encoder_rng(cfg, side, seed), n=model.n)
    return Device(side, plant, encoder)


def build_devices(cfg: Scenario, sides=SIDES, seed: int | None = None, model=None) -> dict[str, Device]:
    """The scenario's devices by side (phantom_sim's world; the runners build the same)."""
    model = cfg.build_model() if model is None else model
    return {side: build_device(cfg, side, model, seed=seed) for side in sides}


def build_link(cfg: Scenario, seed: int | None = None):
    """The two-way channel of a bilateral scenario (``channel``), seeded by the scenario's seed
    unless ``seed`` is given."""
    from ..network import Link

    base_dir = cfg.path.parent if cfg.path is not None else None
    return Link.from_spec(cfg.data["channel"], cfg.seed if seed is None else int(seed), key="channel",
                          base_dir=base_dir)


def build_law(cfg: Scenario, side: str, model, link=None):
    """One side's bilateral law, with the channel's stability bounds (``Link.stability_bounds``:
    its delay bounds, an unbounded delay's ``bound_quantile`` point; the link is built if not
    given). A ``controller.delay_bounds`` the file states wins (``build_law``). The warning that
    a bound is a quantile is logged once per link: once per run for both sides' laws."""
    from ..control import build_law as build

    link = build_link(cfg) if link is None else link
    spec = cfg.data["controller"]
    sub = spec.get(side) if isinstance(spec, dict) else None
    stated = isinstance(spec, dict) and ("delay_bounds" in spec
                                         or isinstance(sub, dict) and "delay_bounds" in sub)
    return build(spec, model, side, delay_bounds=link.stability_bounds(warn=not stated))


def build_arm_controller(cfg: Scenario, model):
    """The single-arm computed-torque controller (3.39)/(3.46)/(5.12) of ``controller``."""
    from ..control.computed_torque import ComputedTorque

    c = cfg.spec.controller
    return ComputedTorque(model, c["Kp"], c["Kd"], tau_max=c.get("tau_max"),
                          compensate_friction=c.get("compensate_friction", True))


def build_side(cfg: Scenario, side: str, model, link, *, seed: int | None = None,
               reference: bool = False) -> Side:
    """Everything of one bilateral side: device, estimator, law. ``reference`` builds the
    reference paths (the plant's Python step, the IEAOB's numpy step)."""
    device = build_device(cfg, side, model, seed=seed, fast=not reference)
    est, kind, params = build_side_estimator(cfg, side, model, kernel="numpy" if reference else None)
    name = f"{side}_{getattr(est, 'name', None) or kind}"
    return Side(name, device, est, kind, params, build_law(cfg, side, model, link))
