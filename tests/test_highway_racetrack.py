"""Curved roads and steering-only control (racetrack-v0): the route frame and the curvature
ahead against the lanes' own geometry, the steering bounds on a circular lane against highway-env's
own vehicle model, the cruise control against the RSS bound, and adversaries that crash or leave
the road raw and never shielded."""

from __future__ import annotations

import math

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from highway_env.road.lane import CircularLane, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from hypothesis import given
from hypothesis import strategies as st

from controllers.adversaries import RACETRACK, swerving, track_follower
from controllers.highway.nmpc import HighwayNMPC
from controllers.highway.road_ahead import RoadAhead, road_state, split_road
from controllers.highway.steering_only import SteeringOnly
from shield.highway.actuator import command_acceleration
from shield.highway.continuous import HighwayContinuousMonitor
from shield.highway.curved_road import (
    CURVE_STEP,
    curvature_profile,
    curved_road_state,
    lane_cracks,
    off_road,
    route_chain,
    route_frame,
)
from shield.highway.scene_reader import read_scene
from shield.presets.registry import make_preset, preset_for
from tests._adversarial_episodes import episode_outcome

SIM_DT, POLICY_DT = 1 / 15, 0.2  # racetrack-v0's frequencies


def racetrack(**config) -> gym.Env:
    return gym.make("racetrack-v0", config={**RACETRACK, **config})


def test_the_continuous_preset_is_chosen_for_the_steering_only_racetrack():
    env = racetrack()
    env.reset(seed=0)
    assert preset_for(env) == "highway-continuous"
    _, adapter = make_preset(env)
    state = adapter.state(env, None, {})
    scene, road = split_road(state)
    assert road.cruise == env.unwrapped.vehicle.lane.speed_limit == 10.0
    assert len(scene) == len(read_scene(env))


def test_the_curvature_ahead_is_the_lanes_one_over_their_radius():
    env = racetrack()
    env.reset(seed=1)  # the ego on the first straight, lane 0; the first arc has radius 20 m
    chain = route_chain(env)
    profile = curvature_profile(chain)
    to_arc = chain[0][1].length + chain[0][2]  # m from the ego to the first arc's start
    distances = np.arange(len(profile)) * CURVE_STEP
    on_straight = distances < to_arc - 0.6
    in_arc = (distances > to_arc + 0.6) & (distances < to_arc + chain[1][1].length - 0.6)
    np.testing.assert_allclose(profile[on_straight], 0.0, atol=1e-9)
    # the arc turns left (towards -d), anticlockwise in highway-env's frame
    np.testing.assert_allclose(profile[in_arc], -1 / 20, rtol=1e-6)


@pytest.mark.parametrize("segment", [1, 2, -1])
def test_the_route_frame_places_a_vehicle_by_its_arc_length_along_the_route(segment):
    """A vehicle on another segment of the route, at (s, d) of its lane there, is read at the
    arc length from the ego along the chain and at the same d."""
    env = racetrack(other_vehicles=1)
    env.reset(seed=1)
    chain = route_chain(env)
    index, lane, offset = chain[segment]
    other = env.unwrapped.road.vehicles[1]
    s, d = 0.4 * lane.length, 1.2
    other.position = lane.position(s, d)
    other.heading = lane.heading_at(s)
    other.lane_index, other.lane = index, lane
    row = read_scene(env, frame=route_frame(chain))[11 + 8 : 11 + 16]
    np.testing.assert_allclose(row[:2], [offset + s, d], atol=1e-6)
    assert abs(row[4]) < 1e-9  # parallel to its lane


def circle_road(radius: float, clockwise: bool) -> tuple[Road, CircularLane]:
    """One 5 m lane on a full circle of ``radius`` m."""
    network = RoadNetwork()
    direction = 1 if clockwise else -1
    lane = CircularLane([0, 0], radius, 0.0, direction * 2 * np.pi, clockwise, width=5.0)
    network.add_lane("a", "b", lane)
    return Road(network), lane


def box_across(lane: CircularLane, vehicle: Vehicle) -> tuple[float, float]:
    """The lowest and highest lateral offset (m) of the vehicle's four corners in the lane."""
    c, s = math.cos(vehicle.heading), math.sin(vehicle.heading)
    corners = [
        vehicle.position + np.array([c * a - s * b, s * a + c * b])
        for a in (-2.5, 2.5)
        for b in (-1.0, 1.0)
    ]
    laterals = [lane.local_coordinates(p)[1] for p in corners]
    return min(laterals), max(laterals)


