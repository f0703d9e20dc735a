"""Scenario runner: causal order, same noise for every loop, riders, clean divergence, progress."""

import io
import json
import math

import numpy as np
import pytest

from eaob_teleop.scenario import load_scenario
from eaob_teleop.estimation import ESTIMATOR_KINDS
from eaob_teleop.estimation.base import Estimate, Estimator
from eaob_teleop.run import ProgressBar, run_scenario


class SpyObserver(Estimator):
    """Records every call; estimates q from y and qd by a backward difference; no T_e."""

    name = "spy"
    calls: list = []

    def __init__(self, model, *, theta=None, vv=None, vc=None):
        super().__init__(model)
        self.theta = np.asarray(model.theta_nominal if theta is None else theta, dtype=float)
        self.vv = np.zeros(model.n) if vv is None else np.asarray(vv, dtype=float)
        self.vc = np.zeros(model.n) if vc is None else np.asarray(vc, dtype=float)
        SpyObserver.calls = []
        self.reset()

    def reset(self):
        self._y = None

    def step(self, y, tau_applied, dt):
        SpyObserver.calls.append((np.array(y), np.array(tau_applied), dt))
        qd = np.zeros(self.n) if self._y is None else (y - self._y) / dt
        self._y = np.array(y)
        n = self.n
        return Estimate(q=np.array(y), qd=qd, qdd=np.zeros(n), te=np.zeros(n),
                        tf=self.vc * np.sign(qd) + self.vv * qd, theta=self.theta, vv=self.vv, vc=self.vc)


@pytest.fixture
def spy_kind(monkeypatch):
    monkeypatch.setitem(ESTIMATOR_KINDS, "spy", (__name__, "SpyObserver"))
    return "spy"


def test_causal_order_measurement_estimate_torque(spy_kind):
    sc = load_scenario("thesis_3_7_sim1", ["duration_s=0.05", "estimators={spy: {kind: spy}}"])
    res = run_scenario(sc, progress=False)
    lp = res.loops["spy"]
    calls = SpyObserver.calls
    N = int(round(0.05 / 0.001)) + 1
    assert len(calls) == N == lp.samples
    # step k gets y_k and the torque tau_{k-1} applied over [k-1, k]; the first gets zeros
    np.testing.assert_array_equal(calls[0][1], np.zeros(2))
    for k in range(1, N):
        np.testing.assert_array_equal(calls[k][0], lp.arrays["y"][k])
        np.testing.assert_array_equal(calls[k][1], lp.arrays["tau"][k - 1])
        assert calls[k][2] == 0.001
    # y_k is the truth at t_k (ideal encoder in this scenario)
    np.testing.assert_array_equal(lp.arrays["y"], lp.arrays["q"])
    assert lp.stable and res.metrics["stable"] is True


def test_every_loop_sees_the_same_noise():
    sc = load_scenario("thesis_3_7_sim1_disturbed", ["duration_s=0.2"])
    res = run_scenario(sc, progress=False)
    noise = {nm: lp.arrays["y"] - lp.arrays["q"] for nm, lp in res.loops.items()}
    ref = noise["ieaob1"]
    assert ref.std() == pytest.approx(1e-2, rel=0.15)          # variance 1e-4
    for nm, e in noise.items():
        np.testing.assert_allclose(e, ref, rtol=0, atol=1e-15)
    # but the loops are different closed loops
    assert not np.array_equal(res.loops["ieaob1"].arrays["tau"], res.loops["nicosia"].arrays["tau"])
    # a different seed gives a different realization
    other = run_scenario(sc, progress=False, seed=1)
    assert not np.allclose(other.loops["ieaob1"].arrays["y"] - other.loops["ieaob1"].arrays["q"], ref)


def test_rider_observes_the_host_loop():
    sc = load_scenario("thesis_3_7_sim1", ["duration_s=0.2", "estimators.rtob.loop=ieaob1",
                                          "estimators.nicosia=null", "estimators.ndo=null"])
    res = run_scenario(sc, progress=False)
    host, rider = res.loops["ieaob1"], res.loops["rtob"]
    assert rider.loop == "ieaob1" and host.loop == "own"
    for f in ("q", "tau", "y", "te"):
        np.testing.assert_array_equal(rider.arrays[f], host.arrays[f])
    assert not np.array_equal(rider.arrays["est_te"], host.arrays["est_te"])
    assert res.metrics["estimators"]["rtob"]["loop"] == "ieaob1"
    assert res.metrics["primary"] == "ieaob1"


def test_divergence_stops_the_loop_cleanly():
    # a bound below the arm's travel: every loop "diverges" after a few steps, none crashes
    sc = load_scenario("thesis_3_7_sim1", ["duration_s=1.0", "runner.divergence_bound=0.01"])
    res = run_scenario(sc, progress=False)
    assert not res.stable and res.metrics["stable"] is False
    for nm, lp in res.loops.items():
        assert not lp.stable and "divergence_bound" in lp.failure
        assert 1 < lp.samples < 1001 and lp.t_end_s < 1.0
        assert np.all(np.isfinite(lp.arrays["q"]))
        m = res.metrics["estimators"][nm]
        assert m["stable"] is False and m["failure"] == lp.failure
    json.dumps(res.metrics, allow_nan=False)


def test_metrics_keys_and_truth_recorded():
    sc = load_scenario("thesis_3_7_sim1", ["duration_s=1.0"])
    res = run_scenario(sc, progress=False)
    m = res.metrics
    assert {"scenario", "duration_s", "dt", "estimators", "tracking", "intervals", "stable"} <= set(m)
    e = m["estimators"]["ieaob1"]
    assert e["side"] == "arm" and len(e["force_rmse"]) == 2 and len(e["theta_error_final"]) == 2
    assert len(e["friction_error_final"]) == 4
    assert m["estimators"]["nicosia"]["theta_error_final"] is None
    # clean case: the arm reaches the 0.3 rad wall on joint 2 (0.7 sin t) near asin(0.3/0.7) = 0.443 s
    lp = res.loops["ieaob1"]
    first = np.flatnonzero(lp.arrays["contact"][:, 1])[0]
    assert lp.arrays["t"][first] == pytest.approx(math.asin(0.3 / 0.7), abs=0.03)
    np.testing.assert_allclose(lp.arrays["te"][:, 1],
                               np.where(lp.arrays["q"][:, 1] > 0.3, 10.0 * (lp.arrays["q"][:, 1] - 0.3), 0.0))
    assert m["intervals"]["contact"][0][0] == pytest.approx(lp.arrays["t"][first])


def test_progress_bar_forced_and_silent():
    buf = io.StringIO()
    bar = ProgressBar(100, enabled="force", stream=buf, delay_s=0.0)
    bar.update(50, "ieaob1")
    bar.close()
    assert "50.0%" in buf.getvalue() and "ieaob1" in buf.getvalue()
    quiet = io.StringIO()                       # not a TTY: auto mode draws nothing
    bar = ProgressBar(100, enabled=True, stream=quiet, delay_s=0.0)
    bar.update(50)
    bar.close()
    assert quiet.getvalue() == ""
