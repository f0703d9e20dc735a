"""Every scenario file gives the results recorded before the layout redesign (issue 11).

``golden_metrics.json`` (written by ``python test/run/golden.py --record`` at the commit before
the first move) holds each scenario's metrics.json and a digest of every timeseries array of a
0.5 s run. Where this machine has the recording's compiled paths and arithmetic (the fingerprint
of short canary runs matches), every run must be bit-identical. Elsewhere (no C compiler,
another BLAS build or -march: the IEAOB numpy step alone differs by ~1e-9) the metrics of every
stable run are compared to a relative 1e-6, and a run that diverged must diverge again (its exit
code and ``stable``): the sample at which a blow-up crosses its bound may move with rounding.
Keys added to metrics.json after the recording (``golden.ADDED_KEYS``: the channel's
``loss_rate`` and stability delay bounds) are checked by their definitions
(:func:`check_added_keys`) and left out of the comparison only where the recording lacks them.
"""

from __future__ import annotations

import json
import math

import pytest

from golden import GOLDEN, fingerprint, paths_in_use, run_one, without_added

DOC = json.loads(GOLDEN.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def exact() -> bool:
    """This machine runs the recording's paths with the recording's arithmetic."""
    return paths_in_use() == DOC["paths"] and fingerprint() == DOC["fingerprint"]


def _close(a, b, where=""):
    """a == b, numbers to rel 1e-6 (None/NaN as they are)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert sorted(a) == sorted(b), where
        for k in a:
            _close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def check_added_keys(name: str, metrics: dict) -> None:
    """The keys added after the recording (golden.ADDED_KEYS), by their definitions: per
    direction ``loss_rate = dropped / sent``; the stability bound is the delay model's own upper
    bound (every scenario file's delays are bounded: no quantile); each law took those bounds
    from the channel."""
    from eaob_teleop.scenario import assemble, load_scenario

    if "channel" not in metrics:                # single arm
        return
    link = assemble.build_link(load_scenario(name))
    for direction, c in metrics["channel"].items():
        assert c["loss_rate"] == (c["dropped"] / c["sent"] if c["sent"] else 0.0), direction
        assert c["delay_bound_quantile"] is None, direction
        assert c["delay_bound_s"] == link.delay_bounds[direction][1], direction
    for side, b in metrics["stability_delay_bounds"].items():
        assert b == {"t1max": metrics["channel"]["forward"]["delay_bound_s"],
                     "t2max": metrics["channel"]["backward"]["delay_bound_s"],
                     "source": "channel"}, side


@pytest.mark.parametrize("name", sorted(DOC["scenarios"]))
def test_scenario_results_unchanged(name, tmp_path, exact):
    want = DOC["scenarios"][name]
    got = run_one(name, tmp_path)
    assert got["rc"] == want["rc"]
    check_added_keys(name, got["metrics"])
    got["metrics"] = without_added(got["metrics"], want["metrics"])
    if exact:
        assert got["metrics"] == want["metrics"]
        assert got["arrays"] == want["arrays"]
    elif want["metrics"]["stable"]:
        _close(got["metrics"], want["metrics"], name)
        assert sorted(got["arrays"]) == sorted(want["arrays"])
    else:
        assert got["metrics"]["stable"] is False


def test_only_the_added_keys_are_left_out_of_the_comparison():
    import copy

    want = DOC["scenarios"]["thesis_5_4_3"]["metrics"]
    got = copy.deepcopy(want)
    got["channel"]["forward"]["delay_bound_s"] = 0.2
    got["stability_delay_bounds"] = {"master": {"t1max": 0.2}}
    assert without_added(got, want) == want
    changed = copy.deepcopy(got)
    changed["channel"]["forward"]["sent"] += 1             # an existing key still compares
    assert without_added(changed, want) != want
    unknown = copy.deepcopy(got)
    unknown["channel"]["forward"]["surprise"] = 1           # so does any other new key
    assert without_added(unknown, want) != want
    recorded = copy.deepcopy(got)                           # a recording that has them compares them
    assert without_added(got, recorded) == recorded
    recorded["channel"]["forward"]["delay_bound_s"] = 0.3
    assert without_added(got, recorded) != recorded


def test_the_recording_covers_every_scenario_file():
    from golden import scenario_names

    assert sorted(DOC["scenarios"]) == scenario_names()
