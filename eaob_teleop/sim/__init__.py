"""Simulation: the true arm (RK4 plant), its environment, sensors, desired trajectories and the
offline scenario runner (:mod:`eaob_teleop.sim.runner`, imported on demand).
"""

from .environment import (
    Environment,
    NoEnvironment,
    PulseTrain,
    RaisedCosine,
    SpringWall,
    SquareWave,
    SumEnvironment,
    build_environment,
)
from .plant import Plant
from .sensors import Encoder
from .trajectory import SumOfSines, build_trajectory

__all__ = [
    "Environment", "NoEnvironment", "PulseTrain", "RaisedCosine", "SpringWall", "SquareWave",
    "SumEnvironment", "build_environment", "Plant", "Encoder", "SumOfSines", "build_trajectory",
]
