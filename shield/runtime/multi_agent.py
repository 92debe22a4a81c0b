"""The shield for Tuple (multi-agent) action spaces: one shield per agent, decided in order.

Every agent's shield sees the joint state. With ``commit``, the agents are decided one after
another and each sees the joint state *as the earlier agents' executed actions will leave it*
(``commit(state, agent, executed) -> state``, e.g. the earlier agents' predicted next
positions), so that two agents are never cleared into the same free space in one step. Without
it every agent sees the same state, which suits reciprocal barriers (each agent takes its share
of a pairwise condition).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .core import ShieldBase
from .decision import JointDecision


class MultiAgentShield:
    """Shields a ``Tuple`` of per-agent action spaces with one shield per agent.

    Args:
        shields: agent ``i``'s shield (a :class:`~shield.runtime.core.Shield` or a
            :class:`~shield.runtime.discrete.DiscreteShield`), in the Tuple's order.
        commit: optional ``(joint state, agent index, executed action) -> joint state`` seen
            by the later agents (see the module docstring).
    """

    def __init__(
        self,
        shields: Sequence[ShieldBase],
        commit: Callable[[np.ndarray, int, np.ndarray], np.ndarray] | None = None,
    ) -> None:
        if not shields:
            raise ValueError("give one shield per agent")
        self.shields = tuple(shields)
        self.commit = commit
        self.names = tuple(
            f"agent{i}.{name}" for i, shield in enumerate(self.shields) for name in shield.names
        )

    def reset(self) -> None:
        """Start an episode: every agent's learned controller drives."""
        for shield in self.shields:
            shield.reset()

    def step(
        self,
        state: np.ndarray,
        proposed: Sequence[Any],
        policy_fault: str = "",
        preferences: Sequence[np.ndarray | None] | None = None,
    ) -> JointDecision:
        """Every agent's decision, in order; a joint action of the wrong length is a fault of
        every agent (each agent's safety controller acts)."""
        n = len(self.shields)
        try:
            parts = list(proposed)
        except TypeError:
            parts = []
        if not policy_fault and len(parts) != n:
            policy_fault = f"the joint action has {len(parts)} parts, the shield {n} agents"
        if policy_fault:
            parts = [None] * n
        preferences = list(preferences) if preferences is not None else [None] * n
        if len(preferences) != n:
            raise ValueError(f"give one preferences entry (or None) per agent: {n}")
        decisions = []
        current, fault = state, policy_fault
        for i, shield in enumerate(self.shields):
            decision = shield.step(current, parts[i], fault, preferences[i])
            decisions.append(decision)
            if self.commit is not None and i + 1 < n and not fault:
                try:
                    current = np.asarray(self.commit(current, i, decision.executed), dtype=float)
                except Exception as exc:  # the later agents cannot know the space left: SC
                    if any(s.strict for s in self.shields):
                        raise
                    fault = f"the commit model failed after agent {i}: {type(exc).__name__}: {exc}"
        return JointDecision(tuple(decisions))

    def check_space(self, space: gym.Space) -> None:
        """A Tuple with one sub-space per agent, each the agent shield's."""
        if not isinstance(space, gym.spaces.Tuple):
            raise TypeError(f"MultiAgentShield shields Tuple spaces, got {type(space).__name__}")
        if len(space.spaces) != len(self.shields):
            raise ValueError(
                f"the Tuple has {len(space.spaces)} agents, the shield {len(self.shields)}"
            )
        for shield, sub in zip(self.shields, space.spaces, strict=True):
            shield.check_space(sub)

    def env_action(self, executed: Sequence[np.ndarray], space: gym.spaces.Tuple) -> tuple:
        """The tuple of the agents' actions, each in its sub-space's form."""
        return tuple(
            shield.env_action(e, s)
            for shield, e, s in zip(self.shields, executed, space.spaces, strict=True)
        )
