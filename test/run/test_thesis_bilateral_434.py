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

from eaob_teleop.estimation import build_estimator
from eaob_teleop.models import make_model
from eaob_teleop.sim.plant import Plant

from bilateral_runs import run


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
    # NOT MET: with encoder noise N(0, 1e-5) and Tables 4.3/4.4 (R = 1e-5, Kf = 2) the EAOB scheme
    # diverges at 0.04 s (the force-estimate noise times Kf Kp M = 9e4 N m per N m, the tests at
    # the end of this file); reported without a crash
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


# --- why _param/_noise/_both do not reach the published result (measured) -----------------------
# A 1-DOF linearization of (4.8)-(4.10) at one contact direction: inertia M, joint wall stiffness
# k (T_e = k q_s; J^T diag(5, 5) J has eigenvalues up to 24 N m/rad at the final pose
# Z = (1.39, 1.39)), steady-state EAOB gains (theta fixed, state [q, qd, T_e], the ieaob_zoh
# prediction, Gamma = (I + F Ts / 2) Ts as (3.26b)), one step = measure, update, law, ZOH torque.

def _kgain(M, Qf, R, Ts=1e-3):
    import scipy.linalg as sl
    A = np.array([[1, Ts, -Ts ** 2 / (2 * M)], [0, 1, -Ts / M], [0, 0, 1.0]])
    F = np.array([[0, 1, 0], [0, 0, -1 / M], [0, 0, 0.0]])
    G = (np.eye(3) + F * Ts / 2) * Ts
    H = np.array([[1.0, 0, 0]])
    P = sl.solve_discrete_are(A.T, H.T, G @ np.diag([1e-10, 1e-10, Qf]) @ G.T, np.array([[R]]))
    return (P @ H.T / (H @ P @ H.T + R)).ravel()


def _loop_growth(M=9.0, k=24.0, Kf=0.5, Kfi=1.4, Qm=0.025, Qs=3.0, R=1e-7, true_force=False, Ts=1e-3):
    """Largest closed-loop growth rate Re(s) (1/s) of the linearized 1-DOF pair."""
    Kv, Kp, Ksv, Ksp = 200.0, 5000.0, 40.0, 400.0
    Km, Ks = _kgain(M, Qm, R), _kgain(M, Qs, R)

    def kf(x, Tc, K, y):
        qdd = (Tc - x[2]) / M
        p = np.array([x[0] + x[1] * Ts + Ts ** 2 / 2 * qdd, x[1] + qdd * Ts, x[2]])
        return p + K * (y - p[0])

    def step(z):
        qm, vm, qs, vs, xm, xs, I = z[0], z[1], z[2], z[3], z[4:7], z[7:10], z[10]
        te_m, te_s = (0.0, k * qs) if true_force else (xm[2], xs[2])
        err = -te_m - te_s                                   # J^T (f_h_hat - f_e_hat), f_h = 0
        I = I + err * Ts
        a = -Kv * xm[1] + Kp * (Kf * err + Kfi * I - xm[0])  # (4.9)
        Tm = M * a + te_m                                    # (4.8a)
        Tsl = M * (a + Ksv * (xm[1] - xs[1]) + Ksp * (xm[0] - xs[0])) + te_s   # (4.8b), (4.10)
        um, us = Tm / M, (Tsl - k * qs) / M
        qm2, vm2 = qm + vm * Ts + Ts ** 2 / 2 * um, vm + um * Ts
        qs2, vs2 = qs + vs * Ts + Ts ** 2 / 2 * us, vs + us * Ts
        return np.r_[qm2, vm2, qs2, vs2, kf(xm, Tm, Km, qm2), kf(xs, Tsl, Ks, qs2), I]

    A = np.column_stack([step(e) for e in np.eye(11)])
    return float(np.max(np.log(np.abs(np.linalg.eigvals(A)))) / Ts)


