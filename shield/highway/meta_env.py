"""The meta-controller's training environment: ``highway-fast-v0`` driven by a policy (the AC)
inside the ``highway-learned`` shield in ``switch`` style, where each step the agent chooses the
mode (a :class:`~shield.runtime.learned_switching.Choice`: keep, FSC, RSC).

Why ``switch`` style: there the AC's own proposal is executed while it drives and the SC (6 m/s^2
braking) otherwise, so who drives changes what happens every step, as in SBF-DRL's simplex; in
``hybrid`` style the AC's proposal is corrected to a safe meta-action first, and the choice
matters only on the rare steps without one. The shield's hard rules hold under any choice: an
action the monitors reject is never executed.

Observation: the meta-controller's input (:data:`~shield.highway.meta_controller.INPUTS`) for
the current state, the AC's proposal there and the current mode. Reward (SBF-DRL's
barrier-guided labelling, :class:`RewardShaping`): highway-env's reward, plus ``barrier_bonus``
when the executed transition meets the barrier condition ``B(x') >= (1 - decay) B(x)`` and
minus it when it does not, minus ``collision_penalty`` on a crash, ``sc_cost`` per step the SC
drives and ``switch_cost`` per switch. ``B`` is the certified pair barrier's margin (m) of the
SC's braking from the state (``HighwayPairBarrierMonitor.braking_margins``), clipped to
+-:data:`~shield.highway.meta_controller.MARGIN_CLIP`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from shield.runtime.learned_switching import Choice, ChoiceSwitching

from .collection import ENV_ID, make_policy
from .meta_controller import INPUTS, MARGIN_CLIP, highway_features
from .presets import build_highway


@dataclass(frozen=True)
class RewardShaping:
    """The terms added to highway-env's reward (per step, which is in ``[0, 1]``).

    Attributes:
        barrier_bonus: added when the transition meets the barrier condition, subtracted when not.
        decay: the condition's ``gamma`` in ``B(x') >= (1 - gamma) B(x)``, in ``[0, 1]``.
        collision_penalty: subtracted on a crash.
        sc_cost: subtracted per step the SC drives.
        switch_cost: subtracted per switch (FSC or RSC).
    """

    barrier_bonus: float = 0.2
    decay: float = 0.1
    collision_penalty: float = 5.0
    sc_cost: float = 0.1
    switch_cost: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 <= self.decay <= 1.0:
            raise ValueError(f"decay must be in [0, 1], got {self.decay}")
        for name in ("barrier_bonus", "collision_penalty", "sc_cost", "switch_cost"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


class CommandedSwitching(ChoiceSwitching):
    """The switching policy the agent drives: :attr:`choice` is applied at the next step."""

    def __init__(self) -> None:
        super().__init__()
        self.choice = Choice.KEEP

    def choose(self, margins: Mapping[str, float]) -> Choice:
        """The commanded choice."""
        return self.choice


class MetaControlEnv(gym.Env):
    """The environment of the module docstring.

    Args:
        policies: the ACs, by :data:`~shield.highway.collection.POLICIES` name; episode ``i``
            uses ``policies[i % len(policies)]``.
        shaping: the reward's terms.
        config: highway-env configuration overrides.
    """

    def __init__(
        self,
        policies: tuple[str, ...] = ("dqn", "aggressive"),
        shaping: RewardShaping | None = None,
        config: dict[str, Any] | None = None,
    ) -> None:
        import highway_env  # noqa: F401 - registers highway-env's environments

        if not policies:
            raise ValueError("give at least one policy")
        self.env = gym.make(ENV_ID, config=config or {})
        self.shield, self.adapter = build_highway(self.env, "highway-learned", "switch")
        self.switching = CommandedSwitching()
        self.shield.switching = self.switching
        self.policies = [make_policy(name, self.env) for name in policies]
        self.pair = self.shield.monitors[0].pair  # the certified pair barrier's monitor
        self.shaping = shaping or RewardShaping()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (INPUTS.size,), np.float64)
        self.action_space = gym.spaces.Discrete(len(Choice))
        self._episode = -1
        self._observation: Any = None
        self._state = np.zeros(0)
        self._proposal: Any = None

    def _barrier(self, state: np.ndarray) -> float:
        """``B``: the pair barrier's margin of the SC's braking from ``state``, clipped (m)."""
        return float(np.clip(self.pair.braking_margins(state)[0], -MARGIN_CLIP, MARGIN_CLIP))

    def _observe(self) -> np.ndarray:
        """The AC's proposal at the current state, and the meta-controller's input."""
        self._proposal = self._policy(self._observation)
        action = self.shield.validate_action(self._proposal)
        margins = self.shield.assess(self._state, action, None).proposed_margins
        named = dict(zip(self.shield.names, margins.tolist(), strict=True))
        return INPUTS.vector(highway_features(self._state), named, self.switching.mode)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode (the next AC in turn; ``seed`` seeds the traffic and the AC)."""
        super().reset(seed=seed)
        self._episode += 1
        self._policy = self.policies[self._episode % len(self.policies)]
        self._policy.seed(seed)
        self._observation, info = self.env.reset(seed=seed)
        self._state = self.adapter.state(self.env, self._observation, info)
        self.shield.reset()
        return self._observe(), {}

    def step(self, action: int):
        """Apply the choice, let the shield decide, step highway-env; the shaped reward."""
        self.switching.choice = Choice(int(action))
        before = self._barrier(self._state)
        decision = self.shield.step(self._state, self._proposal)
        self.adapter.before_step(self.env, decision)
        executed = self.shield.env_action(decision.executed, self.env.action_space)
        self._observation, reward, terminated, truncated, info = self.env.step(executed)
        self._state = self.adapter.state(self.env, self._observation, info)
        shaping = self.shaping
        met = self._barrier(self._state) >= (1.0 - shaping.decay) * before
        crashed = bool(info["crashed"])
        reward = (
            float(reward)
            + (shaping.barrier_bonus if met else -shaping.barrier_bonus)
            - shaping.collision_penalty * crashed
            - shaping.sc_cost * (decision.mode.value == "SC")
            - shaping.switch_cost * (decision.event is not None)
        )
        info = {"crashed": crashed, "speed": float(info["speed"]), "decision": decision}
        observation = self._observe() if not (terminated or truncated) else self._last()
        return observation, reward, bool(terminated), bool(truncated), info

    def _last(self) -> np.ndarray:
        """The input at a final state (no proposal asked: the episode is over)."""
        named = dict.fromkeys(self.shield.names, 0.0)
        return INPUTS.vector(highway_features(self._state), named, self.switching.mode)

    def close(self) -> None:
        """Close highway-env."""
        self.env.close()
