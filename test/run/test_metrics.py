"""Metrics on synthetic arrays with known RMSE and intervals."""

import json
import math

import numpy as np
import pytest

from eaob_teleop.run.metrics import (
    contact_intervals,
    estimator_metrics,
    json_safe,
    masked_rmse,
    merge_intervals,
    relative_error,
    rmse,
)


def test_rmse_known_values():
    err = np.array([[1.0, 0.0], [-1.0, 2.0], [1.0, 0.0], [-1.0, 2.0]])
    np.testing.assert_allclose(rmse(err), [1.0, math.sqrt(2.0)])
    t = np.linspace(0, 2 * np.pi, 100001)
    assert rmse(3.0 * np.sin(t)) == pytest.approx(3.0 / math.sqrt(2.0), rel=1e-4)


def test_masked_rmse_per_column_and_empty():
    err = np.array([[1.0, 10.0], [3.0, 20.0], [5.0, 30.0]])
    mask = np.array([[True, False], [True, False], [False, False]])
    out = masked_rmse(err, mask)
    assert out[0] == pytest.approx(math.sqrt((1 + 9) / 2))
    assert math.isnan(out[1])
    np.testing.assert_allclose(masked_rmse(err, np.array([False, True, True])),
                               [math.sqrt((9 + 25) / 2), math.sqrt((400 + 900) / 2)])


def test_contact_intervals_known():
    t = np.arange(10) * 0.1
    m = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], dtype=bool)
    assert contact_intervals(t, m) == [[0.1, 0.2], [0.5, 0.5], [0.8, 0.9]]
    # one free sample (0.3 s: 0.1 s of free motion) is merged with merge_gap_s = 0.1, three are not
    m_gap = np.array([0, 1, 1, 0, 1, 0, 0, 0, 1, 1], dtype=bool)
    assert contact_intervals(t, m_gap, merge_gap_s=0.1) == [[0.1, 0.4], [0.8, 0.9]]
    assert contact_intervals(t, m_gap, merge_gap_s=0.3) == [[0.1, 0.9]]
    assert len(contact_intervals(t, m_gap, merge_gap_s=0.05)) == 3
    # 2-D mask: any joint
    m2 = np.zeros((10, 2), dtype=bool)
    m2[2:4, 0] = True
    m2[3:6, 1] = True
    assert contact_intervals(t, m2) == [[pytest.approx(0.2), pytest.approx(0.5)]]
    assert contact_intervals(t, np.zeros(10, dtype=bool)) == []
    assert contact_intervals(t, np.ones(10, dtype=bool)) == [[0.0, pytest.approx(0.9)]]


def test_merge_intervals():
    assert merge_intervals([[5, 6], [1, 2], [2.5, 3], [1.5, 2.2]], gap=0.4) == [[1, 3], [5, 6]]
    assert merge_intervals([[1, 2], [3, 4]]) == [[1, 2], [3, 4]]


def test_relative_error():
    np.testing.assert_allclose(relative_error([1.1, -2.2, 0.5], [1.0, -2.0, 0.0]), [0.1, -0.1, 0.5])


def _synthetic(T=1001):
    t = np.linspace(0.0, 1.0, T)
    n = 2
    te = np.zeros((T, n))
    contact = np.zeros((T, n), dtype=bool)
    contact[200:400, 0] = True
    te[200:400, 0] = 2.0
    est_te = te.copy()
    est_te[:, 0] += 0.1            # constant 0.1 error on joint 1 everywhere
    est_te[200:400, 1] = -0.3      # joint 2: error only where joint 1 is in contact
    q_d = np.zeros((T, n))
    q = np.full((T, n), 0.01)      # 0.01 rad tracking error everywhere
    tau = te + 0.5                 # T_c - T_e = 0.5
    rec = {"t": t, "q_d": q_d, "q": q, "qd": np.zeros((T, n)), "te": te, "tau": tau,
           "contact": contact, "est_q": q + 0.001, "est_qd": np.zeros((T, n)), "est_te": est_te,
           "est_theta": np.tile([1.1, 1.8], (T, 1)), "est_vv": np.tile([0.1, 0.2], (T, 1)),
           "est_vc": np.tile([0.01, 0.0], (T, 1)), "est_nis": np.ones(T),
           "est_contact": contact[:, 0].copy()}
    return rec


def test_estimator_metrics_known():
    rec = _synthetic()
    m = estimator_metrics(rec, theta_true=[1.0, 2.0], vv_true=[0.1, 0.1], vc_true=[0.01, 0.02],
                          estimates_theta=True, estimates_friction=True)
    assert m["side"] == "arm"
    frac = 200 / 1001
    assert m["force_rmse"][0] == pytest.approx(0.1)
    assert m["force_rmse"][1] == pytest.approx(0.3 * math.sqrt(frac))
    assert m["te_rmse_contact"][0] == pytest.approx(0.1)
    assert m["te_rmse_contact"][1] is None          # joint 2 never in contact
    assert m["te_rmse_free"] == [pytest.approx(0.1), pytest.approx(0.0)]
    assert m["position_rmse_estimate"] == [pytest.approx(0.001), pytest.approx(0.001)]
    assert m["theta_error_final"] == [pytest.approx(0.1), pytest.approx(-0.1)]
    assert m["friction_error_final"] == [pytest.approx(0.0), pytest.approx(1.0),
                                         pytest.approx(0.0), pytest.approx(-1.0)]
    assert m["tracking"]["position_rms_free"] == [pytest.approx(0.01), pytest.approx(0.01)]
    assert m["tracking"]["torque_rms_contact"] == [pytest.approx(0.5), None]
    assert m["contact_intervals"] == [[pytest.approx(0.2), pytest.approx(0.399)]]
    assert m["contact_flag"]["agreement"] == 1.0
    json.dumps(m, allow_nan=False)


def test_estimator_metrics_null_when_not_estimated():
    m = estimator_metrics(_synthetic(), theta_true=[1.0, 2.0], vv_true=[0.1, 0.1], vc_true=[0.0, 0.0])
    assert m["theta_error_final"] is None and m["friction_error_final"] is None


def test_json_safe():
    out = json_safe({"a": [1.0, float("nan"), np.float64(2.0)], "b": np.array([np.inf, 3]), "c": np.bool_(True),
                     "d": np.int64(4)})
    assert out == {"a": [1.0, None, 2.0], "b": [None, 3.0], "c": True, "d": 4}
    json.dumps(out, allow_nan=False)
