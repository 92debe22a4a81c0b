"""``ShieldWrapper``: a Gymnasium wrapper that replaces unsafe actions before ``env.step``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .adapters import ObservationState, StateAdapter
from .core import ShieldBase
from .decision import step_cost
from .multi_agent import MultiAgentShield


class ShieldWrapper(gym.Wrapper):
    """The agent acts on the wrapped environment; the shield decides what is executed.

    ``info["shield"]`` carries each step's :class:`~shield.runtime.decision.Decision` (mode, switch
    event, proposed and executed action, margins, solver status, fault, latency; ``.as_dict()``
    gives the flat record). With ``intervention_penalty > 0`` the reward of a step where the shield
    changed the action is lowered by that much, for safe exploration during training. With
    ``cost=True`` ``info["cost"]`` carries the Safety-Gymnasium cost of the step
    (:func:`~shield.runtime.decision.step_cost`: 1.0 on a step with a violation or a collision,
    else 0.0), for the safe-RL libraries that read it. The shield
    decides the action kind: :class:`~shield.runtime.core.Shield` for Box,
    :class:`~shield.runtime.discrete.DiscreteShield` for Discrete and MultiDiscrete,
    :class:`~shield.runtime.multi_agent.MultiAgentShield` for Tuple spaces (whose ``info["shield"]``
    is a :class:`~shield.runtime.decision.JointDecision`).
    """

    def __init__(
        self,
        env: gym.Env,
        shield: ShieldBase | MultiAgentShield,
        adapter: StateAdapter | None = None,
        intervention_penalty: float = 0.0,
        cost: bool = False,
    ) -> None:
        super().__init__(env)
        shield.check_space(env.action_space)
        if intervention_penalty < 0:
            raise ValueError("intervention_penalty must be >= 0")
        self.shield = shield
        self.adapter = adapter or ObservationState()
        self.intervention_penalty = float(intervention_penalty)
        self.cost = bool(cost)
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
        executed = self.shield.env_action(decision.executed, self.env.action_space)
        before_step = getattr(self.adapter, "before_step", None)
        if before_step is not None:  # e.g. the safety controller's actuator override
            before_step(self.env, decision)
        observation, reward, terminated, truncated, info = self.env.step(executed)
        if decision.intervened and self.intervention_penalty:
            reward = reward - self.intervention_penalty
        info = dict(info)
        info["shield"] = decision
        if self.cost:
            info["cost"] = step_cost(decision, info)
        self._state = self.adapter.state(self.env, observation, info)
        return observation, reward, terminated, truncated, info
