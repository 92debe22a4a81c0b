"""State adapters: where the shield reads the true state of an environment each step.

The generic :class:`ObservationState` serves environments whose observation (or an ``info``
entry) is the state, so they need no glue. Environment-specific adapters (highway-env comes
next) implement the same one-method protocol.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import gymnasium as gym
import numpy as np


class StateAdapter(Protocol):
    """Gives the safety state (a flat float array) after ``reset`` and after every ``step``.

    An adapter may also have ``before_step(env, decision)``, called with each step's decision
    just before ``env.step``: the place for a safety controller that acts on the simulator
    directly (the highway adapter's braking override); and ``record(env, info) -> dict``, values
    the evaluation adds to each step's record (lane, time to collision, collision fault).
    """

    def state(self, env: gym.Env, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        """The state the monitors and the safety controller see."""


class ObservationState:
    """The observation is the state; or, with ``info_key``, ``info[info_key]`` is.

    The value is flattened to a float array; anything that cannot be is passed on as NaN, so
    that the shield records a fault and its safety controller acts.
    """

    def __init__(self, info_key: str | None = None) -> None:
        self.info_key = info_key

    def state(self, env: gym.Env, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        """The observation (or ``info[info_key]``) as a flat float array."""
        value = observation if self.info_key is None else info.get(self.info_key)
        try:
            return np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return np.array([np.nan])
