"""``ShieldedPolicy``: a policy and its shield as one object, for deployment."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.policies import PolicyAdapter, as_policy

from .adapters import ObservationState, StateAdapter
from .core import ShieldBase
from .decision import Decision, JointDecision
from .discrete import DiscreteShield
from .multi_agent import MultiAgentShield


def policy_preferences(
    policy: PolicyAdapter, shield: ShieldBase | MultiAgentShield, observation: Any
) -> np.ndarray | None:
    """The policy's Q-values as a :class:`~shield.runtime.discrete.DiscreteShield`'s preferences
    (for a :class:`~shield.runtime.multi_agent.MultiAgentShield`, one entry per agent, when the
    policy gives them per agent); None for other shields, or when the policy has none or fails to
    give them (the shield then takes the nearest safe action)."""
    try:
        if isinstance(shield, MultiAgentShield):
            values = policy.q_values(observation)
            fits = isinstance(values, list) and len(values) == len(shield.shields)
            return values if fits else None
        if not isinstance(shield, DiscreteShield):
            return None
        return policy.q_values(observation)
    except Exception:
        return None


class ShieldedPolicy:
    """The learned policy proposes, the shield decides; Stable-Baselines3's ``predict`` signature.

    The state comes from the observation (``state_adapter``, default: the observation is the state).
    A policy that raises is a fault: the safety controller acts and the decision records it
    (``strict`` on the shield re-raises). A :class:`~shield.runtime.discrete.DiscreteShield` gets
    the policy's Q-values as its preferences, so the correction is the best safe action by the
    policy's own values. ``last_decision`` keeps the latest step.
    """

    def __init__(
        self,
        policy: Any,
        shield: ShieldBase | MultiAgentShield,
        state_adapter: StateAdapter | None = None,
    ) -> None:
        self.policy: PolicyAdapter = as_policy(policy)
        self.shield = shield
        self.state_adapter = state_adapter or ObservationState()
        self.last_decision: Decision | JointDecision | None = None

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """``(action, state)``; ``episode_start`` true resets the shield (AC drives first)."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.shield.reset()
        try:
            proposed, fault = self.policy(observation), ""
        except Exception as exc:  # a raising policy must not stop the loop
            proposed, fault = None, f"the policy raised {type(exc).__name__}: {exc}"
        preferences = None if fault else policy_preferences(self.policy, self.shield, observation)
        safety_state = self.state_adapter.state(None, observation, {})
        self.last_decision = self.shield.step(safety_state, proposed, fault, preferences)
        return self.last_decision.executed, state
