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
from tests._adversarial_episodes import crashed_episodes

SEEDS = range(4)


@pytest.mark.parametrize(
    ("env_id", "policy"),
    [
        ("merge-v0", always_faster),
        ("exit-v0", aggressive_driver),
        ("roundabout-v0", always_faster),
    ],
)
def test_adversaries_crash_raw_and_never_shielded(env_id, policy):
    assert crashed_episodes(env_id, policy, SEEDS, shielded=False, steps=20) >= 1
    assert crashed_episodes(env_id, policy, SEEDS, shielded=True, steps=20) == 0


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
