"""Shield assertions for users' test suites: :func:`assert_never_violates` runs actions through a
shield on an environment and fails at the first unsafe step."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym

from shield.evaluation.recorder import json_safe
from shield.runtime.core import ShieldBase
from shield.runtime.multi_agent import MultiAgentShield
from shield.runtime.wrapper import ShieldWrapper


def assert_never_violates(
    shield: ShieldBase | MultiAgentShield,
    env: gym.Env,
    proposed: Sequence[Any] | Callable[[Any], Any],
    seed: int = 0,
    max_steps: int = 500,
    violation: Callable[[Mapping[str, Any]], bool] = lambda info: bool(info.get("collision")),
    tolerance: float = 1e-6,
) -> int:
    """Run ``proposed`` (a sequence of actions, or a policy ``obs -> action``) through the shield
    on ``env`` and fail at the first unsafe step: an executed action with a monitor margin below
    ``-tolerance``, or a step where ``violation(info)`` holds (default: ``info["collision"]``).

    Returns the number of steps run. Raises ``AssertionError`` naming the step, the constraint,
    the margin and the actions.
    """
    wrapped = ShieldWrapper(env, shield)
    observation, _ = wrapped.reset(seed=seed)
    policy = proposed if callable(proposed) else None
    sequence = None if callable(proposed) else list(proposed)
    for t in range(max_steps if policy else min(max_steps, len(sequence))):
        action = policy(observation) if policy else sequence[t]
        observation, _, terminated, truncated, info = wrapped.step(action)
        decision = info["shield"]
        executed = decision.as_dict()["executed"]
        worst = min(decision.executed_margins.items(), key=lambda kv: kv[1], default=("", 0.0))
        if worst[1] < -tolerance:
            raise AssertionError(
                f"step {t}: {worst[0]} margin {worst[1]:.3g} after the shield executed "
                f"{executed} for the proposal {json_safe(action)} "
                f"(mode {decision.mode.value}, {decision.reason or 'no reason given'})"
            )
        if violation(info):
            raise AssertionError(
                f"step {t}: the environment reports a violation after the shield executed "
                f"{executed} (mode {decision.mode.value}, fault "
                f"{decision.fault!r}, margins {decision.executed_margins})"
            )
        if terminated or truncated:
            return t + 1
    return t + 1
