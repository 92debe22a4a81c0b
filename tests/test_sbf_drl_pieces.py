"""The pieces of the SBF-DRL comparison: the SR policy's safety reward, a shipped policy driving
every AV, and the benchmark's any-AV collision rate."""

from __future__ import annotations

import json

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest

from controllers.highway.scene import Scene
from controllers.policies import PerAgentPolicy, load_policy
from shield.highway.safety_reward import SafetyRewardWrapper
from shield.highway.scene_reader import read_scene
from shield.highway.situation import rss_danger
from shield.presets.registry import make_preset
from shield.runtime.deployment import policy_preferences

MULTI = {
    "controlled_vehicles": 2,
    "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
    "observation": {"type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"}},
}
FASTER = 3


def test_the_safety_reward_takes_off_exactly_its_penalties():
    """Side by side, the same seed and actions: the wrapped reward is the env's minus the
    collision and danger penalties the step earned, and info says why."""
    plain = gym.make("highway-fast-v0", config={"vehicles_density": 2.5})
    wrapped = SafetyRewardWrapper(gym.make("highway-fast-v0", config={"vehicles_density": 2.5}),
                                  collision_penalty=2.0, danger_penalty=0.25)  # fmt: skip
    plain.reset(seed=3)
    wrapped.reset(seed=3)
    seen_danger = False
    for _ in range(12):
        _, reward, terminated, truncated, info = plain.step(FASTER)
        _, shaped, *_, shaped_info = wrapped.step(FASTER)
        dangerous, margin = rss_danger(Scene.from_state(read_scene(plain)), 6.0)
        assert shaped_info["rss_dangerous"] == dangerous
        assert shaped_info["rss_margin"] == pytest.approx(margin)
        expected = reward - 2.0 * bool(info["crashed"]) - 0.25 * dangerous
        assert shaped == pytest.approx(expected)
        seen_danger |= dangerous
        if terminated or truncated:
            break
    assert seen_danger, "dense traffic with FASTER should end some step RSS-dangerous"


def test_the_safety_reward_refuses_negative_penalties():
    env = gym.make("highway-fast-v0")
    with pytest.raises(ValueError, match="collision_penalty"):
        SafetyRewardWrapper(env, collision_penalty=-1.0)
    with pytest.raises(ValueError, match="safety_brake"):
        SafetyRewardWrapper(env, safety_brake=0.0)


def test_a_shipped_policy_drives_every_av_on_its_own_observation():
    pytest.importorskip("torch")
    env = gym.make("highway-fast-v0", config=MULTI)
    observation, _ = env.reset(seed=0)
    policy = load_policy("highway-dqn", env.action_space)
    assert isinstance(policy, PerAgentPolicy)
    assert policy.mismatch(env.observation_space, env.action_space) == ""
    single = load_policy("highway-dqn", env.action_space.spaces[0])
    assert policy(observation) == tuple(single(part) for part in observation)
    values = policy.q_values(observation)
    for part, value in zip(observation, values, strict=True):
        np.testing.assert_array_equal(value, single.q_values(part))
    shield, _ = make_preset(env)
    preferences = policy_preferences(policy, shield, observation)
    assert len(preferences) == 2 and all(p.shape == (5,) for p in preferences)
    with pytest.raises(ValueError, match="2"):
        policy(observation[:1])
    _, _, terminated, truncated, _ = env.step(policy(observation))
    assert not (terminated and truncated)


def test_any_av_collision_rate_reads_every_av(tmp_path):
    from benchmarks.sbf_drl_table import any_av_collision_rate

    rows = [
        {"columns": {"collision": [False, False], "avs_crashed": [0, 1]}},  # AV 1 crashed
        {"columns": {"collision": [False, False], "avs_crashed": [0, 0]}},
        {"columns": {"collision": [False, True]}},  # one AV: its collision
        {"columns": {"collision": [False, False]}},
    ]
    (tmp_path / "raw.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert any_av_collision_rate(tmp_path, "raw") == 0.5
