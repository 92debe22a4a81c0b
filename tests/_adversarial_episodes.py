"""Adversarial episodes on highway-env's scenarios, raw or behind the automatic preset, for the
scenario tests (issue 14): how many crash, or how one ends."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np

from shield.presets.registry import make_preset
from shield.runtime.wrapper import ShieldWrapper


def crashed_episodes(
    env_id: str, policy: Callable, seeds: Iterable[int], shielded: bool, steps: int
) -> int:
    """How many of the episodes (one per seed, at most ``steps`` steps, ``numpy.random`` seeded
    as the evaluation seeds it) of ``policy`` on ``env_id`` end in a crash."""
    count = 0
    for seed in seeds:
        env = gym.make(env_id)
        if shielded:
            env = ShieldWrapper(env, *make_preset(env))
        env.reset(seed=seed)
        np.random.seed(seed)
        for _ in range(steps):
            *_, terminated, truncated, info = env.step(policy(None))
            if terminated or truncated:
                break
        count += bool(info["crashed"])
    return count


def episode_outcome(env: gym.Env, act: Callable, seed: int, steps: int, shielded: bool) -> str:
    """``"crash"``, ``"off road"`` or ``"ok"``: how at most ``steps`` steps of ``act``
    (``observation -> action``) end on ``env`` reset with ``seed``, behind its automatic preset
    when ``shielded``."""
    if shielded:
        env = ShieldWrapper(env, *make_preset(env))
    observation, _ = env.reset(seed=seed)
    for _ in range(steps):
        observation, _, terminated, truncated, info = env.step(act(observation))
        if info["crashed"]:
            return "crash"
        if not env.unwrapped.vehicle.on_road:
            return "off road"
        if terminated or truncated:
            break
    return "ok"
