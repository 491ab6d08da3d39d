"""Collision avoidance between vehicles, applied to the pure-pursuit carrot (paper IV.B)."""

from agent.avoidance.drca import Drca
from agent.avoidance.types import (
    AvoidanceParams,
    AvoidanceResult,
    Avoider,
    Neighbour,
    NoAvoidance,
    OwnVehicle,
)

__all__ = [
    "AvoidanceParams",
    "AvoidanceResult",
    "Avoider",
    "Drca",
    "Neighbour",
    "NoAvoidance",
    "OwnVehicle",
]
