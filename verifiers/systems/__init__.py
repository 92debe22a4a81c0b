"""Reference systems with their published parameters."""

from .acc import ACCParameters, acc_barrier, acc_system
from .double_integrator import double_integrator_system, position_limit_barriers
from .unicycle import CircularObstacle, obstacle_barriers, unicycle_system

__all__ = [
    "ACCParameters",
    "CircularObstacle",
    "acc_barrier",
    "acc_system",
    "double_integrator_system",
    "obstacle_barriers",
    "position_limit_barriers",
    "unicycle_system",
]
