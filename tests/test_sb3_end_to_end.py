"""Stable-Baselines3 DQN and PPO, trained inside the shield (safe exploration) and deployed
behind it with ShieldedPolicy: no collision, and the DQN's own Q-values pick the correction."""

from __future__ import annotations

import numpy as np
import pytest

from shield.envs.integrators import SingleIntegratorObstacles
from shield.presets.registry import make_preset
from shield.runtime.deployment import ShieldedPolicy
from shield.runtime.wrapper import ShieldWrapper

sb3 = pytest.importorskip("stable_baselines3")


def deploy(model, kind: str, episodes: int = 3) -> list:
    env = SingleIntegratorObstacles(action_type=kind, max_steps=80)
    shield, adapter = make_preset(env)
    policy = ShieldedPolicy(model, shield, adapter)
    decisions = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=100 + episode)
        start = True
        for _ in range(80):
            action, _ = policy.predict(observation, episode_start=start)
            start = False
            observation, _, terminated, truncated, info = env.step(
                shield.env_action(action, env.action_space)
            )
            assert not info["collision"]
            decisions.append(policy.last_decision)
            if terminated or truncated:
                break
    return decisions


def test_dqn_trains_inside_the_shield_and_deploys_behind_it_with_its_q_values():
    env = SingleIntegratorObstacles(action_type="discrete", max_steps=80)
    shield, adapter = make_preset(env)
    wrapped = ShieldWrapper(env, shield, adapter, intervention_penalty=0.1)
    model = sb3.DQN("MlpPolicy", wrapped, learning_starts=50, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert deploy(model, "discrete")
    policy = ShieldedPolicy(model, shield, adapter)
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = [  # 0.05 m outside each obstacle's edge, all around
        np.array([o.x, o.y]) + (o.radius + 0.05) * np.array([np.cos(t), np.sin(t)])
        for o in env.obstacles
        for t in angles
    ]
    corrected = 0
    for observation in ring:
        q_values = policy.policy.q_values(observation)
        action, _ = policy.predict(observation, episode_start=True)
        safe = (shield.candidate_margins(observation) >= 0).all(axis=1)
        assert safe[int(action)] and q_values[int(action)] == q_values[safe].max()
        corrected += not safe[int(np.argmax(q_values))]
    assert corrected > 0  # the DQN's own choice was unsafe somewhere, and was corrected


def test_ppo_trains_inside_the_shield_and_deploys_behind_it():
    env = SingleIntegratorObstacles(action_type="box", max_steps=80)
    shield, adapter = make_preset(env)
    wrapped = ShieldWrapper(env, shield, adapter)
    model = sb3.PPO("MlpPolicy", wrapped, n_steps=128, batch_size=64, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    decisions = deploy(model, "box")
    assert decisions and all(np.isfinite(d.executed).all() for d in decisions)
