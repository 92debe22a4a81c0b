"""Reference systems with their published parameters: adaptive cruise control
(:mod:`~verifiers.systems.acc`), a double integrator (:mod:`~verifiers.systems.double_integrator`)
and a unicycle among obstacles (:mod:`~verifiers.systems.unicycle`), each with its barriers.

May import: :mod:`verifiers.cbf`.
"""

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
