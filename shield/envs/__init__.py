"""Reference environments for tests, examples and benchmarks, registered with Gymnasium on
import (``barrier_shield/...-v0``).

Modules: :mod:`~shield.envs.integrators` (a point among discs; agents that keep apart),
:mod:`~shield.envs.unicycle` (the unicycle obstacle problem that the shipped learned barrier
guards). May import: :mod:`controllers`, :mod:`verifiers`; nothing else of :mod:`shield`.
"""

import gymnasium as gym

from shield.envs.integrators import (
    DEFAULT_OBSTACLES,
    MultiAgentIntegrators,
    SingleIntegratorObstacles,
    action_velocity,
)
from shield.envs.unicycle import UnicycleObstacle

# gym id -> (module:class below shield.envs, action_type)
REGISTERED = {
    "barrier_shield/IntegratorObstacles-v0": ("integrators:SingleIntegratorObstacles", "box"),
    "barrier_shield/IntegratorObstaclesDiscrete-v0": (
        "integrators:SingleIntegratorObstacles",
        "discrete",
    ),
    "barrier_shield/IntegratorObstaclesMultiDiscrete-v0": (
        "integrators:SingleIntegratorObstacles",
        "multidiscrete",
    ),
    "barrier_shield/IntegratorAgents-v0": ("integrators:MultiAgentIntegrators", "box"),
    "barrier_shield/IntegratorAgentsDiscrete-v0": ("integrators:MultiAgentIntegrators", "discrete"),
    "barrier_shield/UnicycleObstacle-v0": ("unicycle:UnicycleObstacle", "box"),
    "barrier_shield/UnicycleObstacleDiscrete-v0": ("unicycle:UnicycleObstacle", "discrete"),
}
for _id, (_entry, _action_type) in REGISTERED.items():
    if _id not in gym.registry:
        gym.register(_id, f"shield.envs.{_entry}", kwargs={"action_type": _action_type})

__all__ = [
    "DEFAULT_OBSTACLES",
    "REGISTERED",
    "MultiAgentIntegrators",
    "SingleIntegratorObstacles",
    "UnicycleObstacle",
    "action_velocity",
]
