"""Control laws: pure objects of (local estimate, desired or remote data, gains) -> torque.

Single arm: :class:`ComputedTorque` (thesis (3.39), (3.46), (5.12)).
"""

from .computed_torque import ComputedTorque

__all__ = ["ComputedTorque"]
