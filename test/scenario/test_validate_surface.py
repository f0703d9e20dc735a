"""The whole validation surface, value by value: in one scenario file per kind of section (single
arm with contact-aware Q; the 3-DOF Phantom with the UD form and a passive rider; bilateral with a
delayed channel, with task-space walls and force-position side options, with the impedance hand),
every key and every list entry is set in turn to a wrong type or an unknown name. Each result is
either a valid scenario or ONE ConfigError line that names a dotted key (the one set, one above it
or one below it, or for a value another key depends on, that key) and no raw Python text: no
``__init__() got an unexpected keyword argument``, no ``'int' object is not iterable``, no
traceback-only exception (TypeError, AttributeError, KeyError)."""

from __future__ import annotations

import copy
import logging
import re

import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.scenario import find_scenario, load_yaml, validate

FILES = ["thesis_3_7_sim1_lownoise", "thesis_5_3", "thesis_4_5_4_small_delay", "thesis_4_3_4", "thesis_5_4_3"]
#: a number where a mapping or name belongs, a name where a number belongs, nothing, a mapping
#: with an unknown type (wrong lengths: test/scenario/test_validate.py)
WRONG = [5, "x", None, {"type": "x"}]
RAW = re.compile(r"__init__|unexpected keyword|positional argument|object is not|unhashable|"
                 r"has no attribute|argument must be|could not convert|invalid literal|NoneType|"
                 r"dictionary update|Traceback|<unicode string>|\bint\(\)|\bfloat\(\)")
#: (key set, key named): a value another key depends on (the state size follows ``order``; a
#: rider names the loop it rides; a side's law needs the gains its sub-mapping held)
DEPENDS = {("order", "x0"), ("order", "P0"), ("order", "Q"), ("order", "contact"), ("ieaob1", "loop")}


def _paths(d, pre=()):
    if pre:
        yield pre
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, pre + (k,))
    elif isinstance(d, list):
        numeric = all(isinstance(v, (int, float)) for v in d)
        for i, v in enumerate(d[:1] if numeric else d):      # a vector: its first entry stands for all
            yield from _paths(v, pre + (i,))


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _related(key: str, dotted: str) -> bool:
    if key == dotted or dotted.startswith(key + ".") or key.startswith(dotted + "."):
        return True
    a, b = dotted.split("."), key.split(".")
    if a[:-1] == b[:len(a) - 1] and any((a[-1], x) in DEPENDS for x in b[len(a) - 1:]):
        return True
    # a whole side of a law's options replaced: the law names the gain it misses
    return a[0] == b[0] == "controller" and "required for" in key + dotted


@pytest.mark.parametrize("name", FILES)
def test_every_wrong_value_is_one_line_naming_its_key(name):
    data = load_yaml(find_scenario(name))
    bad = []
    logging.disable(logging.WARNING)
    try:
        for path in _paths(data):
            if path[0] in ("description", "notes"):
                continue
            dotted = ".".join(map(str, path))
            for value in WRONG:
                d = copy.deepcopy(data)
                _set(d, path, value)
                try:
                    validate(d)
                except ConfigError as exc:
                    msg = str(exc)
                    if "\n" in msg or RAW.search(msg) or not exc.key or not msg.startswith(exc.key + ": "):
                        bad.append(f"{dotted}={value!r}: {msg}")
                    elif not (_related(exc.key, dotted) or "required for" in msg):
                        bad.append(f"{dotted}={value!r}: names {exc.key!r}: {msg}")
                except Exception as exc:      # noqa: BLE001 - what the test is for
                    bad.append(f"{dotted}={value!r}: {type(exc).__name__}: {exc}")
    finally:
        logging.disable(logging.NOTSET)
    assert not bad, f"{len(bad)} bad messages, e.g.:\n" + "\n".join(bad[:15])
