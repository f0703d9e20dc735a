"""Acceptance tests of thesis 4.3.4 (EAOB force-position (4.8)-(4.10), Tables 4.1-4.4) and the
Nicosia comparison, full runs (config/scenarios/thesis_4_3_4*.yaml).

The EAOB runs as kind ``ieaob_zoh`` (the exact ZOH position prediction); the printed Euler step
(3.27a), kind ``ieaob``, diverges in this disturbance-observer loop (the regression tests below).
Published claims that are NOT reached are marked NOT MET with the measured value
(config/scenarios/README.md "Findings", 4.3.4, says why).
"""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.config import load_scenario
from eaob_teleop.estimation import build_estimator
from eaob_teleop.models import make_model
from eaob_teleop.sim.bilateral import run_bilateral
from eaob_teleop.sim.plant import Plant

_cache: dict = {}


def run(name, *overrides):
    key = (name,) + overrides
    if key not in _cache:
        _cache[key] = run_bilateral(load_scenario(name, list(overrides)), progress=False)
    return _cache[key]


def _last(r, seconds=2.0):
    a_m, a_s = r.loops["master"].arrays, r.loops["slave"].arrays
    m = r.t >= r.t[-1] - seconds
    return (np.abs(a_m["th"][m] - a_s["te_env"][m]).max(axis=0),
            np.abs(a_m["q"][m] - a_s["q"][m]).max(axis=0))


def _task_forces(r):
    model = make_model("planar_2dof")
    a_m, a_s = r.loops["master"].arrays, r.loops["slave"].arrays
    f_h = np.linalg.solve(model.jacobian(a_m["q"][-1]).T, a_m["th"][-1])
    f_e = np.linalg.solve(model.jacobian(a_s["q"][-1]).T, a_s["te_env"][-1])
    return f_h, f_e


def test_zoh_prediction_is_exact_for_a_held_torque():
    # free planar arm at rest, constant torque: the ZOH prediction leaves (almost) no innovation,
    # the Euler (3.27a) one leaves Ts^2/2 qdd per step, which a DOB law feeds back through T_e_hat
    model = make_model("planar_2dof")
    kw = dict(order=1, estimate_friction=False, R=[1e-7, 1e-7])
    est = {k: build_estimator(k, model, **kw) for k in ("ieaob", "ieaob_zoh")}
    plant = Plant(model, [1.0, 2.0], [0, 0], [0, 0], [0.3, 0.5], substeps=8)
    tau = np.array([1.0, 0.3])
    innov = {k: [] for k in est}
    prev = np.zeros(2)
    for k in range(30):
        y = plant.q.copy()
        for name, e in est.items():
            innov[name].append(float(np.abs(e.step(y, prev, 1e-3).innovation).max()))
        plant.step(tau, 1e-3)
        prev = tau
    # measured: ZOH <= 3e-12 rad, Euler 1.5e-7 ... 5e-7 rad (Ts^2/2 qdd, growing with the lag)
    assert max(innov["ieaob_zoh"][1:6]) < 1e-10
    assert min(innov["ieaob"][1:6]) > 1e-7


def test_4_3_4_printed_euler_eaob_diverges():
    # regression: the printed discretization (kind ieaob) diverges in this loop (measured: plant
    # state non-finite after 0.368 s with this file's Q/P0; 0.134 s with the [q, qd, f, theta]
    # reading of Table 4.1), while the same file with ieaob_zoh runs 12 s (next test)
    r = run("thesis_4_3_4", "estimators.master.kind=ieaob", "estimators.slave.kind=ieaob")
    assert r.metrics["stable"] is False and r.t_end_s < 0.5


def test_4_3_4_clean_eaob_converges():
    r = run("thesis_4_3_4")
    m = r.metrics
    assert m["stable"] and r.t_end_s == pytest.approx(12.0)
    a_m, a_s = r.loops["master"].arrays, r.loops["slave"].arrays
    assert np.max(a_m["q"][:, 0]) > 0.5 and np.max(np.abs(a_s["te_env"])) > 1.0   # it moves, pushes
    dT, dq = _last(r)
    # last 2 s: |T_h - T_e| reached (0.145, 0.081) N m, |q_m - q_s| (1.4e-4, 3.4e-4) rad
    assert np.all(dT < 0.25) and np.all(dq < 1e-3)
    f_h, f_e = _task_forces(r)
    np.testing.assert_allclose(f_h, [2.0, 2.0], atol=1e-3)
    np.testing.assert_allclose(f_e, [2.0, 2.0], atol=0.15)   # reached (1.94, 2.008) N
    te_m = m["estimators"]["master_eaob"]["theta_error_final"]
    te_s = m["estimators"]["slave_eaob"]["theta_error_final"]
    # "almost remain at 1.0 and 2.0": reached master (-1.4, -4.3) %, slave (-9.7, -9.7) %
    assert max(map(abs, te_m)) < 0.06 and max(map(abs, te_s)) < 0.12


def test_4_3_4_param_stable_theta_not_converged():
    r = run("thesis_4_3_4_param")
    m = r.metrics
    assert m["stable"] and r.t_end_s == pytest.approx(12.0)
    dT, dq = _last(r)
    assert np.all(dq < 0.02)                    # slave follows: reached (5.0e-3, 8.7e-3) rad
    # NOT MET: f_h = f_e at steady state (reached: |T_h - T_e| up to (4.8, 2.5) N m in the
    # last 2 s, the loop swings) and theta (1.2, 2.4) -> (1.0, 2.0): reached master
    # (-6.2, -11.7) %, slave (-30, -26) % at 12 s (Q_theta = 1.0 lets the slave's theta drift)
    assert np.all(dT < 6.0)
    te_m = m["estimators"]["master_eaob"]["theta_error_final"]
    te_s = m["estimators"]["slave_eaob"]["theta_error_final"]
    assert max(map(abs, te_m)) < 0.15 and max(map(abs, te_s)) < 0.4


@pytest.mark.parametrize("name", ["thesis_4_3_4_noise", "thesis_4_3_4_both"])
def test_4_3_4_noise_cases_diverge(name):
    # NOT MET: with encoder noise N(0, 1e-5) (std 3.2 mrad through the Kp = 5000 inner loop,
    # Kf = 2) the EAOB scheme diverges at 0.04 s; reported without a crash
    r = run(name)
    assert r.metrics["stable"] is False and "divergence_bound" in r.metrics["failure"]
    assert r.t_end_s < 0.2


def test_4_3_4_nicosia_vs_eaob():
    rn, re = run("thesis_4_3_4_nicosia"), run("thesis_4_3_4")
    mn = rn.metrics
    assert mn["stable"] and rn.t_end_s == pytest.approx(12.0)
    a_m, a_s = rn.loops["master"].arrays, rn.loops["slave"].arrays
    assert np.max(a_m["q"][:, 0]) > 0.5 and np.max(a_s["q"][:, 0]) > 0.5
    assert mn["intervals"]["contact"] and np.max(np.abs(a_s["te_env"])) > 1.0
    dTn, dqn = _last(rn)
    dTe, dqe = _last(re)
    # clean case, last 2 s: Nicosia |T_h - T_e| reached (0.032, 0.022) N m, |q_m - q_s| up to
    # 0.015 rad; EAOB (0.145, 0.081) N m and 3.4e-4 rad: the EAOB tracks position ~45x closer,
    # Nicosia balances the forces ~3x closer (no parameter variation: the thesis' "both effective")
    assert np.all(dTn < 0.1) and np.max(dqn) < 0.03
    assert np.max(dqe) < np.max(dqn) / 10
