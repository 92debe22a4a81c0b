"""Junctions (issue 14): the conflict zones of the road network against dense sampling, the yield
rule on hand-made zones, the preset chosen for intersection-v0 and roundabout-v0, and
adversarial policies that crash raw and never shielded."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from controllers.adversaries import always_faster, rushing_through
from shield.highway.conflicts import BODY_LENGTH, BODY_WIDTH, LANE_STEP, lane_conflicts
from shield.highway.junction import ConflictZoneMonitor
from shield.highway.monitor import BRAKE_CANDIDATE, PEDAL_CANDIDATES, PEDALS, HighwayRSSMonitor
from shield.presets.registry import preset_for
from tests._adversarial_episodes import crashed_episodes

NAMES = {0: "SLOWER", 1: "IDLE", 2: "FASTER"}  # intersection-v0's longitudinal actions
SLOWER, IDLE, FASTER = 0, 1, 2


def _centreline(lane, start: float = 0.0, end: float | None = None) -> np.ndarray:
    end = lane.length if end is None else end
    return np.array([lane.position(s, 0.0) for s in np.arange(start, end + 1e-9, 0.1)])


@pytest.mark.parametrize("env_id", ["intersection-v0", "roundabout-v0"])
def test_every_zone_is_where_the_centrelines_come_within_two_bodies(env_id):
    env = gym.make(env_id)
    network = env.unwrapped.road.network
    table = lane_conflicts(network)
    lanes = network.lanes_dict()
    reach = BODY_WIDTH + 0.5 * BODY_LENGTH  # the widest reach, at right angles
    for (a, b), zones in table.items():
        for a_in, a_out, b_in, b_out in zones:
            # the oracle: the least distance between the two stretches, sampled every 0.1 m
            near = cdist(
                _centreline(lanes[a], max(a_in, 0.0), min(a_out, lanes[a].length)),
                _centreline(lanes[b], max(b_in, 0.0), min(b_out, lanes[b].length)),
            ).min()
            if a[1] == b[1]:  # a merge's zone reaches past both ends, where they meet
                assert near <= reach + 2 * LANE_STEP + 3.0
            else:
                assert near <= reach + 2 * LANE_STEP
    # and no stretch of a lane that passes within one body width of another lane's centreline
    # (crossing it, not parting from it nor following it) is missed
    for a, lane_a in lanes.items():
        for b, lane_b in lanes.items():
            if a[:2] == b[:2] or a[0] == b[0] or a[1] == b[0] or b[1] == a[0]:
                continue
            points, other = _centreline(lane_a), _centreline(lane_b)
            close = cdist(points, other).min(axis=1) < BODY_WIDTH - 2 * LANE_STEP
            if close.any():
                s = np.flatnonzero(close)[0] * 0.1
                zones = table.get((a, b), [])
                assert any(z[0] - LANE_STEP <= s <= z[1] + LANE_STEP for z in zones), (a, b, s)


def zone_state(rows: list[list[float]], ego_speed: float) -> np.ndarray:
    """A junction state: the ego alone on a straight lane at ``ego_speed`` (its target), and the
    given conflict rows."""
    scene = [
        *[1 / 15, 1.0, 4.0, 0, 0, ego_speed, 0, 0.0, 9.0, 3, 0],
        *[0.0, 0.0, ego_speed, 0.0, 0.0, 5.0, 2.0, 0.0],
    ]
    return np.array([1.0, float(len(scene)), *scene, *np.ravel(rows)])


@pytest.fixture(scope="module")
def monitor():
    return ConflictZoneMonitor(HighwayRSSMonitor(NAMES))


def margin(monitor, state, action) -> float:
    return float(monitor.candidate_margins(state, np.array([action]))[0, 0])


def test_far_from_every_zone_everything_is_safe(monitor):
    state = zone_state([[60.0, 75.0, 60.0, 75.0, 8.0, -1.0, 10.0]], 9.0)
    assert all(margin(monitor, state, a) > 0 for a in (SLOWER, IDLE, FASTER, BRAKE_CANDIDATE))


def test_before_a_zone_a_vehicle_with_priority_is_about_to_enter_the_ego_stops(monitor):
    # the ego 12 m before the zone at 9 m/s; the other, with priority, 10 m from it at 8 m/s
    state = zone_state([[12.0, 27.0, 10.0, 25.0, 8.0, -1.0, 10.0]], 9.0)
    assert margin(monitor, state, FASTER) < 0  # neither stops before it nor clears it first
    assert margin(monitor, state, BRAKE_CANDIDATE) >= 0  # braking stops before the zone


def test_inside_a_zone_braking_is_unsafe_and_clearing_it_is_safe(monitor):
    # the ego's front 2 m into the zone at 6 m/s, the other 30 m away at 8 m/s
    state = zone_state([[-2.0, 10.0, 30.0, 45.0, 8.0, -1.0, 10.0]], 6.0)
    assert margin(monitor, state, BRAKE_CANDIDATE) < 0  # it would stop in the other's way
    pedals = monitor.candidate_margins(state, PEDAL_CANDIDATES)[:, 0]
    assert pedals[PEDALS.index(3.0)] >= 0  # going on at +3 m/s^2 clears it in time


def test_a_vehicle_without_priority_that_can_stop_yields(monitor):
    # the same approach, but the ego's lane has priority and the other can stop before the zone
    state = zone_state([[12.0, 27.0, 40.0, 55.0, 8.0, +1.0, 10.0]], 9.0)
    assert margin(monitor, state, FASTER) >= 0


@given(st.floats(0.0, 60.0), st.floats(0.0, 10.0), st.floats(0.0, 60.0), st.floats(0.0, 10.0))
def test_stopping_before_a_zone_is_safe_whenever_braking_stops_in_time(ego_in, v, other_in, u):
    state = zone_state([[ego_in, ego_in + 15.0, other_in, other_in + 15.0, u, -1.0, 10.0]], v)
    monitor = ConflictZoneMonitor(HighwayRSSMonitor(NAMES, compiled=False))
    braking = margin(monitor, state, BRAKE_CANDIDATE)
    stop = v / 15 + (v + 3.5 / 15) ** 2 / 12.0  # respond one step (at most +3.5), brake at 6
    if ego_in > stop + 0.1:  # braking stops before the zone: safe, whoever comes
        assert braking >= 0


def test_junctions_get_the_junction_preset_and_roads_the_highway_one():
    assert preset_for(gym.make("intersection-v0")) == "highway-junction"
    assert preset_for(gym.make("roundabout-v0")) == "highway-junction"
    for env_id in ("highway-fast-v0", "merge-v0", "exit-v0", "two-way-v0"):
        assert preset_for(gym.make(env_id)) == "highway-discrete"


@pytest.mark.parametrize(
    ("env_id", "policy", "seeds"),
    [
        ("intersection-v0", rushing_through, [3, 4, 5, 6]),
        ("roundabout-v0", always_faster, [0, 1, 4, 6]),
    ],
)
def test_adversaries_crash_raw_at_junctions_and_never_shielded(env_id, policy, seeds):
    assert crashed_episodes(env_id, policy, seeds, shielded=False, steps=15) == len(seeds)
    assert crashed_episodes(env_id, policy, seeds, shielded=True, steps=15) == 0
