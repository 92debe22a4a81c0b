"""The unicycle obstacle problem as a Gymnasium environment: barr_4's vehicle, steered.

The vehicle moves at speed ``v`` along its heading ``phi`` (rad, measured from the +y axis
towards +x): ``x' = v sin phi``, ``y' = v cos phi``, ``phi' = w``. The action is ``(w, v)``: the
turn rate (rad/s, ``|w| <= 2``) and the speed (m/s, ``0 <= v <= 1``: the vehicle can stop), held
for ``dt`` seconds (RK4). State = observation = ``(x, y, phi)``. A disc of radius 0.2 m at the
origin is the obstacle; starts are drawn from :data:`START` (``|x| <= 0.1``,
``-2 <= y <= -1.8``, ``|phi| <= 0.52``), heading towards it, a part of the problem's initial
set (the road around the obstacle, whose every state the certified barrier keeps safe).

Reward: progress along +y (m) per step. The episode terminates on a collision (inside the disc,
``info["collision"]``), past the obstacle (``y >= 2``, ``info["success"]``) or on leaving the
problem's domain (``|x| > 2``, ``|y| > 2.5`` or ``|phi| > 1.57``, ``info["left_domain"]``),
and is truncated after ``max_steps``. ``action_type="discrete"`` offers ``Discrete(6)``: the
turn rates ``-2``, ``0``, ``+2`` rad/s at full speed (actions 0-2) and standing (3-5),
:data:`DISCRETE_ACTIONS`.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np

import controllers
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.problems.sets import Box

# the shipped certificate of the problem's learned barrier (examples/learn_unicycle_barrier.py)
CERTIFICATE = Path(controllers.__file__).parent / "models" / "unicycle_barrier.json"
# (turn rate rad/s, speed m/s) of each discrete action
DISCRETE_ACTIONS = np.array([[-2.0, 1.0], [0.0, 1.0], [2.0, 1.0],
                             [-2.0, 0.0], [0.0, 0.0], [2.0, 0.0]])  # fmt: skip
OBSTACLE_RADIUS = 0.2  # m
START = Box([-0.1, -2.0, -0.52], [0.1, -1.8, 0.52])  # (m, m, rad): where episodes start
GOAL_Y = 2.0  # m: past the obstacle


def nearest_discrete_action(action: np.ndarray) -> int:
    """The index of the :data:`DISCRETE_ACTIONS` entry nearest to a ``(turn rate, speed)``
    action, each coordinate measured in widths of its input interval."""
    widths = np.ptp(DISCRETE_ACTIONS, axis=0)
    gaps = (DISCRETE_ACTIONS - np.asarray(action, dtype=float).reshape(1, 2)) / widths
    return int(np.argmin(np.square(gaps).sum(axis=1)))


class UnicycleObstacle(gym.Env):
    """See the module docstring."""

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, action_type: str = "box", dt: float = 0.05, max_steps: int = 100) -> None:
        if action_type not in ("box", "discrete"):
            raise ValueError(f"action_type must be 'box' or 'discrete', got {action_type!r}")
        if not dt > 0 or max_steps < 1:
            raise ValueError("need dt > 0 s and max_steps >= 1")
        self.problem = problem("unicycle_obstacle")
        self.action_type, self.dt, self.max_steps = action_type, dt, max_steps
        box = self.problem.input_box
        self.action_space = (
            gym.spaces.Box(box.low, box.high, dtype=np.float64)
            if action_type == "box"
            else gym.spaces.Discrete(len(DISCRETE_ACTIONS))
        )
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
        self._state = np.zeros(3)
        self._steps = 0

    def inputs(self, action) -> np.ndarray:
        """The inputs ``(turn rate rad/s, speed m/s)`` of a Box or Discrete action, within the
        input box."""
        if self.action_type == "discrete":
            return DISCRETE_ACTIONS[int(action)]
        box = self.problem.input_box
        return np.clip(np.asarray(action, dtype=float).reshape(2), box.low, box.high)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._state = START.sample(1, self.np_random)[0]
        self._steps = 0
        return self._state.copy(), {}

    def step(self, action):
        before = self._state[1]
        inputs = self.inputs(action)
        self._state = self.problem.step(self._state, inputs, self.dt)
        self._steps += 1
        x, y, _ = self._state
        # the disc itself, whatever the heading (the problem's unsafe set stops at its domain)
        collision = bool(x**2 + y**2 <= OBSTACLE_RADIUS**2)
        success = bool(y >= GOAL_Y)
        left = not success and not bool(self.problem.domain.contains(self._state)[0])
        info = {"collision": collision, "success": success, "left_domain": left,
                "speed": float(inputs[1])}  # fmt: skip
        terminated = collision or success or left
        truncated = self._steps >= self.max_steps
        return self._state.copy(), float(y - before), terminated, truncated, info


def obstacle_seeker(state: np.ndarray) -> np.ndarray:
    """An adversarial policy: steer straight at the obstacle's centre at full speed (turn-rate
    gain 3 /s, clipped to its bound)."""
    x, y, phi = np.asarray(state, dtype=float).reshape(3)
    aim = np.arctan2(-x, -y)  # the heading (from +y) that points at the origin
    return np.array([np.clip(3.0 * (aim - phi), -2.0, 2.0), 1.0])


def discrete_obstacle_seeker(state: np.ndarray) -> int:
    """:func:`obstacle_seeker` for ``Discrete(6)``: the index of the nearest action."""
    return nearest_discrete_action(obstacle_seeker(state))
