"""The integrator reference environments: a point among discs (:class:`SingleIntegratorObstacles`)
and several agents that must keep apart (:class:`MultiAgentIntegrators`), with Box, Discrete and
MultiDiscrete actions."""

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


def action_velocity(action_type: str, action) -> np.ndarray:
    """The velocity (m/s, clipped to ``|v_i| <= 1``) of a box, discrete or multidiscrete action.

    Discrete action ``a`` (or an array of them) is ``(a // 3 - 1, a % 3 - 1)``; MultiDiscrete
    ``a`` is ``a - 1``; shapes ``(..., 2)`` for arrays of actions.
    """
    if action_type == "discrete":
        a = np.asarray(action, dtype=np.int64)
        return np.clip(np.stack([a // 3 - 1, a % 3 - 1], axis=-1), -1, 1).astype(float)
    if action_type == "multidiscrete":
        return np.clip(np.asarray(action, dtype=float) - 1.0, -1.0, 1.0)
    return np.clip(np.asarray(action, dtype=float), -1.0, 1.0)


class SingleIntegratorObstacles(gym.Env):
    """A point in the plane, velocity-controlled, among circular obstacles, driving to a goal.

    State = observation = position ``(x, y)`` in m; action: velocity in m/s, ``|v_i| <= 1``;
    ``dt = 0.1`` s. ``action_type`` chooses the action space: ``"box"`` (the velocity),
    ``"discrete"`` (``Discrete(9)``: action ``a`` is the velocity ``(a // 3 - 1, a % 3 - 1)``)
    or ``"multidiscrete"`` (``MultiDiscrete([3, 3])``: ``a`` is the velocity ``a - 1``).
    Reward: progress towards the goal (m) per step. The episode terminates at the goal (within
    0.2 m) or on entering an obstacle (``info["collision"]``), and is truncated after
    ``max_steps``. Starts are drawn near the origin, outside every obstacle. ``info`` carries
    ``collision``, ``speed`` (m/s) and ``success`` (at the goal).
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        obstacles: Sequence[CircularObstacle] = DEFAULT_OBSTACLES,
        goal: tuple[float, float] = (5.0, 0.0),
        dt: float = 0.1,
        max_steps: int = 200,
        action_type: str = "box",
    ) -> None:
        spaces = {
            "box": gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64),
            "discrete": gym.spaces.Discrete(9),
            "multidiscrete": gym.spaces.MultiDiscrete([3, 3]),
        }
        if action_type not in spaces:
            raise ValueError(f"action_type must be one of {sorted(spaces)}, got {action_type!r}")
        self.action_type = action_type
        self.action_space = spaces[action_type]
        self.obstacles = tuple(obstacles)
        self.goal = np.array(goal, dtype=float)
        self.dt = dt
        self.max_steps = max_steps
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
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

    def velocity(self, action) -> np.ndarray:
        """The velocity (m/s) an action of this env's action space commands."""
        return action_velocity(self.action_type, action)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start at a random point near the origin."""
        super().reset(seed=seed)
        self._position = self.np_random.uniform([-0.5, -0.5], [0.5, 0.5])
        self._steps = 0
        return self._position.copy(), {"collision": False, "speed": 0.0, "success": False}

    def step(self, action):
        """Move with the velocity ``action`` commands for ``dt`` seconds."""
        action = self.velocity(action)
        before = np.linalg.norm(self.goal - self._position)
        self._position = self._position + self.dt * action
        self._steps += 1
        collision = bool((self.clearances(self._position) < 0).any())
        reward = float(before - np.linalg.norm(self.goal - self._position))
        at_goal = bool(np.linalg.norm(self.goal - self._position) < 0.2)
        truncated = self._steps >= self.max_steps
        info = {"collision": collision, "speed": float(np.linalg.norm(action)), "success": at_goal}
        return self._position.copy(), reward, collision or at_goal, truncated, info


class MultiAgentIntegrators(gym.Env):
    """``n_agents`` points in the plane, each velocity-controlled, crossing to swap places.

    State = observation = the agents' positions ``(x0, y0, x1, y1, ...)`` in m. The action is a
    ``Tuple`` with one sub-space per agent, of ``action_type`` as in
    :class:`SingleIntegratorObstacles`. Agent ``i`` starts near the circle of radius 2 m at angle
    ``2 pi i / n`` and drives to the opposite point, so the paths cross at the centre. Two agents
    closer than ``2 * agent_radius`` collide (``info["collision"]``, the episode terminates).
    Reward: the agents' summed progress towards their goals (m) per step. ``info`` carries
    ``collision``, ``speed`` (the agents' mean, m/s) and ``success`` (every agent at its goal).
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        n_agents: int = 2,
        action_type: str = "box",
        agent_radius: float = 0.25,
        dt: float = 0.1,
        max_steps: int = 120,
    ) -> None:
        if n_agents < 2:
            raise ValueError(f"n_agents must be at least 2, got {n_agents}")
        self.n_agents = n_agents
        self.agent_radius = agent_radius
        self.dt = dt
        self.max_steps = max_steps
        self._agent = SingleIntegratorObstacles(obstacles=(), action_type=action_type)
        self.action_type = action_type
        self.action_space = gym.spaces.Tuple([self._agent.action_space] * n_agents)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(2 * n_agents,), dtype=np.float64
        )
        angles = 2 * np.pi * np.arange(n_agents) / n_agents
        self._starts = 2.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        self.goals = -self._starts
        self._positions = self._starts.copy()
        self._steps = 0

    def separations(self, positions: np.ndarray) -> np.ndarray:
        """``|p_i - p_j|^2 - (2 r)^2`` per pair ``i < j`` (m^2, >= 0 apart)."""
        positions = np.asarray(positions, dtype=float).reshape(self.n_agents, 2)
        i, j = np.triu_indices(self.n_agents, k=1)
        gaps = positions[i] - positions[j]
        return (gaps**2).sum(axis=1) - (2 * self.agent_radius) ** 2

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start every agent within 0.3 m of its start point."""
        super().reset(seed=seed)
        self._positions = self._starts + self.np_random.uniform(-0.3, 0.3, self._starts.shape)
        self._steps = 0
        return self._positions.reshape(-1).copy(), {
            "collision": False,
            "speed": 0.0,
            "success": False,
        }

    def step(self, action):
        """Move each agent with the velocity its action commands for ``dt`` seconds."""
        velocities = np.array([self._agent.velocity(a) for a in action])
        before = np.linalg.norm(self.goals - self._positions, axis=1).sum()
        self._positions = self._positions + self.dt * velocities
        self._steps += 1
        collision = bool((self.separations(self._positions) < 0).any())
        distances = np.linalg.norm(self.goals - self._positions, axis=1)
        at_goal = bool((distances < 0.2).all())
        return (
            self._positions.reshape(-1).copy(),
            float(before - distances.sum()),
            collision or at_goal,
            self._steps >= self.max_steps,
            {
                "collision": collision,
                "speed": float(np.linalg.norm(velocities, axis=1).mean()),
                "success": at_goal,
            },
        )
