"""Transitions collected on highway-env's ``highway-fast-v0``: named policies drive episodes at
several traffic densities, and each step becomes a record of
:mod:`~shield.highway.transitions`, stacked into the arrays of :mod:`~shield.highway.dataset`.

Policies (:data:`POLICIES`): ``random`` (uniform meta-actions), ``aggressive``
(:func:`~controllers.highway.rule_based.aggressive_driver`), ``dqn`` (the shipped DQN,
``highway-dqn``) and ``idm`` (:class:`~controllers.highway.rule_based.IDMFollower`, which drives
the ego's pedal through :func:`~shield.highway.actuator.controller_action`). Nothing shields
them: the data shows what each does on its own.

Deterministic: episode ``i`` of every (policy, density) pair resets the environment with
``seed + i`` and seeds the policy's randomness with it too, so the same arguments give the same
arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.highway.rule_based import IDMFollower, aggressive_driver
from controllers.policies import CallablePolicy, PolicyAdapter, RandomPolicy, load_policy

from .actuator import controller_action
from .behavior_defaults import restore_behavior_defaults
from .dataset import transition_arrays
from .presets import SAFETY_BRAKE
from .scene_reader import read_scene
from .transitions import transition_record

ENV_ID = "highway-fast-v0"
POLICIES = ("random", "aggressive", "dqn", "idm")


class _ControllerPolicy(PolicyAdapter):
    """A safety controller driving alone (it reads the env's true scene, not the observation)."""

    def __init__(self, env: gym.Env, controller: Any, name: str) -> None:
        self.env, self.controller, self.name = env, controller, name

    def __call__(self, observation: Any) -> Any:
        """The controller's meta-action, its acceleration commanded for the step."""
        return controller_action(self.env, self.controller)


def make_policy(name: str, env: gym.Env) -> PolicyAdapter:
    """The policy called ``name`` (one of :data:`POLICIES`) for ``env``; ``ValueError`` for
    another name."""
    if name == "random":
        return RandomPolicy(env.action_space)
    if name == "aggressive":
        return CallablePolicy(aggressive_driver, name)
    if name == "dqn":
        return load_policy("highway-dqn", env.action_space)
    if name == "idm":
        return _ControllerPolicy(env, IDMFollower(env.unwrapped.action_type.actions), name)
    raise ValueError(f"unknown policy {name!r}; the policies are {', '.join(POLICIES)}")


def traffic_env(density: float) -> gym.Env:
    """``highway-fast-v0`` with ``vehicles_density`` set to ``density``."""
    import highway_env  # noqa: F401 - registers highway-env's environments

    return gym.make(ENV_ID, config={"vehicles_density": float(density)})


def drive_episode(
    env: gym.Env, policy: PolicyAdapter, seed: int, max_steps: int, safety_brake: float
) -> list[dict[str, Any]]:
    """One episode's transition records (:func:`~shield.highway.transitions.transition_record`,
    with ``step`` and ``seed``), at most ``max_steps`` of them; an episode cut by
    ``max_steps`` has its last record ``truncated``."""
    policy.seed(seed)
    restore_behavior_defaults()  # another env in this process may have changed them
    observation, _ = env.reset(seed=seed)
    scene = read_scene(env)
    records = []
    for step in range(max_steps):
        action = int(policy(observation))
        observation, reward, terminated, truncated, info = env.step(action)
        next_scene = read_scene(env)
        truncated = bool(truncated or (step + 1 == max_steps and not terminated))
        record = transition_record(
            scene, action, next_scene, reward=reward, terminated=terminated,
            truncated=truncated, info=info, safety_brake=safety_brake,
        )  # fmt: skip
        records.append({**record, "step": step, "seed": seed})
        if terminated or truncated:
            break
        scene = next_scene
    return records


def collect(
    policies: Sequence[str] = POLICIES,
    densities: Sequence[float] = (1.0, 1.5),
    episodes: int = 10,
    max_steps: int = 30,
    seed: int = 0,
    safety_brake: float = SAFETY_BRAKE,
    on_episode: Callable[[], None] | None = None,
) -> dict[str, np.ndarray]:
    """The transitions of ``episodes`` episodes of every policy at every density (in that
    order: policy, then density, then episode), as the arrays of
    :func:`~shield.highway.dataset.transition_arrays`; ``on_episode`` is called after each
    episode. ``safety_brake`` (m/s^2) is the deceleration the RSS labels assume the ego's safety
    controller brakes at (the highway shield's, by default)."""
    for name, value in (("episodes", episodes), ("max_steps", max_steps)):
        if value < 1:
            raise ValueError(f"{name} must be at least 1, got {value}")
    unknown = [name for name in policies if name not in POLICIES]
    if unknown or not policies or not densities:
        raise ValueError(
            f"policies must be some of {', '.join(POLICIES)} (got {list(policies)}), "
            f"with at least one density (got {list(densities)})"
        )
    records: list[dict[str, Any]] = []
    number = 0
    for index, name in enumerate(policies):
        for density in densities:
            env = traffic_env(density)
            policy = make_policy(name, env)
            for i in range(episodes):
                for record in drive_episode(env, policy, seed + i, max_steps, safety_brake):
                    records.append(
                        {**record, "policy": index, "density": density, "episode": number}
                    )
                number += 1
                if on_episode is not None:
                    on_episode()
            env.close()
    config = {
        "env_id": ENV_ID, "densities": [float(d) for d in densities], "episodes": episodes,
        "max_steps": max_steps, "seed": seed, "safety_brake": safety_brake,
    }  # fmt: skip
    return transition_arrays(records, policies, config)
