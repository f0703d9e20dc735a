"""A bilateral scenario with an unbounded (normal) delay validates and runs (issue 13).

thesis_5_4_3 with its channel replaced by a normal delay of mean 0.3 s and std 0.1 s each way:
before, every bilateral scenario refused it (``controller.delay_bounds: bounds must be finite``,
a key the user never wrote). Now the stability conditions take the delay's 99.9 % point
(``NormalDist(0.3, 0.1).inv_cdf(0.999)`` = 0.609 s), one warning line per run says so, and
metrics.json names the bound, its quantile and where each law's bounds came from.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from statistics import NormalDist

import pytest

from eaob_teleop.cli.scenario import main
from eaob_teleop.scenario import assemble, load_scenario

NORMAL = "channel={delay: {type: normal, mean: 0.3, jitter_std: 0.1}}"
SHORT = "duration_s=0.6"
Q999 = NormalDist(0.3, 0.1).inv_cdf(0.999)
WARN = "delay unbounded"


def _run(tmp_path, *sets, name="o"):
    argv = ["run", "thesis_5_4_3", "--out", str(tmp_path / name), "--no-plots", "--no-bag",
            "--progress", "never", "--quiet"]
    for s in sets:
        argv += ["--set", s]
    return main(argv), tmp_path / name


def test_the_cli_runs_it_and_prints_the_warning_once(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = tmp_path / "cli"
    p = subprocess.run([sys.executable, "-m", "eaob_teleop.cli.scenario", "run", "thesis_5_4_3",
                        "--set", NORMAL, "--set", SHORT, "--out", str(out), "--no-plots",
                        "--no-bag", "--progress", "never"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if WARN in ln]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("channel: forward and backward delay unbounded (normal)")
    assert "t1max = 0.609 s (the forward delay's 0.999 quantile)" in lines[0]
    assert "t2max = 0.609 s (the backward delay's 0.999 quantile)" in lines[0]
    assert "probability 0.999" in lines[0]
    m = json.loads((out / "metrics.json").read_text())
    assert m["stable"] is True and m["t_end_s"] == 0.6
    for direction in ("forward", "backward"):
        c = m["channel"][direction]
        assert c["delay_bound_s"] == pytest.approx(Q999, rel=1e-12)
        assert c["delay_bound_quantile"] == 0.999
        assert c["sent"] == 601 and c["delivered"] > 0     # mean 0.3 s: packets arrived
    for side in ("master", "slave"):
        b = m["stability_delay_bounds"][side]
        assert b["t1max"] == b["t2max"] == m["channel"]["forward"]["delay_bound_s"]
        assert b["source"] == "channel"
        # the laws' own checks use that bound: Theorem 4.2 needs K > t1max + t2max = 1.218
        assert any("1.21805" in w for w in m["stability_warnings"][side])


def test_the_quantile_can_be_chosen_per_direction(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        rc, out = _run(tmp_path, NORMAL, SHORT, "channel.delay.bound_quantile=0.99")
    assert rc == 0
    msgs = [r.getMessage() for r in caplog.records if WARN in r.getMessage()]
    assert len(msgs) == 1 and "0.99 quantile" in msgs[0] and "probability 0.99 " in msgs[0]
    m = json.loads((out / "metrics.json").read_text())
    q99 = NormalDist(0.3, 0.1).inv_cdf(0.99)
    assert m["channel"]["forward"]["delay_bound_s"] == pytest.approx(q99, rel=1e-12)
    assert m["channel"]["forward"]["delay_bound_quantile"] == 0.99
    assert m["stability_delay_bounds"]["slave"]["t2max"] == pytest.approx(q99, rel=1e-12)


def test_one_unbounded_direction_is_named_alone(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        rc, out = _run(tmp_path, SHORT,
                       "channel.backward={delay: {type: normal, mean: 0.1, jitter_std: 0.02}}")
    assert rc == 0
    msgs = [r.getMessage() for r in caplog.records if WARN in r.getMessage()]
    assert len(msgs) == 1 and msgs[0].startswith("channel: backward delay unbounded (normal)")
    m = json.loads((out / "metrics.json").read_text())
    assert m["channel"]["forward"]["delay_bound_s"] == 0.2                  # uniform [0.04, 0.2]
    assert m["channel"]["forward"]["delay_bound_quantile"] is None
    assert m["stability_delay_bounds"]["master"]["t1max"] == 0.2
    assert m["stability_delay_bounds"]["master"]["t2max"] == pytest.approx(
        NormalDist(0.1, 0.02).inv_cdf(0.999), rel=1e-12)


def test_a_stated_controller_bound_is_used_and_nothing_is_warned(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        rc, out = _run(tmp_path, NORMAL, SHORT, "controller.delay_bounds=[0.35, 0.35]")
    assert rc == 0
    assert not [r for r in caplog.records if WARN in r.getMessage()]
    m = json.loads((out / "metrics.json").read_text())
    for side in ("master", "slave"):
        assert m["stability_delay_bounds"][side] == {"t1max": 0.35, "t2max": 0.35,
                                                     "source": "controller.delay_bounds"}
    # the channel's own figure is still reported beside it
    assert m["channel"]["forward"]["delay_bound_s"] == pytest.approx(Q999, rel=1e-12)


@pytest.mark.parametrize("q", ["1.0", "0.5", "high"])
def test_a_bad_quantile_is_a_configuration_error_naming_its_key(tmp_path, capsys, q):
    rc, _ = _run(tmp_path, NORMAL, SHORT, f"channel.delay.bound_quantile={q}")
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "channel.forward.delay.bound_quantile" in err[0], err


def test_a_controller_node_builds_its_law_from_the_scenario(caplog):
    """What a controller node does (assemble.build_law without a link): the same bound, and
    its own one warning."""
    cfg = load_scenario("thesis_5_4_3", overrides=[NORMAL])
    model = cfg.build_model()
    with caplog.at_level(logging.WARNING, logger="eaob_teleop.network"):
        law = assemble.build_law(cfg, "slave", model)
    assert law.t1max == pytest.approx(Q999, rel=1e-12)
    assert len([r for r in caplog.records if WARN in r.getMessage()]) == 1
