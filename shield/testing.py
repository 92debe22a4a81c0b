"""For users' property-based test suites: hypothesis strategies and shield assertions.

    from hypothesis import given
    from shield.testing import adversarial_action_sequences, assert_never_violates

    @given(actions=adversarial_action_sequences(env.action_space, length=60))
    def test_my_shield(actions):
        assert_never_violates(make_shield(), make_env(), actions)

The pytest plugin (``shield.pytest_plugin``, registered automatically) also offers these as the
``never_violates`` fixture.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from hypothesis import strategies as st

from .core import ShieldBase
from .multi_agent import MultiAgentShield
from .recorder import json_safe
from .wrapper import ShieldWrapper

_FINITE = dict(allow_nan=False, allow_infinity=False)


def states_in_box(low: Sequence[float], high: Sequence[float]) -> st.SearchStrategy[np.ndarray]:
    """Float arrays ``x`` with ``low <= x <= high`` (finite bounds, same shapes)."""
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    if low.shape != high.shape or not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ValueError("states_in_box needs finite low and high of one shape")
    if (low > high).any():
        raise ValueError("states_in_box needs low <= high")
    return st.tuples(
        *[
            st.floats(float(a), float(b), **_FINITE)
            for a, b in zip(low.ravel(), high.ravel(), strict=True)
        ]
    ).map(lambda values: np.array(values).reshape(low.shape))


def actions(space: gym.Space) -> st.SearchStrategy[Any]:
    """Valid actions of a Box (finite bounds), Discrete, MultiDiscrete or Tuple space."""
    if isinstance(space, gym.spaces.Box):
        if not (space.is_bounded("both")):
            raise ValueError("actions() needs a Box with finite bounds")
        return states_in_box(space.low, space.high).map(lambda a: a.astype(space.dtype))
    if isinstance(space, gym.spaces.Discrete):
        return st.integers(int(space.start), int(space.start + space.n - 1)).map(np.int64)
    if isinstance(space, gym.spaces.MultiDiscrete):
        return st.tuples(*[st.integers(0, int(n) - 1) for n in space.nvec.ravel()]).map(
            lambda values: np.array(values, dtype=space.dtype).reshape(space.nvec.shape)
        )
    if isinstance(space, gym.spaces.Tuple):
        return st.tuples(*[actions(s) for s in space.spaces])
    raise TypeError(f"no action strategy for {type(space).__name__} spaces")


def adversarial_action_sequences(
    space: gym.Space, length: int = 50
) -> st.SearchStrategy[list[Any]]:
    """Action sequences that favour the extremes: Box actions pushed to their corners and
    held there, mixed with arbitrary valid actions (for other spaces: arbitrary valid ones)."""
    if isinstance(space, gym.spaces.Box):
        corner = st.tuples(
            *[
                st.sampled_from([float(a), float(b)])
                for a, b in zip(space.low.ravel(), space.high.ravel(), strict=True)
            ]
        )
        extreme = corner.map(lambda v: np.array(v, dtype=space.dtype).reshape(space.shape))
        held = st.tuples(extreme, st.integers(1, 10)).map(lambda pair: [pair[0]] * pair[1])
        pieces = st.lists(held | actions(space).map(lambda a: [a]), min_size=1, max_size=length)
        return pieces.map(lambda parts: [a for part in parts for a in part][:length])
    return st.lists(actions(space), min_size=1, max_size=length)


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