@given(
    st.floats(15.0, 60.0),
    st.booleans(),
    st.floats(-1.2, 1.2),
    st.floats(-0.1, 0.1),
    st.floats(5.0, 15.0),
    st.floats(0.0, 1.0),
    st.booleans(),
)
def test_every_steering_inside_the_bounds_keeps_the_ego_on_a_curved_road(
    radius, clockwise, d, heading, v, pick, steering_only
):
    """On a one-lane circle (edges at +-2.5 m), every steering inside the bounds keeps all four
    corners of highway-env's own vehicle inside the lane at every simulation step of the
    period (the acceleration at the cruise pedal, or anywhere in the bounds)."""
    road, lane = circle_road(radius, clockwise)
    kappa = lane.heading_at(1.0) - lane.heading_at(0.0)
    header = [SIM_DT, POLICY_DT, 5.0, 0, 0, v, 0, v, v, 1, 0]
    ego_row = [0.0, d, v * math.cos(heading), v * math.sin(heading), heading, 5.0, 2.0, 0.0]
    state = road_state(np.array(header + ego_row), RoadAhead(v, 1.0, np.full(40, kappa)))
    monitor = HighwayContinuousMonitor(longitudinal=not steering_only)
    high_a, low_a, low_s, high_s = monitor.bounds(state)
    if low_s > high_s or high_a < low_a:
        return  # the shield hands over to the safety controller
    accel = monitor.pedal(state) if steering_only else low_a + pick * (min(high_a, 5.0) - low_a)
    steer = low_s + pick * (high_s - low_s)
    vehicle = Vehicle(road, lane.position(10.0, d), lane.heading_at(10.0) + heading, v)
    vehicle.act({"acceleration": accel, "steering": steer})
    for _ in range(3):
        vehicle.step(SIM_DT)
        low, high = box_across(lane, vehicle)
        assert low >= -2.5 - 1e-6 and high <= 2.5 + 1e-6, (low, high)


@given(st.floats(3.0, 15.0), st.floats(6.0, 60.0), st.floats(0.0, 15.0), st.floats(5.0, 15.0))
def test_the_cruise_pedal_heads_for_the_cruise_speed_within_the_rss_bound(v, gap, v_lead, cruise):
    """Steering only: the pedal is the cruise control's, towards the cruise speed at most
    2 m/s^2, never above the RSS bound unless it already brakes as hard as it may."""
    header = [SIM_DT, POLICY_DT, 5.0, 0, 1, v, 0, v, v, 1, 0]
    ego = [0.0, 0.0, v, 0.0, 0.0, 5.0, 2.0, 0.0]
    lead = [gap + 5.0, 0.0, v_lead, 0.0, 0.0, 5.0, 2.0, 0.0]
    state = road_state(np.array(header + ego + lead), RoadAhead(cruise, 1.0, np.zeros(10)))
    monitor = HighwayContinuousMonitor(longitudinal=False)
    high, low, *_ = monitor.bounds(state)
    pedal = monitor.pedal(state)
    assert pedal <= min((cruise - v) / POLICY_DT, 2.0) + 1e-9 or pedal == low
    assert pedal <= high + 1e-9 or pedal == low
    assert pedal >= low - 1e-9
    margins = monitor.margins(state, np.zeros(1))
    assert (margins[0] >= 0) == (pedal <= high + 1e-9)


def test_the_nmpc_follows_the_racetrack_alone_steering_and_braking():
    """The safety controller alone on racetrack-v0 for 150 steps (30 s, every curve of the
    first lap and the vehicle ahead): no crash, never off the road."""
    env = racetrack(other_vehicles=1, duration=30)
    env.reset(seed=1)
    controller = SteeringOnly(HighwayNMPC(), (-5.0, 5.0), 5.0)
    vehicle = env.unwrapped.vehicle
    for _ in range(150):
        state = curved_road_state(env)
        action = controller(state)
        command_acceleration(vehicle, controller.acceleration(state), SIM_DT)
        *_, terminated, truncated, info = env.step(action)
        assert not info["crashed"] and vehicle.on_road
        if terminated or truncated:
            break


def outcome(policy, shielded: bool, seed: int, steps: int) -> str:
    env = racetrack(other_vehicles=3, duration=steps * POLICY_DT)
    return episode_outcome(env, policy, seed, steps, shielded)


