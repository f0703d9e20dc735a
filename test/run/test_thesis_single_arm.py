"""Acceptance: the single-arm thesis scenarios (config/scenarios/), run whole, with the claims
the README reports. Each scenario runs once per module (fixtures) and several tests read it."""

import numpy as np
import pytest

from eaob_teleop.scenario import load_scenario
from eaob_teleop.models import make_model
from eaob_teleop.run import run_scenario

_CACHE: dict = {}


def _run(name: str, *overrides: str):
    key = (name, overrides)
    if key not in _CACHE:
        _CACHE[key] = run_scenario(load_scenario(name, list(overrides)), progress=False)
    return _CACHE[key]


def _est(result, name: str) -> dict:
    return result.metrics["estimators"][name]


def test_3_7_sim1_disturbed_ieaob_beats_every_baseline_by_3x():
    """IEAOB-1 force RMSE <= 0.3 x the best of Nicosia, RTOB, NDO, per joint, each observer in
    its own closed loop (10% parameter variation, noise N(0, 1e-4))."""
    res = _run("thesis_3_7_sim1_disturbed")
    ieaob = np.array(_est(res, "ieaob1")["force_rmse"])
    best = np.min([_est(res, b)["force_rmse"] for b in ("nicosia", "rtob", "ndo")], axis=0)
    assert res.metrics["stable"]
    assert np.all(ieaob <= 0.3 * best), (ieaob, best)
    # and the final parameter errors are reported (not asserted: at std 0.01 rad nothing converges)
    assert len(_est(res, "ieaob1")["theta_error_final"]) == 2
    assert len(_est(res, "ieaob1")["friction_error_final"]) == 4


def test_3_7_sim1_lownoise_contact_aware_q_identifies_theta_and_friction():
    res = _run("thesis_3_7_sim1_lownoise")
    on, off = _est(res, "ieaob1"), _est(res, "ieaob1_fixedq")
    assert res.metrics["stable"]
    assert np.max(np.abs(on["theta_error_final"])) <= 0.05
    assert np.max(np.abs(on["friction_error_final"])) <= 0.20
    # with the thesis' fixed Q (0.5 on a random-walk T_e) they do not converge
    assert (np.max(np.abs(off["theta_error_final"])) > 0.05
            or np.max(np.abs(off["friction_error_final"])) > 0.20)
    assert np.max(np.abs(off["friction_error_final"])) > 1.0      # vv2 ends an order of magnitude off
    # and the force estimate is better too
    assert np.all(np.array(on["force_rmse"]) < 0.6 * np.array(off["force_rmse"]))


def test_3_7_sim2_smooth_force_rmse_falls_strictly_with_order():
    res = _run("thesis_3_7_sim2_smooth")
    r1, r2, r3 = (np.array(_est(res, f"ieaob{n}")["force_rmse"]) for n in (1, 2, 3))
    assert res.metrics["stable"]
    assert np.all(r1 > r2) and np.all(r2 > r3), (r1, r2, r3)


def test_3_7_sim2_as_published_rmse_grows_with_order_on_link_1():
    """The thesis claims accuracy improves with the order; for the published 3 N m pulse and
    Table 3.2's Q (0.5 on every T_e-chain state) it does not: the README reports the numbers."""
    res = _run("thesis_3_7_sim2")
    r1, r2, r3 = (_est(res, f"ieaob{n}")["force_rmse"][0] for n in (1, 2, 3))
    assert res.metrics["stable"]
    assert r1 < r2 < r3


def test_3_8_4_as_published_diverges_and_contact_aware_variant_is_stable():
    published = _run("thesis_3_8_4")
    for n in (1, 2, 3):
        assert not _est(published, f"ieaob{n}")["stable"]          # README: diverge at 3.8-6.2 s
        assert _est(published, f"ieaob{n}")["t_end_s"] > 2.0        # only after the first 0.8 N m step
    variant = _run("thesis_3_8_4_contact")
    assert variant.metrics["stable"]
    for n in (1, 2, 3):
        assert _est(variant, f"ieaob{n}")["force_rmse"][0] < 0.2


def test_5_3_published_tuning_diverges_in_both_forms_at_the_same_time():
    res = _run("thesis_5_3_published")
    a, b = _est(res, "ieaob1"), _est(res, "ud_ieaob1")
    assert not a["stable"] and not b["stable"]
    assert a["t_end_s"] == pytest.approx(b["t_end_s"], abs=2e-3)


@pytest.fixture(scope="module")
def thesis_5_3():
    return _run("thesis_5_3")


def test_5_3_both_forms_stable_for_60_s(thesis_5_3):
    assert thesis_5_3.metrics["duration_s"] == pytest.approx(60.0)
    for name in ("ieaob1", "ud_ieaob1", "ud_ieaob1_rider"):
        e = _est(thesis_5_3, name)
        assert e["stable"], (name, e.get("failure"))
        assert e["t_end_s"] >= 59.99


def test_5_3_ud_form_equals_standard_on_the_same_data(thesis_5_3):
    """The rider runs the UD form on ieaob1's loop: every estimate component agrees to 1e-9
    relative to its own scale over the whole 60 s."""
    a = thesis_5_3.loops["ieaob1"].arrays
    b = thesis_5_3.loops["ud_ieaob1_rider"].arrays
    for key in ("est_q", "est_qd", "est_te", "est_theta", "est_vv", "est_vc", "est_p_diag"):
        A, B = np.atleast_2d(a[key].T).T, np.atleast_2d(b[key].T).T
        scale = np.abs(A).max(axis=0)
        assert np.max(np.abs(A - B).max(axis=0) / scale) < 1e-9, key


def test_5_3_theta_and_friction_move_toward_the_truth(thesis_5_3):
    """theta_2 and theta_3 are not separately identifiable on this trajectory (q2 and q3 follow
    the same 0.5 sin t, so cos 2q2 = cos 2q3); the identifiable measure is the inverse-dynamics
    error ||Y (theta_hat - theta)|| / ||Y theta|| along the recorded motion."""
    cfg = thesis_5_3.scenario
    model = make_model("phantom_omni_3dof")
    arr = thesis_5_3.loops["ieaob1"].arrays
    theta = np.asarray(cfg.data["plant"]["theta"], dtype=float)
    vv, vc = (np.asarray(cfg.data["plant"][k], dtype=float) for k in ("vv", "vc"))

    def id_error(theta_hat):
        num = den = 0.0
        for k in range(0, len(arr["q"]), 100):
            q, qd = arr["q"][k], arr["qd"][k]
            qdd = model.forward_dynamics(q, qd, arr["tau"][k] - arr["tf"][k] - arr["te"][k], theta)
            Y = model.regressor(q, qd, qdd)
            num += np.sum((Y @ (theta_hat - theta)) ** 2)
            den += np.sum((Y @ theta) ** 2)
        return np.sqrt(num / den)

    start, end = id_error(arr["est_theta"][0]), id_error(arr["est_theta"][-1])
    assert start == pytest.approx(0.2, abs=0.02)        # Table 5.1 is ~20 % off the truth
    assert end < 0.6 * start
    assert np.all(np.abs(arr["est_vv"][-1] / vv - 1) < 0.1)
    assert np.all(np.abs(arr["est_vc"][-1] / vc - 1) < 0.1)
