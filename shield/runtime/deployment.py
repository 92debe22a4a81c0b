"""``ShieldedPolicy``: a policy and its shield as one object, for deployment."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
    policy's own values. ``last_decision`` keeps the latest step's decision.

    A VecEnv's batch: when ``episode_start`` is a 1-D array (as SB3's ``evaluate_policy`` and a
    VecEnv loop pass it) and ``observation`` has one row per entry of it (and at least two
    dimensions: a single vector observation is never a batch), each row is shielded by
    its own shield, the actions come back stacked, and ``last_decision`` is the list of the rows'
    decisions. ``shield`` may then be a list (one per environment) or a function that makes one
    (called as rows first appear); a single shield serves a batch of one.
    """

    def __init__(
        self,
        policy: Any,
        shield: ShieldBase
        | MultiAgentShield
        | Sequence[ShieldBase | MultiAgentShield]
        | Callable[[], ShieldBase | MultiAgentShield],
        state_adapter: StateAdapter | None = None,
    ) -> None:
        self.policy: PolicyAdapter = as_policy(policy)
        if isinstance(shield, (ShieldBase, MultiAgentShield)):
            self.shields, self._make_shield = [shield], None
        elif isinstance(shield, Sequence):
            self.shields, self._make_shield = list(shield), None
            if not self.shields:
                raise ValueError("shield: an empty list; give a shield, a list or a function")
            if len({id(s) for s in self.shields}) != len(self.shields):
                raise ValueError("shield: the same shield is listed twice; environments that "
                                 "shared one would share its state, so give one each")  # fmt: skip
        elif callable(shield):
            self.shields, self._make_shield = [shield()], shield
        else:
            raise TypeError(f"shield must be a shield, a list or a function, got {shield!r}")
        self.state_adapter = state_adapter or ObservationState()
        self.last_decision: Decision | JointDecision | list | None = None

    @property
    def shield(self) -> ShieldBase | MultiAgentShield:
        """The (first environment's) shield."""
        return self.shields[0]

    def _shield_of(self, row: int) -> ShieldBase | MultiAgentShield:
        while row >= len(self.shields):
            if self._make_shield is None:
                raise ValueError(
                    f"a batch of {row + 1} observations needs {row + 1} shields, "
                    f"{len(self.shields)} given: pass a list with one per environment, or a "
                    "function that makes one"
                )
            self.shields.append(self._make_shield())
        return self.shields[row]

    def _decide(self, shield: ShieldBase | MultiAgentShield, observation: Any,
                start: bool) -> Decision | JointDecision:  # fmt: skip
        if start:
            shield.reset()
        try:
            proposed, fault = self.policy(observation), ""
        except Exception as exc:  # a raising policy must not stop the loop
            proposed, fault = None, f"the policy raised {type(exc).__name__}: {exc}"
        preferences = None if fault else policy_preferences(self.policy, shield, observation)
        safety_state = self.state_adapter.state(None, observation, {})
        return shield.step(safety_state, proposed, fault, preferences)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """``(action, state)``; ``episode_start`` true resets the shield (AC drives first); a
        1-D ``episode_start`` with one observation row per entry marks a batch (see the class
        docstring)."""
        starts = None if episode_start is None else np.asarray(episode_start)
        batched = (
            starts is not None and starts.ndim == 1 and np.ndim(observation) >= 2
            and len(observation) == starts.size
        )  # fmt: skip
        if not batched:
            start = starts is not None and bool(np.any(starts))
            self.last_decision = self._decide(self.shields[0], observation, start)
            return self.last_decision.executed, state
        decisions = [self._decide(self._shield_of(i), observation[i], bool(starts[i]))
                     for i in range(starts.size)]  # fmt: skip
        self.last_decision = decisions
        return np.stack([d.executed for d in decisions]), state
