"""Package-wide error types of eaob_teleop.

Errors subclass the builtin :class:`ValueError` / :class:`RuntimeError` so callers that only know
the builtins still catch them, and they are raised at the boundary (config load, parameter set,
message in), never deep in a hot loop. Every message names the offending key and value.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EaobError", "ConfigError", "SimulationError", "NUMERIC_ERRORS"]

#: what a numerical step (an estimator, a plant, a law) may raise on bad numbers: caught at a
#: loop's boundary and turned into a result (a stopped loop, a counted reset), never a crash
NUMERIC_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError)


class EaobError(Exception):
    """Base of all eaob_teleop errors."""


class ConfigError(EaobError, ValueError):
    """A scenario or parameter file (or a ``--set`` override) is invalid.

    Attributes:
        key: the dotted key of the bad entry (``"estimators.ieaob1.R"``), or ``""`` for the file.
        value: the offending value (as loaded), or None.
    """

    def __init__(self, key: str, message: str, value=None, *, has_value: bool = True) -> None:
        self.key = key
        self.value = value
        text = f"{key}: {message}" if key else message
        if has_value and value is not None:
            text += f" (got {_short(value)})"
        super().__init__(text)


class SimulationError(EaobError, RuntimeError):
    """A simulation could not be set up (not raised for a diverging loop: that is a result)."""


def _short(value) -> str:
    try:
        import numpy as np

        if isinstance(value, np.ndarray):
            value = value.tolist()
    except ImportError:  # pragma: no cover
        pass
    text = repr(value)
    return text if len(text) <= 160 else text[:157] + "..."
