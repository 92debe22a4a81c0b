"""The unicycle obstacle problem as a Gymnasium environment: barr_4's vehicle, steered.

The vehicle moves at 1 m/s along its heading ``phi`` (rad, measured from the +y axis towards
+x): ``x' = sin phi``, ``y' = cos phi``, and the action is its turn rate ``phi' = u`` (rad/s,
``|u| <= 2``), held for ``dt`` seconds (RK4). State = observation = ``(x, y, phi)``. A disc of
radius 0.2 m at the origin is the obstacle; starts are drawn from the problem's initial set
(``|x| <= 0.1``, ``-2 <= y <= -1.8``, ``|phi| <= 0.52``), heading towards it.

Reward: progress along +y (m) per step. The episode terminates on a collision (inside the disc,
``info["collision"]``), past the obstacle (``y >= 2``, ``info["success"]``) or on leaving the
problem's domain any other way (``|x| > 2``, ``y < -2`` or ``|phi| > 1.57``,
``info["left_domain"]``: the certificate's guarantee ends there), and is truncated
after ``max_steps``. ``action_type="discrete"`` offers ``Discrete(3)``: turn rate ``-2``, ``0``
or ``+2`` rad/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np

import controllers
from verifiers.certify.problems.catalogue import problem

# the shipped certificate of the problem's learned barrier (examples/learn_unicycle_barrier.py)
CERTIFICATE = Path(controllers.__file__).parent / "models" / "unicycle_barrier.json"
DISCRETE_TURN_RATES = np.array([[-2.0], [0.0], [2.0]])  # rad/s
OBSTACLE_RADIUS = 0.2  # m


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
            else gym.spaces.Discrete(len(DISCRETE_TURN_RATES))
        )
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
        self._state = np.zeros(3)
        self._steps = 0

    def turn_rate(self, action) -> np.ndarray:
        """The turn rate ``(1,)`` in rad/s of a Box or Discrete action."""
        if self.action_type == "discrete":
            return DISCRETE_TURN_RATES[int(action)]
        box = self.problem.input_box
        return np.clip(np.asarray(action, dtype=float).reshape(1), box.low, box.high)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._state = self.problem.initial.sample(1, self.np_random)[0]
        self._steps = 0
        return self._state.copy(), {}

    def step(self, action):
        before = self._state[1]
        self._state = self.problem.step(self._state, self.turn_rate(action), self.dt)
        self._steps += 1
        x, y, _ = self._state
        # the disc itself, whatever the heading (the problem's unsafe set stops at its domain)
        collision = bool(x**2 + y**2 <= OBSTACLE_RADIUS**2)
        domain = self.problem.domain
        success = bool(y >= domain.high[1])
        left = not success and not bool(domain.contains(self._state)[0])
        info = {"collision": collision, "success": success, "left_domain": left, "speed": 1.0}
        terminated = collision or success or left
        truncated = self._steps >= self.max_steps
        return self._state.copy(), float(y - before), terminated, truncated, info


def obstacle_seeker(state: np.ndarray) -> np.ndarray:
    """An adversarial policy: steer straight at the obstacle's centre (gain 3 /s, clipped to
    the turn-rate bound)."""
    x, y, phi = np.asarray(state, dtype=float).reshape(3)
    aim = np.arctan2(-x, -y)  # the heading (from +y) that points at the origin
    return np.array([np.clip(3.0 * (aim - phi), -2.0, 2.0)])


def discrete_obstacle_seeker(state: np.ndarray) -> int:
    """:func:`obstacle_seeker` for ``Discrete(3)``: the index of the nearest turn rate."""
    return int(np.argmin(np.abs(DISCRETE_TURN_RATES[:, 0] - obstacle_seeker(state)[0])))
