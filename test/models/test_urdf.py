"""UrdfModel: pinocchio-backed dynamics, regressor of chosen links, derivatives, kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from models_checks import (
    central_diff,
    coriolis_error,
    gravity_error,
    inertia_dot_error,
    kinematics_errors,
    linearization_errors,
    rel_err,
    rnea_derivative_errors,
    rnea_reference,
    sample_states,
    skew_error,
)

from eaob_teleop.models.urdf import DYNAMIC_PARAMETER_NAMES, PLANAR_2DOF_URDF, UrdfModel

# a spatial 3-joint arm (yaw, pitch, pitch) with full inertia tensors and a welded tool mass
ARM3_XML = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"/>
  <joint name="yaw" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="5"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.01 0 0.1" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.004" ixy="0.0001" ixz="0.0002" iyy="0.005" iyz="0.0" izz="0.002"/></inertial>
  </link>
  <joint name="pitch1" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.2" rpy="0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="5"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.15 0.01 0" rpy="0 0.2 0"/><mass value="0.8"/>
      <inertia ixx="0.0005" ixy="0.00002" ixz="0.0" iyy="0.006" iyz="0.00001" izz="0.006"/>
    </inertial>
  </link>
  <joint name="pitch2" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="5"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.1 0.02 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/><child link="tool"/><origin xyz="0.25 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/></inertial>
  </link>
</robot>
"""


def battery(model, seed: int, count: int = 25) -> None:
    """Identity checks shared with the analytic models (theta +-5%: physically plausible)."""
    for q, qd, qdd, tau, th in sample_states(
        model, np.random.default_rng(seed), count, theta_spread=0.05
    ):
        M = model.inertia(q, th)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0
        assert skew_error(model, q, qd, th) < 1e-12
        assert inertia_dot_error(model, q, qd, th) < 1e-6
        assert coriolis_error(model, q, qd, th) < 1e-6
        # rnea = Y theta + tau_fixed (1e-12 relative)
        ref = rnea_reference(model, q, qd, qdd, th)
        assert rel_err(model.rnea(q, qd, qdd, th), ref) < 1e-12
        assert (
            rel_err(model.regressor(q, qd, qdd) @ th + model.fixed_torque(q, qd, qdd), ref) < 1e-12
        )
        eq, eqd = rnea_derivative_errors(model, q, qd, qdd, th)
        assert eq < 1e-6 and eqd < 1e-6
        assert gravity_error(model, q, th) < 1e-6
        e = linearization_errors(model, q, qd, tau, th)
        assert e["qdd"] < 1e-10 and e["forward_dynamics"] < 1e-10
        assert e["Minv"] < 1e-10 and e["Minv_sym"] == 0.0
        assert e["dtau_dq"] < 1e-6 and e["dtau_dqd"] < 1e-6
        assert e["Y_fd"] < 1e-6 and e["Y_regressor"] < 1e-12
        err, shape = kinematics_errors(model, q)
        assert shape == (3, model.n) and err < 1e-8


