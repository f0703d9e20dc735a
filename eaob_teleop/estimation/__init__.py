"""Estimators: IEAOB-N (standard and UD form, EAOB and "external force only" variants) and
the baselines the thesis compares against. One interface for all: :class:`Estimator`.

``build_estimator(kind, model, **params)`` builds one from a scenario/parameter-file entry.
"""

from __future__ import annotations

import importlib

from .base import Estimate, Estimator

__all__ = ["Estimate", "Estimator", "build_estimator", "ESTIMATOR_KINDS"]

#: kind -> (module, class). Modules are imported on first use.
ESTIMATOR_KINDS: dict[str, tuple[str, str]] = {
    "ieaob": (".ieaob", "IEAOB"),            # (3.15)-(3.17), (3.27); form: standard | ud (5.2)
    "ieaob_zoh": (".ieaob_zoh", "IEAOBZoh"),  # the same with the Ts^2/2 qdd position prediction
    "nicosia": (".nicosia", "NicosiaObserver"),  # (3.35)-(3.36)
    "rtob": (".rtob", "RTOB"),               # (3.37)
    "ndo": (".ndo", "NDO"),                  # (3.38)
    "momentum": (".momentum", "MomentumObserver"),  # De Luca generalized momentum
    "kfso": (".kfso", "KFSO"),               # seed 001 (8.1)-(8.8) + DOB
}


def build_estimator(kind: str, model, **params) -> Estimator:
    """Instantiate the estimator ``kind`` for ``model`` with constructor ``params``.

    Raises:
        ValueError: unknown kind (the message lists the known ones).
    """
    try:
        module_name, class_name = ESTIMATOR_KINDS[kind]
    except KeyError:
        raise ValueError(
            f"unknown estimator kind {kind!r}; known: {', '.join(sorted(ESTIMATOR_KINDS))}"
        ) from None
    cls = getattr(importlib.import_module(module_name, __name__), class_name)
    return cls(model, **params)
