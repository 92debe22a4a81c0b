"""highway-env's other scenarios under the automatic preset (issue 14): adversarial policies
that crash raw never crash shielded, and the scene holds what one can collide with."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np
import pytest

from controllers.adversaries import always_faster
from controllers.highway.rule_based import aggressive_driver
from controllers.highway.scene import Scene
from shield.highway.scene_reader import read_scene
from shield.presets.registry import make_preset
from shield.runtime.wrapper import ShieldWrapper

SEEDS = range(4)


def crashes(env_id: str, policy, shielded: bool, steps: int = 20) -> int:
    """Episodes of ``SEEDS`` that end in a crash."""
    count = 0
    for seed in SEEDS:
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


@pytest.mark.parametrize(
    ("env_id", "policy"),
    [
        ("merge-v0", always_faster),
        ("exit-v0", aggressive_driver),
        ("roundabout-v0", always_faster),
    ],
)
def test_adversaries_crash_raw_and_never_shielded(env_id, policy):
    assert crashes(env_id, policy, shielded=False) >= 1
    assert crashes(env_id, policy, shielded=True) == 0


def test_the_scene_holds_merge_v0s_obstacle_at_rest():
    env = gym.make("merge-v0")
    env.reset(seed=0)
    env.unwrapped.vehicle.position[0] = 200.0  # within the scene's reach of the obstacle (310 m)
    obstacle = env.unwrapped.road.objects[0]
    others = Scene.from_state(read_scene(env)).others
    ego = env.unwrapped.vehicle
    lane = env.unwrapped.road.network.get_lane(ego.lane_index)
    s = lane.local_coordinates(obstacle.position)[0] - lane.local_coordinates(ego.position)[0]
    rows = others[np.isclose(others[:, 0], s)]
    assert len(rows) == 1 and rows[0, 2] == 0.0 and rows[0, 5] == obstacle.LENGTH