def test_planar_urdf_structure():
    model = UrdfModel(PLANAR_2DOF_URDF)
    assert (model.n, model.n_theta) == (2, 20)
    assert model.estimated_links == ["link1", "link2"] and model.tool_frame == "tip"
    assert model.joint_names == ["joint1", "joint2"]
    assert (
        model.theta_names[:2] == ["link1.m", "link1.mcx"] and model.theta_names[-1] == "link2.Izz"
    )
    # point masses at the tips: [m, m l, 0, 0, 0, 0, m l^2, 0, 0, m l^2] per link, l = 1 m
    np.testing.assert_array_equal(
        model.theta_nominal, [1, 1, 0, 0, 0, 0, 1, 0, 0, 1, 2, 2, 0, 0, 0, 0, 2, 0, 0, 2]
    )
    lo, hi = model.joint_limits()
    np.testing.assert_allclose(hi, [np.pi, np.pi])
    np.testing.assert_allclose(lo, -hi)
    np.testing.assert_allclose(model.fk(np.zeros(2)), [2.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(
        model.gravity(np.array([0.3, 0.4]), model.theta_nominal), [0, 0], atol=1e-15
    )


@pytest.mark.parametrize("links", [None, ["link2"]], ids=["all", "link2"])
def test_planar_urdf_battery_with_in_plane_gravity(links):
    """Gravity along -y (a vertical arm) so that g and U are not zero."""
    battery(UrdfModel(PLANAR_2DOF_URDF, estimated_links=links, gravity=(0.0, -9.81, 0.0)), seed=11)


@pytest.mark.parametrize(
    "links", [None, ["link2"], ["link3", "link1"]], ids=["all", "link2", "link3_link1"]
)
def test_spatial_arm_battery(links):
    battery(UrdfModel(ARM3_XML, estimated_links=links), seed=12)


def test_subset_regressor_and_fixed_part():
    """Only link2 estimated: Y is the link2 block of pinocchio's regressor, tau_fixed is the rest
    at URDF values, and Y = d rnea / d theta by central differences (1e-6)."""
    full = UrdfModel(ARM3_XML)
    sub = UrdfModel(ARM3_XML, estimated_links=["link2"])
    assert sub.n_theta == 10 and sub.theta_names == [f"link2.{p}" for p in DYNAMIC_PARAMETER_NAMES]
    np.testing.assert_array_equal(sub.theta_nominal, full.theta_nominal[10:20])
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=3)
        Y_all = pin.computeJointTorqueRegressor(
            full.pin_model, full.pin_model.createData(), q, qd, qdd
        )
        np.testing.assert_array_equal(sub.regressor(q, qd, qdd), Y_all[:, 10:20])
        fixed = Y_all[:, :10] @ full.theta_nominal[:10] + Y_all[:, 20:] @ full.theta_nominal[20:]
        np.testing.assert_allclose(sub.fixed_torque(q, qd, qdd), fixed, rtol=1e-12, atol=1e-14)
        theta = sub.theta_nominal * rng.uniform(0.9, 1.1, 10)
        fd = central_diff(lambda th: sub.rnea(q, qd, qdd, th), theta)
        assert rel_err(sub.regressor(q, qd, qdd), fd, floor=1.0) < 1e-6
        # the non-estimated links did not change: the full model at [URDF, theta, URDF] agrees
        full_theta = full.theta_nominal.copy()
        full_theta[10:20] = theta
        assert rel_err(sub.rnea(q, qd, qdd, theta), full.rnea(q, qd, qdd, full_theta)) < 1e-12


def test_welded_tool_is_merged_into_its_joint():
    """pinocchio merges the fixed 'tool' link into pitch2's inertia: estimating link3 estimates
    link3 + tool (mass 0.6), and naming both is an error."""
    model = UrdfModel(ARM3_XML, estimated_links=["link3"])
    assert model.theta_nominal[0] == pytest.approx(0.6, rel=1e-12)
    with pytest.raises(ValueError, match="same joint"):
        UrdfModel(ARM3_XML, estimated_links=["link3", "tool"])


def test_theta_cache_follows_theta():
    """Each call uses its own theta: A, then B, then A again gives A's M exactly."""
    model = UrdfModel(ARM3_XML)
    q = np.array([0.2, -0.4, 0.9])
    a = model.theta_nominal
    b = a * 1.1
    Ma = model.inertia(q, a)
    Mb = model.inertia(q, b)
    np.testing.assert_allclose(Mb, 1.1 * Ma, rtol=1e-12)  # M is linear in theta
    np.testing.assert_array_equal(model.inertia(q, a), Ma)
    np.testing.assert_array_equal(model.theta_nominal, a)


def test_tool_frame_and_kinematics():
    model = UrdfModel(ARM3_XML, tool_frame="link2")
    assert model.tool_frame == "link2"
    # link2's origin: 0.05 + 0.2 above the base, independent of the pitch joints
    np.testing.assert_allclose(model.fk(np.array([0.7, 0.3, -0.2])), [0.0, 0.0, 0.25], atol=1e-15)
    default = UrdfModel(ARM3_XML)
    assert default.tool_frame == "tool"
    np.testing.assert_allclose(default.fk(np.zeros(3)), [0.55, 0.0, 0.25], atol=1e-15)


def test_errors():
    with pytest.raises(ValueError, match="unknown link 'nope'"):
        UrdfModel(PLANAR_2DOF_URDF, estimated_links=["nope"])
    with pytest.raises(ValueError, match="fixed to the base"):
        UrdfModel(PLANAR_2DOF_URDF, estimated_links=["base_link"])
    with pytest.raises(ValueError, match="tool_frame: unknown frame .nope."):
        UrdfModel(PLANAR_2DOF_URDF, tool_frame="nope")
    with pytest.raises(ValueError, match="no such file"):
        UrdfModel("/nonexistent/robot.urdf")
    with pytest.raises(ValueError, match="theta must have 20"):
        UrdfModel(PLANAR_2DOF_URDF, theta=np.ones(3))
    continuous = ARM3_XML.replace('name="yaw" type="revolute"', 'name="yaw" type="continuous"')
    with pytest.raises(ValueError, match="nq == nv"):
        UrdfModel(continuous)
