"""One cache of full bilateral scenario runs for the thesis acceptance tests
(test_thesis_bilateral*.py): a scenario with the same overrides runs once per pytest process,
however many tests and files read it."""

from __future__ import annotations

from eaob_teleop.scenario import load_scenario
from eaob_teleop.run.bilateral import run_bilateral

_cache: dict = {}


def run(name: str, *overrides: str):
    """run_bilateral(load_scenario(name, overrides)), cached on (name, overrides)."""
    key = (name,) + overrides
    if key not in _cache:
        _cache[key] = run_bilateral(load_scenario(name, list(overrides)), progress=False)
    return _cache[key]
