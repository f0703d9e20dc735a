"""config/urdf/planar_2dof.urdf, the robot of the URDF scenario files, is the planar_2dof model of
the planar scenarios (theta = [1.0, 2.0], l1 = l2 = 1 m, horizontal: g = 0): M(q), C(q, qd), g(q)
equal the closed form at random states within 1e-9, with every link estimated and with the
scenarios' estimated_links: [link2], and for the scenario files' own model_params."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from models_checks import rel_err

from eaob_teleop.models import make_model
from eaob_teleop.models.planar_2dof import THETA_3_29, Planar2Dof
from eaob_teleop.models.urdf import PLANAR_2DOF_URDF, UrdfModel
from eaob_teleop.scenario import load_scenario

URDF = Path(__file__).resolve().parents[2] / "config" / "urdf" / "planar_2dof.urdf"
CLOSED = Planar2Dof()                       # theta (3.29), l1 = l2 = 1 m: what the planar files use
TOL = 1e-9


def _states(count=200, seed=3281):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, 2), rng.normal(size=2) * 3.0, rng.normal(size=2) * 5.0


@pytest.mark.parametrize("links", [None, ["link2"]], ids=["all_links", "link2"])
def test_the_config_urdf_is_the_closed_form_arm(links):
    urdf = UrdfModel(str(URDF), estimated_links=links)
    th, tu = CLOSED.theta_nominal, urdf.theta_nominal
    np.testing.assert_array_equal(th, THETA_3_29)
    for q, qd, qdd in _states():
        assert np.max(np.abs(urdf.inertia(q, tu) - CLOSED.inertia(q, th))) < TOL
        assert np.max(np.abs(urdf.coriolis(q, qd, tu) - CLOSED.coriolis(q, qd, th))) < TOL
        assert np.max(np.abs(urdf.gravity(q, tu) - CLOSED.gravity(q, th))) < TOL
        assert np.max(np.abs(urdf.rnea(q, qd, qdd, tu) - CLOSED.rnea(q, qd, qdd, th))) < TOL
        assert rel_err(urdf.forward_dynamics(q, qd, qdd, tu), CLOSED.forward_dynamics(q, qd, qdd, th)) < TOL
        assert np.max(np.abs(urdf.fk(q)[:2] - CLOSED.fk(q))) < TOL and urdf.fk(q)[2] == 0.0
        assert np.max(np.abs(urdf.jacobian(q)[:2] - CLOSED.jacobian(q))) < TOL


def test_link2_theta_is_the_documented_point_mass():
    """[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] about joint 2: m2 = 2 kg at 1 m;
    the closed form's theta2 = m2 l2^2 is its I_zz."""
    urdf = UrdfModel(str(URDF), estimated_links=["link2"])
    np.testing.assert_allclose(urdf.theta_nominal, [2, 2, 0, 0, 0, 0, 2, 0, 0, 2], atol=1e-15)
    assert urdf.theta_names[-1] == "link2.Izz" and urdf.tool_frame == "tip"
    lo, hi = urdf.joint_limits()
    np.testing.assert_allclose(hi, [math.pi, math.pi]) and np.testing.assert_allclose(lo, -hi)


def test_the_config_urdf_has_the_dynamics_of_the_packaged_one():
    a, b = UrdfModel(str(URDF)), UrdfModel(PLANAR_2DOF_URDF)
    np.testing.assert_array_equal(a.theta_nominal, b.theta_nominal)
    for q, qd, _ in _states(20):
        np.testing.assert_array_equal(a.inertia(q, a.theta_nominal), b.inertia(q, b.theta_nominal))


@pytest.mark.parametrize("name", ["urdf_planar_2dof", "urdf_planar_2dof_bilateral"])
def test_the_scenario_files_build_this_model(name):
    cfg = load_scenario(name)
    assert cfg.data["model"] == "urdf" and Path(cfg.data["model_params"]["urdf"]) == URDF.resolve()
    model = cfg.build_model()
    assert isinstance(model, UrdfModel) and (model.n, model.n_theta) == (2, 10)
    same = make_model("urdf", urdf=str(URDF), estimated_links=["link2"])
    for q, qd, _ in _states(20):
        np.testing.assert_array_equal(model.inertia(q, model.theta_nominal), same.inertia(q, same.theta_nominal))
        assert np.max(np.abs(model.inertia(q, model.theta_nominal) - CLOSED.inertia(q, CLOSED.theta_nominal))) < TOL


def test_a_missing_urdf_names_the_path():
    with pytest.raises(ValueError, match=r"^urdf: no such file: /nonexistent/robot\.urdf$"):
        UrdfModel("/nonexistent/robot.urdf")