def test_4_3_4_force_loop_through_the_eaob_estimate_is_unstable_at_the_contact_stiffness():
    # with the TRUE forces the PI force loop (4.9b) is stable up to the contact stiffness for both
    # Kf (measured growth -2.6 / -0.69 1/s at k = 24), through the slave EAOB's force estimate (a
    # 3rd-order low-pass at (Q_f / (M^2 R))^(1/6): 8.5 rad/s Table 4.1, 2.1 rad/s Table 4.3) it is
    # unstable from k ~ 3-6 N m/rad on (measured +5.8 1/s Table 4.1 Kf 0.5, +2.9 1/s Table 4.3
    # Kf 2 at k = 24) and for EVERY scaling of Q (1e-3 .. 1e6: the pole scales with the
    # estimator's bandwidth, about (0.4 + 1j) w_o): no reading of Q/R closes this loop at Kf k = 12 / 48
    for Kf in (0.5, 2.0):
        assert _loop_growth(Kf=Kf, true_force=True) < -0.5
    assert _loop_growth(k=1.0) < 0.0                                  # soft contact: stable
    assert _loop_growth(k=24.0) > 4.0                                 # Table 4.1, Kf 0.5
    assert _loop_growth(k=24.0, Kf=2.0, Qs=0.08, R=1e-5) > 2.0        # Table 4.3, Kf 2
    growth = [_loop_growth(k=24.0, Qm=0.025 * s, Qs=3.0 * s) for s in (1e-3, 1.0, 1e3, 1e6)]
    assert min(growth) > 1.0 and growth == sorted(growth)             # faster estimator: worse


def test_4_3_4_clean_case_rests_on_theta_adaptation():
    # the clean file with theta fixed at the truth (Q_theta = P0_theta = 0 on both sides) diverges
    # (measured: 2.54 s), as the linearization above predicts; with Table 4.1's Q_theta (0.3 /
    # 5.0) the theta states act as extra disturbance channels and the run stays bounded
    r = run("thesis_4_3_4",
            "estimators.master.Q=[1e-10,1e-10,1e-10,1e-10,0,0,0.025,0.025]",
            "estimators.master.P0=[1e-4,1e-4,1e-4,1e-4,0,0,1e-2,1e-2]",
            "estimators.slave.Q=[1e-10,1e-10,1e-10,1e-10,0,0,3,3]",
            "estimators.slave.P0=[1e-4,1e-4,1e-4,1e-4,0,0,5,5]")
    assert r.metrics["stable"] is False and 1.0 < r.t_end_s < 6.0


def test_4_3_4_table_4_3_filter_does_not_settle_without_noise():
    # Table 4.3's own filter (R = 1e-5, slave Q_f (0.08, 0.7)) and Kf = 2, encoders EXACT: stable
    # but |T_h - T_e| swings to (5.2, 2.7) N m in the last 2 s; so no reading of the noise level
    # (measured: var 1e-10, i.e. std 1e-5 as MATLAB normrnd would take it, diverges at 10.1 s;
    # 1e-8 swings 5.2 N m; 1e-7, 1e-6 diverge at 6.6, 8.2 s; 1e-5 at 0.04 s) can reproduce 4.9-4.12
    r = run("thesis_4_3_4_noise", "sensor.master.noise_var=0", "sensor.slave.noise_var=0")
    assert r.metrics["stable"] and r.t_end_s == pytest.approx(12.0)
    dT, _ = _last(r)
    assert np.max(dT) > 2.0


def test_4_3_4_noise_on_the_slave_encoder_alone_diverges():
    # the fast (0.04 s) divergence: the force estimate enters the position set point with Kf and
    # is tracked at Kp = 5000 1/s^2 through M ~ 9: Kf Kp M = 9e4 N m of torque per N m of force
    # estimate error; while P(f) is still near P0 (1 on the slave) the encoder noise moves T_e_hat
    # by O(1) N m (measured |tau| 1e3-1e4 N m within 50 ms). Slave noise alone: diverges
    # (measured 0.079 s); master noise alone survives 12 s (|T_h - T_e| up to 5.4 N m)
    r = run("thesis_4_3_4_noise", "sensor.master.noise_var=0")
    assert r.metrics["stable"] is False and r.t_end_s < 0.5
