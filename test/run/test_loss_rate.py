"""metrics.json ``channel.<direction>.loss_rate`` of the offline bilateral runner and the loss
plot (issue 13).

Independent answer: the configured loss model's rate. Bernoulli p = 0.1 on the forward channel
of thesis_5_4_3 (one packet per 1 ms sample, 2001 in 2 s) must give a loss rate within 4
binomial standard deviations of 0.1, and the lossless backward channel exactly 0. A
Gilbert-Elliott chain (p_gb 0.02, p_bg 0.2: stationary loss 0.02 / 0.22 = 0.0909) within 4
standard deviations of a Markov chain's fraction (the binomial variance times (1 + l) / (1 - l),
l = 1 - p_gb - p_bg the chain's correlation per packet).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eaob_teleop.cli.scenario import main
from eaob_teleop.run.bilateral import run_bilateral
from eaob_teleop.run.plots import window_loss_rate
from eaob_teleop.scenario import load_scenario

BERNOULLI = ("channel={forward: {delay: [0.04, 0.2], loss: {type: bernoulli, p: 0.1}}, "
             "backward: {delay: [0.04, 0.2]}}")
GILBERT = ("channel={forward: {delay: [0.04, 0.2]}, backward: {delay: [0.04, 0.2], "
           "loss: {type: gilbert_elliott, p_gb: 0.02, p_bg: 0.2}}}")


@pytest.fixture(scope="module")
def bernoulli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("loss") / "bernoulli"
    rc = main(["run", "thesis_5_4_3", "--set", BERNOULLI, "--set", "duration_s=2", "--out", str(out),
               "--no-bag", "--progress", "never", "--quiet"])
    return rc, out, json.loads((out / "metrics.json").read_text())


def test_bernoulli_loss_rate_is_the_configured_rate(bernoulli_run):
    rc, _, m = bernoulli_run
    assert rc == 0
    f, b = m["channel"]["forward"], m["channel"]["backward"]
    assert f["sent"] == b["sent"] == 2001
    assert f["loss_rate"] == f["dropped"] / f["sent"]
    p, n = 0.1, f["sent"]
    assert abs(f["loss_rate"] - p) <= 4.0 * math.sqrt(p * (1 - p) / n), f["loss_rate"]
    assert b["loss_rate"] == 0.0 and b["dropped"] == 0
    # what was lost is not delivered: sent = delivered + dropped + in flight
    assert f["sent"] == f["delivered_unique"] + f["dropped"] + f["in_flight"]


def test_the_loss_plot_is_written(bernoulli_run):
    _, out, _ = bernoulli_run
    assert (out / "loss.png").stat().st_size > 10_000
    assert (out / "delays.png").is_file()


def test_gilbert_elliott_loss_rate_is_the_stationary_rate(caplog):
    cfg = load_scenario("thesis_5_4_3", overrides=[GILBERT, "duration_s=5"])
    r = run_bilateral(cfg, progress=False)
    assert r.stable
    m = r.metrics
    f, b = m["channel"]["forward"], m["channel"]["backward"]
    p_gb, p_bg = 0.02, 0.2
    pi, lam, n = p_gb / (p_gb + p_bg), 1.0 - p_gb - p_bg, b["sent"]
    assert n == 5001 and b["loss_rate"] == b["dropped"] / n
    sd = math.sqrt(pi * (1 - pi) / n * (1 + lam) / (1 - lam))
    assert abs(b["loss_rate"] - pi) <= 4.0 * sd, (b["loss_rate"], pi, sd)
    assert f["loss_rate"] == 0.0 and f["dropped"] == 0
    # the loss series the plot draws: cumulative, one packet per sample, ending at the counters
    for direction, c in m["channel"].items():
        s = r.loss_series[direction]
        assert np.array_equal(s["sent"], np.arange(1, 5002))
        assert np.all(np.diff(s["dropped"]) >= 0) and int(s["dropped"][-1]) == c["dropped"]
        assert np.array_equal(s["t_s"], r.t)


def test_window_loss_rate():
    t = np.arange(10) * 0.1                     # one packet per 0.1 s, every second one lost
    sent = np.arange(1, 11)
    dropped = np.cumsum(np.arange(10) % 2)      # 0 1 1 2 2 3 3 4 4 5
    w = window_loss_rate(t, sent, dropped, 0.4)  # (t - 0.4, t]: four packets once t >= 0.3
    assert w[0] == 0.0 and w[1] == 0.5
    assert np.allclose(w[4:], 0.5)
    assert np.all(np.isnan(window_loss_rate(t, np.zeros(10), np.zeros(10), 0.4)))
