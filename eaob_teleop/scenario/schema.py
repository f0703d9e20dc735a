"""The loaded scenario: :class:`Scenario` (the validated mapping, its name, file and overrides)
and :func:`load_scenario`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .load import apply_overrides, find_scenario, load_yaml
from .validate import build_model, validate

__all__ = ["Scenario", "load_scenario"]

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
        overrides = list(overrides or [])
        return cls(name=name, data=validate(apply_overrides(data, overrides)), path=path,
                   overrides=overrides)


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
