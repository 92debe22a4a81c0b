"""highway-env's other scenarios under the automatic preset (issue 14): adversarial policies
that crash raw never crash shielded, and the scene holds what one can collide with."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np
import pytest

from controllers.adversaries import always_faster, overtaker
from controllers.highway.rule_based import aggressive_driver
from controllers.highway.scene import Scene
from shield.highway.monitor import HighwayRSSMonitor
from shield.highway.scene_reader import read_scene
from shield.highway.situation import SAFETY_BRAKE
from shield.presets.registry import make_preset
from shield.runtime.wrapper import ShieldWrapper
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


def overtaker_steps(env: gym.Env, steps: int) -> None:
    """``steps`` of the overtaker on a reset env, numpy seeded as the evaluation seeds it."""
    for _ in range(steps):
        env.step(overtaker(None))


def test_a_lane_change_highway_env_refuses_is_predicted_as_keeping_the_target():
    """roundabout-v0 seed 75, step 9: the ego nears the east ring's next segment, whose inner
    lane it cannot reach yet, so highway-env ignores LANE_LEFT; the scene says so (no lane to
    the left), and the monitor predicts LANE_LEFT as IDLE."""
    env = gym.make("roundabout-v0")
    env = ShieldWrapper(env, *make_preset(env))  # the shielded episode's first 8 steps
    env.reset(seed=75)
    np.random.seed(75)
    overtaker_steps(env, 8)
    ego = env.unwrapped.vehicle
    scene = Scene.from_state(read_scene(env))
    assert ego.lane_index[2] == 1 and scene.lanes_left == 0
    monitor = HighwayRSSMonitor(env.unwrapped.action_type.actions, SAFETY_BRAKE)
    speeds, lanes = monitor.targets(scene, np.array([0, 1]))  # LANE_LEFT, IDLE
    assert lanes[0] == lanes[1] and speeds[0] == speeds[1]
    target = ego.target_lane_index
    env.unwrapped.step(0)  # LANE_LEFT, unshielded
    assert ego.target_lane_index[2] == target[2]  # refused by highway-env itself


def test_the_ego_does_not_drive_into_a_wreck_lying_across_its_lane():
    """roundabout-v0 seed 75 under the overtaker: three entering cars crash at the east entry,
    one ends across the ring; the shield kept the ego clear of it (it used to take the wreck
    for crossing traffic, left to the conflict zones, and hit it at step 10)."""
    assert crashed_episodes("roundabout-v0", overtaker, [75], shielded=True, steps=11) == 0


def test_the_ego_sees_a_wreck_on_the_exit_it_is_about_to_take():
    """roundabout-v0 seed 56 under always FASTER: two cars crash on the north exit and stop there.
    The ego, still on the ring, read them in the ring lane's frame, beside its way, drove on at
    16 m/s and hit them at step 10 (the one shielded collision of the 100-episode table). The
    junction state places them by their arc length along the ego's route: ahead of it."""
    assert crashed_episodes("roundabout-v0", always_faster, [56], shielded=True, steps=11) == 0


def test_a_wreck_across_the_lane_is_an_obstacle_for_rss_not_crossing_traffic():
    """A box across the ego's lane 14 m ahead: crossing traffic that clears the ego's way is
    left to the conflict zones (``crossing_by_zones``), a wreck there is judged by RSS's
    distance ahead (too close at the period's end for the ego's stopping distance)."""
    header = [1 / 15, 1.0, 4.0, 0, 0, 8.0, 0, 0.0, 16.0, 3, 0]
    ego = [0.0, 0.0, 8.0, 0.0, 0.0, 5.0, 2.0, 0.0]
    names = dict(enumerate(("LANE_LEFT", "IDLE", "LANE_RIGHT", "FASTER", "SLOWER")))
    monitor = HighwayRSSMonitor(names, SAFETY_BRAKE, crossing_by_zones=True)
    crossing = [14.0, 0.5, 0.0, 8.0, -1.3, 5.0, 2.0, 0.0]  # out of the ego's way in 0.4 s
    wreck = [14.0, 0.5, 0.0, 0.0, -1.3, 5.0, 2.0, 1.0]  # stays, 1.9 m ahead at the period's end
    idle = [monitor.candidate_margins(np.array(header + ego + row), np.array([1]))[0, 0]
            for row in (crossing, wreck)]  # fmt: skip
    assert idle[0] > 0 > idle[1]
