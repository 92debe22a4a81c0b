"""Hypothesis strategies for users' property-based test suites: states in a box, actions of
any Gymnasium space, and adversarial action sequences (Box actions pushed to their corners)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from hypothesis import strategies as st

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
