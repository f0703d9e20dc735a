"""The extra (5.15) readings of a bilateral run: delayed / displayed torque, mean square, and the
P+d error split (eaob_teleop.run.metrics.delayed_torque_readings, pd_contact_error_terms)."""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.run.metrics import (delayed_torque_readings, four_channel_contact_error_terms,
                                 pd_contact_error_terms)


def test_delayed_torque_readings_use_the_packet_send_sample():
    T = 10
    te = np.arange(T, dtype=float)[:, None]            # T_e(k) = k
    th = te + 1.0                                      # T_h(t) - T_e(t) = 1 everywhere
    seq = np.arange(T) - 2                             # the master holds the packet sent 2 samples ago
    contact = np.zeros(T, dtype=bool)
    contact[4:8] = True
    out = delayed_torque_readings(th, te, th + 0.5, te, contact, seq)
    # T_h(t) - T_e(t - 2 samples) = (k + 1) - (k - 2) = 3; estimates: 3.5; same-time MSE: 1
    assert out["torque_rms_contact_delayed"] == pytest.approx([3.0])
    assert out["torque_rms_contact_displayed"] == pytest.approx([3.5])
    assert out["torque_ms_contact"] == pytest.approx([1.0])
    # rows before the first packet are left out, no contact gives null
    seq[:6] = -1
    out = delayed_torque_readings(th, te, th, te, contact, seq)
    assert out["torque_rms_contact_delayed"] == pytest.approx([3.0])
    none = delayed_torque_readings(th, te, th, te, np.zeros(T, dtype=bool), seq)
    assert none["torque_rms_contact_delayed"] == [None] and none["torque_ms_contact"] == [None]


def test_pd_error_terms_add_up():
    rng = np.random.default_rng(0)
    T, n = 50, 2
    K, P = np.diag([0.8, 0.5]), np.diag([2.0, 1.0])
    qd_m, qd_s, q_m, q_s, q_sr, q_mr = (rng.normal(size=(T, n)) for _ in range(6))
    damp = qd_m @ K.T + qd_s @ K.T
    coup = (q_m - q_sr) @ P.T + (q_s - q_mr) @ P.T
    err = damp + coup + 0.01                            # a constant 0.01 N m "rest"
    c = np.ones(T, dtype=bool)
    out = pd_contact_error_terms(err, c, K_m=K, K_s=K, P_m=P, P_s=P, qd_m=qd_m, qd_s=qd_s,
                                 q_m=q_m, q_s=q_s, q_s_recv=q_sr, q_m_recv=q_mr)
    assert out["rest"] == pytest.approx([0.01, 0.01])
    assert out["damping"] == pytest.approx(np.sqrt(np.mean(damp ** 2, axis=0)).tolist())
    assert out["coupling"] == pytest.approx(np.sqrt(np.mean(coup ** 2, axis=0)).tolist())
    assert out["total"] == pytest.approx(np.sqrt(np.mean(err ** 2, axis=0)).tolist())


def test_four_channel_error_terms_add_up_and_bound_by_the_mean():
    rng = np.random.default_rng(1)
    T = 200
    t = np.arange(T) * 1e-3
    terms = {k: rng.normal(size=(T, 1)) for k in ("inertia", "force", "anchoring")}
    terms["inertia"][40:120] += 3.0                     # a net push inside the contact
    err = sum(terms.values()) + 0.02                    # a constant 0.02 N m "rest"
    c = np.zeros(T, dtype=bool)
    c[40:120] = True
    out = four_channel_contact_error_terms(err, c, terms, [[t[40], t[119]]], t)
    assert out["rest"] == pytest.approx([0.02])
    for k, v in terms.items():
        assert out[k] == pytest.approx([float(np.sqrt(np.mean(v[c] ** 2)))])
    floor = out["inertia_floor"][0][0]
    assert floor == pytest.approx(abs(float(np.mean(terms["inertia"][40:120]))))
    assert 2.5 < floor <= out["inertia"][0]             # Cauchy-Schwarz: |mean| <= RMS
