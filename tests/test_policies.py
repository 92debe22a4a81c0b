"""Policy adapters, spec strings, and ShieldedPolicy with SB3's predict signature."""

from __future__ import annotations

import numpy as np
import pytest
from test_wrapper import make_shield

from controllers.policies import (
    CallablePolicy,
    RandomPolicy,
    SB3Policy,
    TorchModulePolicy,
    as_policy,
    load_policy,
)
from shield.envs.integrators import SingleIntegratorObstacles
from shield.runtime.deployment import ShieldedPolicy
from shield.runtime.meta_controller import Mode


def straight_ahead(observation):
    """A policy for the obstacle env: full speed along x."""
    return np.array([1.0, 0.0])


def test_callables_and_specs_become_policies():
    env = SingleIntegratorObstacles()
    assert isinstance(as_policy(straight_ahead), CallablePolicy)
    assert isinstance(load_policy("random", env.action_space, seed=0), RandomPolicy)
    policy = load_policy("test_policies:straight_ahead", env.action_space)
    np.testing.assert_array_equal(policy(np.zeros(2)), [1.0, 0.0])
    with pytest.raises(ValueError, match="unknown policy spec"):
        load_policy("nonsense", env.action_space)
    with pytest.raises(FileNotFoundError):
        load_policy("sb3:DQN:/nonexistent.zip", env.action_space)
    with pytest.raises(ValueError, match=r"sb3:ALGO:path\.zip"):
        load_policy("sb3:DQN", env.action_space)


def test_an_exported_torch_program_loads_as_a_policy(tmp_path):
    torch = pytest.importorskip("torch")
    import gymnasium as gym

    program = torch.export.export(torch.nn.Linear(4, 2), (torch.zeros(4),))
    path = tmp_path / "policy.pt"
    torch.export.save(program, path)
    policy = load_policy(f"torch:{path}", gym.spaces.Discrete(2))
    assert isinstance(policy, TorchModulePolicy)
    assert policy(np.zeros(4)) in (0, 1)
    assert policy.q_values(np.zeros(4)).shape == (2,)


def test_an_sb3_dqn_gives_actions_and_q_values(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=0, verbose=0, seed=0)
    model.learn(64)
    model.save(tmp_path / "dqn.zip")
    policy = load_policy(f"sb3:DQN:{tmp_path / 'dqn.zip'}", gym.spaces.Discrete(2))
    assert isinstance(policy, SB3Policy)
    observation = np.zeros(4, dtype=np.float32)
    q = policy.q_values(observation)
    assert q.shape == (2,) and int(policy(observation)) == int(np.argmax(q))


def test_shielded_policy_has_the_sb3_signature_and_survives_a_raising_policy():
    env = SingleIntegratorObstacles()
    calls = []

    def flaky(observation):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("GPU fell off")
        return np.array([1.0, 0.0])

    deployed = ShieldedPolicy(flaky, make_shield(env))
    observation, _ = env.reset(seed=0)
    collisions = 0
    for t in range(80):
        action, state = deployed.predict(observation, episode_start=np.array([t == 0]))
        assert state is None
        if t == 2:
            assert "GPU fell off" in deployed.last_decision.fault
            assert deployed.last_decision.mode is Mode.SC
        observation, _, terminated, _, info = env.step(action)
        collisions += info["collision"]
        if terminated:
            break
    assert collisions == 0
