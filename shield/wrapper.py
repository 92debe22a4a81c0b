"""``ShieldWrapper``: a Gymnasium wrapper that replaces unsafe actions before ``env.step``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .adapters import ObservationState, StateAdapter
from .core import Shield


class ShieldWrapper(gym.Wrapper):
    """The agent acts on the wrapped environment; the shield decides what is executed.

    ``info["shield"]`` carries each step's :class:`~shield.core.Decision` (mode, switch event,
    proposed and executed action, margins, solver status, fault, latency; ``.as_dict()`` gives
    the flat record). With
    ``intervention_penalty > 0`` the reward of a step where the shield changed the action is
    lowered by that much, for safe exploration during training. Box action spaces are shielded
    here; the discrete and multi-agent shields arrive with the highway shields.
    """

    def __init__(
        self,
        env: gym.Env,
        shield: Shield,
        adapter: StateAdapter | None = None,
        intervention_penalty: float = 0.0,
    ) -> None:
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, gym.spaces.Box):
            raise TypeError(
                f"this ShieldWrapper shields Box action spaces; got {type(space).__name__}. "
                "Discrete, MultiDiscrete and Tuple spaces come with the discrete shield."
            )
        if space.shape != (shield.m,):
            raise ValueError(f"the action space has shape {space.shape}, the shield {shield.m}")
        if intervention_penalty < 0:
            raise ValueError("intervention_penalty must be >= 0")
        self.shield = shield
        self.adapter = adapter or ObservationState()
        self.intervention_penalty = float(intervention_penalty)
        self._state = np.zeros(0)

    def reset(self, **kwargs: Any):
        """Reset the environment and the shield (the learned controller drives first)."""
        observation, info = self.env.reset(**kwargs)
        self._state = self.adapter.state(self.env, observation, info)
        self.shield.reset()
        return observation, info

    def step(self, action):
        """Shield ``action``, step the environment with the executed action."""
        decision = self.shield.step(self._state, action)
        space = self.env.action_space
        executed = np.clip(decision.executed.astype(space.dtype), space.low, space.high)
        observation, reward, terminated, truncated, info = self.env.step(executed)
        if decision.intervened and self.intervention_penalty:
            reward = reward - self.intervention_penalty
        info = dict(info)
        info["shield"] = decision
        self._state = self.adapter.state(self.env, observation, info)
        return observation, reward, terminated, truncated, info
