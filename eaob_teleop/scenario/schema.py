"""The loaded scenario: :class:`Scenario` (the validated mapping, its name, file and overrides),
its typed view :attr:`Scenario.spec` (frozen dataclasses: :class:`SingleArmSpec`,
:class:`BilateralSpec` with one :class:`SideSpec` per side) and :func:`load_scenario`.

The typed view is what the builders (:mod:`eaob_teleop.scenario.assemble`) and the runners read;
``data`` stays the plain mapping that is written to scenario.yaml and read back. Sections owned
by another module's schema (the laws, the operator, the environments, the channel, an
estimator's constructor keywords) stay the validated mappings those modules take.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any
from pathlib import Path

import yaml

from .load import apply_overrides, find_scenario, load_yaml, resolve_paths
from .validate import SIDES, build_model, validate

__all__ = ["Scenario", "load_scenario", "PlantSpec", "SensorSpec", "EstimatorSpec", "RunnerSpec",
           "SideSpec", "SingleArmSpec", "BilateralSpec"]

Vector = tuple[float, ...]


def _vec(v) -> Vector | None:
    return None if v is None else tuple(float(x) for x in v)


# --------------------------------------------------------------------------------------------
# the typed view
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantSpec:
    """One simulated device's truth: theta (n_theta,), friction vv, vc (n,), initial q0, qd0 (n,),
    RK4 substeps per period."""

    theta: Vector
    vv: Vector
    vc: Vector
    q0: Vector
    qd0: Vector
    substeps: int

    @classmethod
    def from_data(cls, side: dict, substeps: int) -> "PlantSpec":
        return cls(*(_vec(side[k]) for k in ("theta", "vv", "vc", "q0", "qd0")), int(substeps))


@dataclass(frozen=True)
class SensorSpec:
    """One encoder: quantization step per joint (rad; None = none) and noise variance (rad^2)."""

    resolution: Vector | None
    noise_var: Vector

    @classmethod
    def from_data(cls, s: dict) -> "SensorSpec":
        return cls(_vec(s["resolution"]), _vec(s["noise_var"]))


@dataclass(frozen=True)
class EstimatorSpec:
    """One estimator entry: its metrics ``name`` (the file's key; the side in a bilateral file),
    ``kind`` (an ESTIMATOR_KINDS key), the constructor keywords ``params`` and, single-arm, the
    ``loop`` it drives ("own") or rides along."""

    name: str
    kind: str
    params: dict
    loop: str = "own"

    @classmethod
    def from_data(cls, name: str, entry: dict) -> "EstimatorSpec":
        params = {k: v for k, v in entry.items() if k not in ("kind", "loop")}
        return cls(name, entry["kind"], params, entry.get("loop", "own"))


@dataclass(frozen=True)
class RunnerSpec:
    """When a run counts as diverged (|q| bound, rad) and the gap merged between contact
    intervals (s)."""

    divergence_bound: float
    merge_gap_s: float

    @classmethod
    def from_data(cls, r: dict) -> "RunnerSpec":
        return cls(float(r["divergence_bound"]), float(r["merge_gap_s"]))


@dataclass(frozen=True)
class SideSpec:
    """One side of a bilateral scenario: its device's truth, its encoder, its estimator and
    ``stream``, the index of its encoder's noise stream (``default_rng([seed, 2 + stream])``)."""

    side: str
    plant: PlantSpec
    sensor: SensorSpec
    estimator: EstimatorSpec
    stream: int


@dataclass(frozen=True)
class _Common:
    name: str
    description: str
    model: str
    model_params: dict
    dt: float
    duration_s: float
    seed: int
    runner: RunnerSpec

    @property
    def samples(self) -> int:
        """Samples of a run: t_0 = 0 ... t_N-1 = duration."""
        return int(round(self.duration_s / self.dt)) + 1


@dataclass(frozen=True)
class SingleArmSpec(_Common):
    """``type: single_arm``: one arm, a desired trajectory, computed-torque control, one closed
    loop per estimator (:mod:`eaob_teleop.run.single_arm`)."""

    plant: PlantSpec
    sensor: SensorSpec
    desired: tuple
    controller: dict
    environment: tuple
    estimators: tuple[EstimatorSpec, ...]
    type: str = "single_arm"


@dataclass(frozen=True)
class BilateralSpec(_Common):
    """``type: bilateral``: master and slave devices, the operator (on the master), the
    environment (on the slave), one law per side, the channel between them."""

    master: SideSpec
    slave: SideSpec
    operator: Any
    environment: tuple
    controller: dict
    channel: Any
    type: str = "bilateral"

    @property
    def sides(self) -> tuple[SideSpec, SideSpec]:
        return (self.master, self.slave)

    def side(self, name: str) -> SideSpec:
        if name not in SIDES:
            raise ValueError(f"side: expected master or slave, got {name!r}")
        return getattr(self, name)


def _spec(name: str, d: dict) -> SingleArmSpec | BilateralSpec:
    common = dict(name=name, description=str(d.get("description", "")), model=d["model"],
                  model_params=dict(d.get("model_params") or {}), dt=float(d["dt"]),
                  duration_s=float(d["duration_s"]), seed=int(d["seed"]),
                  runner=RunnerSpec.from_data(d["runner"]))
    if d.get("type", "single_arm") == "bilateral":
        p, s, e = d["plant"], d["sensor"], d["estimators"]
        sides = {side: SideSpec(side, PlantSpec.from_data(p[side], p["substeps"]),
                                SensorSpec.from_data(s[side]), EstimatorSpec.from_data(side, e[side]), i)
                 for i, side in enumerate(SIDES)}
        return BilateralSpec(**common, **sides, operator=d["operator"],
                             environment=tuple(d["environment"]), controller=d["controller"],
                             channel=d["channel"])
    return SingleArmSpec(**common, plant=PlantSpec.from_data(d["plant"], d["plant"]["substeps"]),
                         sensor=SensorSpec.from_data(d["sensor"]), desired=tuple(d["desired"]),
                         controller=d["controller"], environment=tuple(d["environment"]),
                         estimators=tuple(EstimatorSpec.from_data(k, v) for k, v in d["estimators"].items()))

# --------------------------------------------------------------------------------------------
# the loaded scenario
# --------------------------------------------------------------------------------------------


@dataclass
class Scenario:
    """A validated scenario: ``data`` is the mapping with defaults filled in (plain YAML types).

    Attributes:
        name: scenario name (file stem, or "<string>").
        data: validated mapping.
        path: source file, if any.
        overrides: the ``key=value`` overrides applied.
    """

    name: str
    data: dict
    path: Path | None = None
    overrides: list[str] = field(default_factory=list)

    def __getitem__(self, key: str):
        return self.data[key]

    @property
    def description(self) -> str:
        return str(self.data.get("description", ""))

    @property
    def dt(self) -> float:
        return float(self.data["dt"])

    @property
    def duration_s(self) -> float:
        return float(self.data["duration_s"])

    @property
    def seed(self) -> int:
        return int(self.data["seed"])

    @cached_property
    def spec(self) -> SingleArmSpec | BilateralSpec:
        """The typed view of ``data`` (computed once; ``data`` is not to be changed after)."""
        return _spec(self.name, self.data)

    @property
    def type(self) -> str:
        """``single_arm`` or ``bilateral``."""
        return self.data.get("type", "single_arm")

    def build_model(self):
        """The robot model (the plant's structure; the observers assume the same structure)."""
        return build_model(self.data)

    def to_yaml(self) -> str:
        """The resolved scenario as YAML text: ``data`` (defaults filled, overrides applied)
        under a one-line comment naming the scenario. :func:`load_scenario` on a file with this
        text gives the same ``data`` (what ``eaob-scenario run`` writes to DIR/scenario.yaml and
        scripts/run_all.sh to bags/<session>/scenario.yaml)."""
        return (f"# resolved scenario {self.name!r} (defaults filled, overrides applied)\n"
                + yaml.safe_dump(self.data, sort_keys=False))

    @classmethod
    def from_dict(cls, data: dict, name: str = "<string>", overrides: Iterable[str] | None = None,
                  path: Path | None = None) -> "Scenario":
        """Resolve the file paths (:data:`~eaob_teleop.scenario.load.PATH_KEYS`), apply the
        overrides, validate. A relative path in ``data`` resolves against ``path``'s folder (the
        working directory when there is no file), one set by an override against the working
        directory: ``data`` holds absolute paths, so every consumer finds the same file."""
        overrides = list(overrides or [])
        here = Path.cwd()
        data = resolve_paths(data, Path(os.path.abspath(path)).parent if path is not None else here)
        data = resolve_paths(apply_overrides(data, overrides), here)
        return cls(name=name, data=validate(data), path=path, overrides=overrides)


def load_scenario(name_or_path, overrides: Iterable[str] | None = None) -> Scenario:
    """Load, override and validate a scenario by name (config/scenarios/NAME.yaml) or path.

    Args:
        name_or_path: a scenario name or a path to a YAML file.
        overrides: ``key=value`` strings (``--set``), applied before validation.

    Raises:
        ConfigError: file not found, YAML error, or any validation failure.
    """
    path = find_scenario(name_or_path)
    data = load_yaml(path)
    return Scenario.from_dict(data if data is not None else {}, name=path.stem, overrides=overrides,
                              path=path)
