"""Every scenario file gives the results recorded before the layout redesign (issue 11).

``golden_metrics.json`` (written by ``python test/run/golden.py --record`` at the commit before
the first move) holds each scenario's metrics.json and a digest of every timeseries array of a
0.5 s run. On the compiled paths of the recording the run must be bit-identical; on other paths
(no C compiler, a plant kernel refused) the IEAOB numpy step differs by ~1e-9, so the metrics are
compared to a relative 1e-6 there and the digests are not compared.
"""

from __future__ import annotations

import json
import math

import pytest

from golden import GOLDEN, paths_in_use, run_one

DOC = json.loads(GOLDEN.read_text(encoding="utf-8"))
SAME_PATHS = paths_in_use() == DOC["paths"]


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


@pytest.mark.parametrize("name", sorted(DOC["scenarios"]))
def test_scenario_results_unchanged(name, tmp_path):
    want = DOC["scenarios"][name]
    got = run_one(name, tmp_path)
    assert got["rc"] == want["rc"]
    if SAME_PATHS:
        assert got["metrics"] == want["metrics"]
        assert got["arrays"] == want["arrays"]
    else:
        _close(got["metrics"], want["metrics"], name)
        assert sorted(got["arrays"]) == sorted(want["arrays"])


def test_the_recording_covers_every_scenario_file():
    from golden import scenario_names

    assert sorted(DOC["scenarios"]) == scenario_names()
