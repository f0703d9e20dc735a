"""make_model: the registry of eaob_teleop.models."""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.errors import ConfigError
from eaob_teleop.models import (
    MODEL_NAMES,
    PhantomOmni2Dof,
    PhantomOmni3Dof,
    Planar2Dof,
    RobotModel,
    Rotary1Dof,
    UrdfModel,
    make_model,
)
from eaob_teleop.models.urdf import PLANAR_2DOF_URDF


def test_names():
    assert MODEL_NAMES == (
        "rotary_1dof",
        "planar_2dof",
        "phantom_omni_3dof",
        "phantom_omni_2dof",
        "urdf",
    )


@pytest.mark.parametrize(
    "name, cls, n, n_theta",
    [
        ("rotary_1dof", Rotary1Dof, 1, 1),
        ("planar_2dof", Planar2Dof, 2, 2),
        ("phantom_omni_3dof", PhantomOmni3Dof, 3, 10),
        ("phantom_omni_2dof", PhantomOmni2Dof, 2, 8),
    ],
)
def test_builds_each_analytic_model(name, cls, n, n_theta):
    model = make_model(name)
    assert type(model) is cls and isinstance(model, RobotModel)
    assert (model.name, model.n, model.n_theta) == (name, n, n_theta)


def test_kwargs_reach_the_constructor():
    assert make_model("rotary_1dof", theta=[1.0]).theta_nominal.tolist() == [1.0]
    assert make_model("planar_2dof", link_lengths=(0.5, 0.4)).link_lengths == (0.5, 0.4)
    urdf = make_model("urdf", urdf=PLANAR_2DOF_URDF, estimated_links=["link1"])
    assert type(urdf) is UrdfModel and urdf.n_theta == 10
    np.testing.assert_array_equal(urdf.theta_nominal[[0, 9]], [1.0, 1.0])


def test_unknown_name_is_a_value_error_naming_it_and_the_known_ones():
    with pytest.raises(ValueError) as info:
        make_model("phantom_omni_4dof")
    assert isinstance(info.value, ConfigError)
    text = str(info.value)
    assert "'phantom_omni_4dof'" in text
    for name in MODEL_NAMES:
        assert name in text


def test_bad_keyword_is_a_type_error():
    with pytest.raises(TypeError):
        make_model("rotary_1dof", link_lengths=(1.0, 1.0))
