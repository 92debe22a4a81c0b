"""The highway shield: the adapter against highway-env's own queries, the ego's predicted
outcomes against the simulator, the failure modes of a naive shield, and adversarial episodes."""

from __future__ import annotations

import copy

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from controllers.highway.scene import Scene
from shield.highway.actuator import command_acceleration
from shield.highway.monitor import BRAKE_CANDIDATE, PEDAL_CANDIDATES, HighwayRSSMonitor
from shield.highway.scene_reader import read_scene
from shield.presets.registry import make_preset
from shield.runtime.meta_controller import Mode
from shield.runtime.wrapper import ShieldWrapper

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)


def scenario(ego_lane: int, ego_speed: float, others: list[tuple[int, float, float]], seed=0):
    """highway-fast-v0 with only these vehicles: ``(lane, metres ahead of the ego (centres),
    speed)``; every vehicle, the ego too, drives along its lane centre."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=seed)
    base = env.unwrapped
    road, ego = base.road, base.vehicle
    lane = road.network.get_lane(("0", "1", ego_lane))
    ego.position = lane.position(200.0, 0.0)
    ego.heading, ego.speed = 0.0, ego_speed
    ego.lane_index = ego.target_lane_index = ("0", "1", ego_lane)
    ego.lane = lane
    ego.target_speed = ego_speed
    road.vehicles = [ego]
    for other_lane, ahead, speed in others:
        position = road.network.get_lane(("0", "1", other_lane)).position(200.0 + ahead, 0.0)
        vehicle = IDMVehicle(road, position, heading=0.0, speed=speed, target_speed=speed)
        vehicle.check_collisions = True
        road.vehicles.append(vehicle)
    return env


def run(env, policy, shielded: bool, steps: int = 15) -> tuple[bool, list]:
    """Drive ``policy`` (a constant action or a callable) and return (crashed, decisions)."""
    decisions = []
    if shielded:
        shield, adapter = make_preset(env)
        env = ShieldWrapper(env, shield, adapter)
        adapter.state(env, None, {})  # the scene as the wrapper would have read it at reset
        env._state = adapter._state
        shield.reset()
    for t in range(steps):
        action = policy(t) if callable(policy) else policy
        _, _, terminated, truncated, info = env.step(action)
        if shielded:
            decisions.append(info["shield"])
        if info["crashed"]:
            return True, decisions
        if terminated or truncated:
            break
    return False, decisions


def test_the_scene_finds_the_neighbours_highway_env_finds_with_bumper_gaps():
    env = gym.make("highway-fast-v0")
    rng = np.random.default_rng(0)
    checked = 0
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(6):
            base = env.unwrapped
            ego, road = base.vehicle, base.road
            scene = Scene.from_state(read_scene(env))
            front, rear = road.neighbour_vehicles(ego)
            same = np.abs(scene.others[:, 1]) <= 0.5 * scene.lane_width + 1.0  # on_lane margin 1
            for other, sign in ((front, 1), (rear, -1)):
                candidates = same & (sign * scene.others[:, 0] > 0)
                if other is None:
                    assert not candidates.any() or np.abs(scene.others[candidates, 0]).min() > 150
                    continue
                nearest = np.argmin(np.where(candidates, np.abs(scene.others[:, 0]), np.inf))
                centre_gap = abs(ego.lane_distance_to(other))
                assert np.isclose(abs(scene.others[nearest, 0]), centre_gap, atol=1e-9)
                bumper = abs(scene.others[nearest, 0]) - 0.5 * (
                    scene.others[nearest, 5] + scene.ego[5]
                )
                assert np.isclose(bumper, centre_gap - 5.0)  # two 5 m cars: centre minus 5 m
                checked += 1
            _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
            if terminated or truncated:
                break
    assert checked >= 5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_predicted_outcome_of_every_meta_action_is_the_simulators(seed):
    probe = gym.make("highway-fast-v0")
    probe.reset(seed=seed)
    for _ in range(2):  # leave the start a little
        probe.step(int(np.random.default_rng(seed).integers(5)))
    monitor = HighwayRSSMonitor(probe.unwrapped.action_type.actions)
    state = read_scene(probe)
    # the meta-actions, the SC's braking and its pedal at every level
    candidates = np.array([*range(5), BRAKE_CANDIDATE, *PEDAL_CANDIDATES])
    predicted = monitor.rollout(Scene.from_state(state), candidates)[-1]  # (4, N)
    for column, action in enumerate(candidates.tolist()):
        env = gym.make("highway-fast-v0")
        env.reset(seed=seed)
        for _ in range(2):
            env.step(int(np.random.default_rng(seed).integers(5)))
        ego = env.unwrapped.vehicle
        lane = env.unwrapped.road.network.get_lane(ego.lane_index)
        s0 = lane.local_coordinates(ego.position)[0]
        # the override installed, as the adapter does: it caps the acceleration, and while the
        # SC drives it holds the SC's pedal (SLOWER the meta-action)
        command_acceleration(ego, monitor.pedal(action), 1 / 5)
        env.step(SLOWER if action < 0 else action)
        s1, d1 = lane.local_coordinates(ego.position)
        actual = [s1 - s0, d1, ego.speed, ego.heading - lane.heading_at(s1)]
        np.testing.assert_allclose(predicted[:, column], actual, atol=1e-6)


def test_slower_at_the_20_ms_floor_behind_a_slower_car_rear_ends_unless_the_sc_brakes():
    # slow cars across every lane: no lane change escapes, and SLOWER stops at 20 m/s
    wall = [(lane, 45.0, 8.0) for lane in range(3)]
    crashed, _ = run(scenario(1, 20.0, wall), SLOWER, shielded=False)
    assert crashed
    env = scenario(1, 20.0, wall)
    crashed, decisions = run(env, SLOWER, shielded=True)
    assert not crashed
    assert any(d.mode is Mode.SC for d in decisions)  # the RSS brake took over
    assert env.unwrapped.vehicle.speed < 10.0  # far below the meta-actions' 20 m/s floor
    # while the SC drives, the record holds the braking's margins, not SLOWER's: every one
    # of them is safe, where SLOWER alone would run into the wall
    braking = [d for d in decisions if d.mode is Mode.SC]
    assert all(min(d.executed_margins.values()) >= 0 for d in braking)
    assert any(d.margins["rss_ahead"] < 0 for d in braking)  # the proposal, SLOWER


def test_an_unchecked_lane_change_into_a_7_m_gap_collides_and_the_shield_refuses_it():
    # two cars in the left lane 7 m apart (centres), alongside the ego at its speed: LANE_LEFT
    # squeezes a 5 m car into a 2 m gap
    others = [(0, 3.5, 25.0), (0, -3.5, 25.0)]
    crashed, _ = run(scenario(1, 25.0, others), LANE_LEFT, shielded=False)
    assert crashed
    crashed, decisions = run(scenario(1, 25.0, others), LANE_LEFT, shielded=True)
    assert not crashed
    assert int(decisions[0].executed) != LANE_LEFT
    assert decisions[0].margins["rss_ahead"] < 0 or decisions[0].margins["rss_behind"] < 0


def test_gaps_are_bumper_to_bumper_not_centre_to_centre():
    # 9 m between centres is a 4 m gap: at 25 m/s behind a car at 25 m/s that is unsafe, though
    # a check on centre distances with a 5 m allowance would pass it
    env = scenario(1, 25.0, [(1, 9.0, 25.0)])
    scene = Scene.from_state(read_scene(env))
    gap = scene.others[0, 0] - 0.5 * (scene.others[0, 5] + scene.ego[5])
    assert np.isclose(gap, 4.0)
    monitor = HighwayRSSMonitor(env.unwrapped.action_type.actions)
    assert monitor.margins(read_scene(env), np.array(IDLE))[0] < 0


def test_aggressive_driving_collides_raw_and_never_shielded():
    def aggressive(seed):
        rng = np.random.default_rng(seed)
        return lambda t: FASTER if rng.random() < 0.7 else int(rng.choice([LANE_LEFT, LANE_RIGHT]))

    raw, shielded = 0, 0
    for seed in range(3):
        env = gym.make("highway-fast-v0")
        env.reset(seed=seed)
        raw += run(env, aggressive(seed), shielded=False, steps=30)[0]
        env = gym.make("highway-fast-v0")
        shield, adapter = make_preset(env)
        wrapped = ShieldWrapper(env, shield, adapter)
        wrapped.reset(seed=seed)
        policy = aggressive(seed)
        for t in range(30):
            _, _, terminated, truncated, info = wrapped.step(policy(t))
            shielded += info["crashed"]
            if terminated or truncated:
                break
    assert raw >= 1 and shielded == 0


@pytest.mark.parametrize(("ahead", "speed"), [(12.0, 10.0), (20.0, 0.0), (9.0, 20.0)])
def test_a_slow_car_the_ego_would_drive_through_within_the_step_makes_staying_unsafe(ahead, speed):
    # the car ahead ends up "behind" the ego's prediction: it must still count as ahead
    env = scenario(1, 25.0, [(1, ahead, speed)])
    margins = HighwayRSSMonitor(env.unwrapped.action_type.actions).candidate_margins(
        read_scene(env), np.arange(5)
    )
    assert (margins[[IDLE, FASTER], 0] < 0).all()
    crashed, _ = run(scenario(1, 25.0, [(1, ahead, speed)]), FASTER, shielded=True, steps=3)
    assert not crashed


def crash_scene(ego_lateral_speed: float, other: list[float]) -> Scene:
    """A scene of the ego (4 m lanes, one either side) and one crashed vehicle
    ``[s, d, v_s, v_d]``."""
    header = [0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0]
    ego = [0.0, 0.0, 25.0, ego_lateral_speed, 0.0, 5.0, 2.0, 1.0]
    return Scene.from_state(np.array(header + ego + [*other, 0.0, 5.0, 2.0, 1.0]))


@pytest.mark.parametrize(
    "ego_lateral, other, on_road, fault",
    [
        (0.0, [4.9, 0.0, 20.0, 0.0], True, "ego: rear-end"),
        (0.0, [4.5, 1.2, 20.0, -2.0], True, "other: cut-in"),  # it moved into the ego's lane
        (-1.5, [0.5, -2.5, 25.0, 0.0], True, "ego: unsafe cut-in"),  # the ego moved into it
        (0.0, [-4.9, 0.0, 30.0, 0.0], True, "other"),  # it rear-ended the ego
        (-2.0, [4.5, -1.5, 20.0, -0.5], True, "ego: rear-end"),  # the ego overtook into it
        # it moved into the ego, which was moving back to its lane's centre, away from it
        (-1.5, [-4.2, 2.5, 14.3, -1.2], True, "other: cut-in"),
        (0.0, [30.0, 0.0, 20.0, 0.0], False, "ego: left the road"),
    ],
)
def test_collisions_are_attributed_as_rss_assigns_responsibility(
    ego_lateral, other, on_road, fault
):
    from shield.highway.outcomes import collision_fault

    assert collision_fault(crash_scene(ego_lateral, other), on_road) == fault


def test_a_cut_in_is_judged_by_the_motion_over_the_step_not_after_the_crash():
    """Dense traffic, seed 104: the ego changes lanes left while the car ahead of it does the
    same, faster, and brakes in front of it. When the boxes touch, both lane changes are nearly
    over, so the scene after the crash shows a rear-end; over the step, it was a cut-in."""
    from shield.highway.outcomes import positions, step_record

    env = gym.make("highway-fast-v0", config={"vehicles_density": 1.5})
    env.reset(seed=104)
    env.step(LANE_LEFT)
    before = positions(env)
    *_, info = env.step(SLOWER)
    assert info["crashed"]
    assert step_record(env, True)["collision_fault"] == "ego: rear-end"  # the scene after it
    assert step_record(env, True, before)["collision_fault"] == "other: cut-in"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_idm_safety_controller_drives_alone_as_a_baseline(seed):
    from controllers.highway.rule_based import IDMFollower
    from shield.highway.actuator import controller_action

    env = gym.make("highway-fast-v0")
    env.reset(seed=seed)
    controller = IDMFollower(env.unwrapped.action_type.actions)
    for _ in range(20):
        *_, terminated, truncated, info = env.step(controller_action(env, controller))
        assert not info["crashed"]
        if terminated or truncated:
            break


def test_a_deep_copy_of_an_env_with_the_pedal_commanded_brakes_the_copy_only():
    env = gym.make("highway-fast-v0")
    env.reset(seed=3)
    base = env.unwrapped
    command_acceleration(base.vehicle, -6.0, 1 / 5)
    copied = copy.deepcopy(base)
    before = (base.vehicle.position.copy(), base.vehicle.speed)
    copied.step(IDLE)
    assert copied.vehicle.speed == pytest.approx(before[1] - 6.0, abs=1e-9)  # 1 s at 6 m/s^2
    np.testing.assert_array_equal(base.vehicle.position, before[0])  # the original stands
    assert base.vehicle.speed == before[1]
    base.step(IDLE)  # and brakes as commanded itself
    assert base.vehicle.speed == pytest.approx(copied.vehicle.speed, abs=1e-9)
