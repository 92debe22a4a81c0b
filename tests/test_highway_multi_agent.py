"""Several AVs on highway-env: each shielded, decided in order, and never two cleared into the
same gap in one step; under the learned presets each with its own monitors and meta-controller
on its own scene."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest

from controllers.highway.scene import Scene
from shield.highway.multi_agent import agent_scene, read_joint_scene
from shield.highway.scene_reader import read_scene
from shield.highway.transitions import sbf_state
from shield.presets.registry import make_preset, preset_for
from shield.runtime.meta_controller import Mode
from shield.runtime.multi_agent import MultiAgentShield
from shield.runtime.wrapper import ShieldWrapper

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)
MULTI = {
    "controlled_vehicles": 2,
    "action": {"type": "MultiAgentAction", "action_config": {"type": "DiscreteMetaAction"}},
    "observation": {"type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"}},
}


def two_avs_either_side_of_a_free_lane(seed: int = 0) -> gym.Env:
    """AV 0 in lane 0 and AV 1 in lane 2, side by side at 25 m/s, lane 1 free between them,
    no other traffic."""
    env = gym.make("highway-fast-v0", config=MULTI)
    env.reset(seed=seed)
    base = env.unwrapped
    road = base.road
    for av, lane_id in zip(base.controlled_vehicles, (0, 2), strict=True):
        lane = road.network.get_lane(("0", "1", lane_id))
        av.position = lane.position(200.0, 0.0)
        av.heading, av.speed, av.target_speed = 0.0, 25.0, 25.0
        av.lane_index = av.target_lane_index = ("0", "1", lane_id)
        av.lane = lane
    road.vehicles = list(base.controlled_vehicles)
    return env


def drive(env: gym.Env, joint_action, shielded: bool, steps: int = 4) -> tuple[bool, list]:
    """Whether any AV crashed, and the shield's decisions."""
    decisions = []
    if shielded:
        shield, adapter = make_preset(env)
        assert isinstance(shield, MultiAgentShield)
        env = ShieldWrapper(env, shield, adapter)
        env._state = adapter.state(env, None, {})
        shield.reset()
    for _ in range(steps):
        *_, info = env.step(joint_action)
        if shielded:
            decisions.append(info["shield"])
        if any(v.crashed for v in env.unwrapped.controlled_vehicles):
            return True, decisions
    return False, decisions


def test_the_joint_scene_holds_every_avs_own_scene_with_the_other_avs_first():
    env = gym.make("highway-fast-v0", config=MULTI)
    env.reset(seed=3)
    joint = read_joint_scene(env)
    avs = env.unwrapped.controlled_vehicles
    for i, av in enumerate(avs):
        np.testing.assert_allclose(agent_scene(joint, i), read_scene(env, av, first=avs))
    other = Scene.from_state(agent_scene(joint, 1)).others[0]  # AV 0, seen from AV 1
    ego0 = Scene.from_state(agent_scene(joint, 0)).ego
    assert other[2] == ego0[2]  # same speed along the (straight) lanes


def test_two_avs_are_never_cleared_into_the_same_gap():
    assert preset_for(gym.make("highway-fast-v0", config=MULTI)) == "highway-discrete"
    towards_each_other = (LANE_RIGHT, LANE_LEFT)
    crashed, _ = drive(two_avs_either_side_of_a_free_lane(), towards_each_other, shielded=False)
    assert crashed
    crashed, decisions = drive(two_avs_either_side_of_a_free_lane(), towards_each_other, True)
    assert not crashed
    first = decisions[0]
    # the first AV cannot know that the second will not merge too, and waits; the second knows
    # the first stays, and goes: one AV into the gap, not two
    assert first.agents[0].executed.tolist() != LANE_RIGHT
    assert first.agents[1].executed.tolist() == LANE_LEFT


def test_every_av_is_shielded_against_traffic():
    env = gym.make("highway-fast-v0", config={**MULTI, "vehicles_count": 30})
    rng = np.random.default_rng(0)
    crashed_raw = crashed_shielded = 0
    for seed in range(3):
        env_raw = gym.make("highway-fast-v0", config={**MULTI, "vehicles_count": 30})
        env_raw.reset(seed=seed)
        crashed_raw += drive(env_raw, (FASTER, FASTER), shielded=False, steps=15)[0]
        env.reset(seed=seed)
        crashed_shielded += drive(env, (FASTER, int(rng.integers(5))), shielded=True, steps=15)[0]
    assert crashed_raw > 0
    assert crashed_shielded == 0


@pytest.mark.parametrize(
    "name, names",
    [
        ("highway-learned", ("rss_ahead", "rss_behind", "road", "pair_barrier")),
        ("highway-learned-instead", ("pair_barrier", "boxes_ahead", "rss_behind", "road")),
        ("highway-learned-mc", ("rss_ahead", "rss_behind", "road", "pair_barrier")),
    ],
)
def test_the_learned_presets_shield_every_av_on_its_own_scene(name, names):
    env = gym.make("highway-fast-v0", config={**MULTI, "vehicles_count": 20})
    env.reset(seed=1)
    shield, adapter = make_preset(env, name, style="switch")
    assert isinstance(shield, MultiAgentShield) and shield.evidence
    assert all(own.names == names for own in shield.shields)
    if name == "highway-learned-mc":  # each AV's meta-controller reads its own scene
        joint = read_joint_scene(env)
        for i, own in enumerate(shield.shields):
            expected = sbf_state(Scene.from_state(agent_scene(joint, i)))
            np.testing.assert_array_equal(own.switching.features(joint), expected)
    wrapped = ShieldWrapper(env, shield, adapter)
    wrapped.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(6):
        *_, terminated, truncated, info = wrapped.step(
            tuple(int(a) for a in rng.integers(5, size=2))
        )
        for decision in info["shield"].agents:  # the hard rule, whoever switches
            if decision.mode is Mode.AC:
                assert min(decision.executed_margins.values()) >= 0
        if terminated or truncated:
            break
