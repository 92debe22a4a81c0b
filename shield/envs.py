"""Small reference environments for tests, examples and the wrapper benchmark."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import gymnasium as gym
import numpy as np

from verifiers.systems import CircularObstacle

DEFAULT_OBSTACLES = (
    CircularObstacle(1.5, 0.2, 0.5),
    CircularObstacle(3.0, -0.6, 0.45),
    CircularObstacle(3.2, 1.0, 0.4),
)


class SingleIntegratorObstacles(gym.Env):
    """A point in the plane, velocity-controlled, among circular obstacles, driving to a goal.

    State = observation = position ``(x, y)`` in m; action: velocity in m/s, ``|v_i| <= 1``;
    ``dt = 0.1`` s. Reward: progress towards the goal (m) per step. The episode terminates at
    the goal (within 0.2 m) or on entering an obstacle (``info["collision"]``), and is
    truncated after ``max_steps``. Starts are drawn near the origin, outside every obstacle.
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        obstacles: Sequence[CircularObstacle] = DEFAULT_OBSTACLES,
        goal: tuple[float, float] = (5.0, 0.0),
        dt: float = 0.1,
        max_steps: int = 200,
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.goal = np.array(goal, dtype=float)
        self.dt = dt
        self.max_steps = max_steps
        self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self._position = np.zeros(2)
        self._steps = 0

    def clearances(self, position: np.ndarray) -> np.ndarray:
        """``|p - c|^2 - r^2`` per obstacle (m^2, >= 0 outside)."""
        return np.array(
            [
                (position[0] - o.x) ** 2 + (position[1] - o.y) ** 2 - o.radius**2
                for o in self.obstacles
            ]
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start at a random point near the origin."""
        super().reset(seed=seed)
        self._position = self.np_random.uniform([-0.5, -0.5], [0.5, 0.5])
        self._steps = 0
        return self._position.copy(), {"collision": False}

    def step(self, action):
        """Move with velocity ``action`` for ``dt`` seconds."""
        action = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        before = np.linalg.norm(self.goal - self._position)
        self._position = np.clip(self._position + self.dt * action, -10.0, 10.0)
        self._steps += 1
        collision = bool((self.clearances(self._position) < 0).any())
        reward = float(before - np.linalg.norm(self.goal - self._position))
        at_goal = bool(np.linalg.norm(self.goal - self._position) < 0.2)
        truncated = self._steps >= self.max_steps
        return (
            self._position.copy(),
            reward,
            collision or at_goal,
            truncated,
            {"collision": collision},
        )