@pytest.mark.parametrize(
    "policy, raw", [(track_follower, "crash"), (swerving, "off road")], ids=["follower", "swerving"]
)
def test_racetrack_adversaries_fail_raw_and_never_shielded(policy, raw):
    seeds = (1, 2, 5)  # the track follower reaches a slower vehicle within 75 steps on these
    assert [outcome(policy, False, seed, 80) for seed in seeds] == [raw] * 3
    assert [outcome(policy, True, seed, 80) for seed in seeds] == ["ok"] * 3


def test_the_cracks_between_lanes_are_read_where_lanes_are_further_apart_than_wide():
    """racetrack-v0's slanted straight (f -> g): lanes 5 m wide, 5.087 m apart."""
    env = racetrack(other_vehicles=1)
    env.reset(seed=1)
    vehicle = env.unwrapped.vehicle
    lane = env.unwrapped.road.network.get_lane(("f", "g", 0))
    vehicle.position, vehicle.heading = lane.position(10.0, 0.0), lane.heading_at(10.0)
    vehicle.lane_index, vehicle.lane = ("f", "g", 0), lane
    np.testing.assert_allclose(lane_cracks(env, route_chain(env)), [[2.5, 2.587]], atol=1e-3)
    vehicle.lane_index = ("a", "b", 0)
    vehicle.lane = env.unwrapped.road.network.get_lane(vehicle.lane_index)
    assert lane_cracks(env, route_chain(env)).shape == (0, 2)  # the straight's lanes touch


@given(st.floats(0.5, 2.4), st.floats(-0.05, 0.2), st.floats(5.0, 15.0))
def test_no_steering_inside_the_bounds_ends_the_period_in_a_crack(d, heading, v):
    """Two 5 m lanes 5.09 m apart on a straight road: the ego's centre never ends a policy
    period in the 0.09 m between them, where highway-env counts it off the road (every one of
    201 steerings across the bounds, rolled out by highway-env's own vehicle)."""
    header = [SIM_DT, POLICY_DT, 5.0, 0, 1, v, 0, v, v, 1, 0]
    ego = [0.0, d, v * math.cos(heading), v * math.sin(heading), heading, 5.0, 2.0, 0.0]
    crack = (2.5, 2.59)
    road = RoadAhead(v, 1.0, np.zeros(10), np.array([crack]))
    state = road_state(np.array(header + ego), road)
    monitor = HighwayContinuousMonitor(longitudinal=False)
    _, _, low, high = monitor.bounds(state)
    for steer in np.linspace(low, high, 201) if low <= high else []:
        end = vehicle_path_straight(d, heading, v, steer)[-1]
        assert not crack[0] < end < crack[1], (low, high, steer, end)


def vehicle_path_straight(d: float, heading: float, v: float, steer: float) -> list[float]:
    """highway-env's own Vehicle on a straight road, steering held for one policy period: its
    lateral position after each simulation step."""
    network = RoadNetwork()
    network.add_lane("a", "b", StraightLane([0, 0], [10000, 0], width=5.0))
    vehicle = Vehicle(Road(network), [100.0, d], heading, v)
    vehicle.act({"acceleration": 0.0, "steering": steer})
    path = []
    for _ in range(3):
        vehicle.step(SIM_DT)
        path.append(float(vehicle.position[1]))
    return path


@given(st.integers(0, 10_000), st.floats(-8.0, 8.0), st.floats(-0.6, 0.6))
def test_the_off_road_rule_is_highway_envs_own(seed, lateral, turn):
    """Points around racetrack-v0's lanes, at segment joins and inside segments: the vectorised
    rule gives highway-env's closest-lane verdict at every one."""
    env = racetrack()
    env.reset(seed=0)
    network = env.unwrapped.road.network
    rng = np.random.default_rng(seed)
    lanes = [lane for ends in network.graph.values() for ls in ends.values() for lane in ls]
    points, headings = [], []
    for lane in (lanes[i] for i in rng.integers(len(lanes), size=8)):
        s = float(rng.choice([0.0, lane.length, rng.uniform(0, lane.length)]))
        s += float(rng.uniform(-1.5, 1.5))
        points.append(lane.position(s, lateral + float(rng.uniform(-0.1, 0.1))))
        headings.append(lane.heading_at(s) + turn)
    expected = [
        not network.get_lane(network.get_closest_lane_index(p, h)).on_lane(p)
        for p, h in zip(points, headings, strict=True)
    ]
    got = off_road(network, np.array(points), np.array(headings))
    assert got.tolist() == expected
