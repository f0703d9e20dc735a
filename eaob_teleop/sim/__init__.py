"""Simulation of the world the observers cannot see: the true arm (RK4 plant), its environment,
the operator, encoders, desired trajectories and the recorded series. The runs that drive them
are :mod:`eaob_teleop.run`.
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
