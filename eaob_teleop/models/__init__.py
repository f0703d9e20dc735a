"""Robot dynamics and kinematics: one module per model, all behind :class:`RobotModel`.

``make_model(name, **kwargs)`` builds a model by the name scenario files use
(``model: phantom_omni_3dof``); the keyword arguments go to the model's constructor.
"""

from __future__ import annotations

from collections.abc import Callable

from eaob_teleop.errors import ConfigError
from eaob_teleop.models.base import Linearization, RobotModel, friction_torque
from eaob_teleop.models.phantom_omni_2dof import PhantomOmni2Dof
from eaob_teleop.models.phantom_omni_3dof import PhantomOmni3Dof
from eaob_teleop.models.planar_2dof import Planar2Dof
from eaob_teleop.models.rotary_1dof import Rotary1Dof

__all__ = [
    "MODEL_NAMES",
    "Linearization",
    "PhantomOmni2Dof",
    "PhantomOmni3Dof",
    "Planar2Dof",
    "RobotModel",
    "Rotary1Dof",
    "UrdfModel",
    "friction_torque",
    "make_model",
    "model_keywords",
]


def _urdf(**kwargs) -> RobotModel:
    from eaob_teleop.models.urdf import UrdfModel  # pinocchio is imported only when needed

    return UrdfModel(**kwargs)


_REGISTRY: dict[str, Callable[..., RobotModel]] = {
    "rotary_1dof": Rotary1Dof,
    "planar_2dof": Planar2Dof,
    "phantom_omni_3dof": PhantomOmni3Dof,
    "phantom_omni_2dof": PhantomOmni2Dof,
    "urdf": _urdf,
}

#: the model names ``make_model`` knows, as used in scenario files
MODEL_NAMES: tuple[str, ...] = tuple(_REGISTRY)


def make_model(name: str, **kwargs) -> RobotModel:
    """The robot model called ``name``, built with ``kwargs``.

    Args:
        name: one of :data:`MODEL_NAMES`.
        **kwargs: constructor arguments, e.g. ``theta=[...]``, ``link_lengths=(1, 1)``,
            ``urdf="path.urdf", estimated_links=["link2"]``.

    Raises:
        ConfigError: (a ValueError) for an unknown name, listing the known ones.
        TypeError: for a keyword the model's constructor does not take.
    """
    try:
        factory = _REGISTRY[name]
    except (KeyError, TypeError):
        raise ConfigError(
            "model",
            f"unknown model {name!r}; known models: {', '.join(MODEL_NAMES)}",
            has_value=False,
        ) from None
    return factory(**kwargs)


def model_keywords(name: str) -> dict[str, bool]:
    """The keyword arguments (``model_params``) the model ``name`` takes: name -> required.

    Raises:
        ConfigError: for an unknown name, listing the known ones.
    """
    import inspect

    if name not in _REGISTRY:
        make_model(name)                      # raises the unknown-name error
    factory = _REGISTRY[name]
    if name == "urdf":
        from eaob_teleop.models.urdf import UrdfModel

        factory = UrdfModel
    params = list(inspect.signature(factory).parameters.values())
    return {p.name: p.default is inspect.Parameter.empty for p in params
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


def __getattr__(attr: str):
    # lazy ``from eaob_teleop.models import UrdfModel`` without importing pinocchio up front
    if attr == "UrdfModel":
        from eaob_teleop.models.urdf import UrdfModel

        return UrdfModel
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
