"""Oncoming traffic on two-way-v0 (issue 14): the highway monitor judges a vehicle heading
against the ego's lane by RSS's opposite-direction distance (``verifiers.rss``, itself checked
against the ad-rss wheel), not as crossing traffic; and adversarial policies that crash raw
never crash shielded."""

from __future__ import annotations

import math

import highway_env  # noqa: F401  (registers the environments)
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.adversaries import always_faster, overtaker
from shield.highway.monitor import HighwayRSSMonitor, highway_rss_parameters
from tests._adversarial_episodes import crashed_episodes
from tests._highway_scenes import NAMES
from verifiers.rss import safe_distance_opposite_direction

IDLE = 1


def oncoming_scene(distance: float, ego_speed: float, other_speed: float, lateral: float):
    """The ego centred in its lane at its target speed, an oncoming car ``distance`` m ahead
    (centres) and ``lateral`` m across, heading against the lane at ``other_speed``."""
    return np.array(
        [
            *[1 / 15, 1.0, 4.0, 1, 0, ego_speed, 0, 20.0, 30.0, 3, 0],
            *[0.0, 0.0, ego_speed, 0.0, 0.0, 5.0, 2.0, 0.0],
            *[distance, lateral, -other_speed, 0.0, -math.pi, 5.0, 2.0, 0.0],
        ]
    )


@pytest.mark.parametrize("compiled", [True, False])
@given(st.floats(60.0, 190.0), st.floats(5.0, 30.0), st.floats(0.0, 30.0))
def test_an_oncoming_car_in_the_lane_needs_rss_opposite_direction_distance(
    compiled, distance, ego_speed, other_speed
):
    monitor = HighwayRSSMonitor(NAMES, compiled=compiled)
    margin = monitor.candidate_margins(
        oncoming_scene(distance, ego_speed, other_speed, 0.0), np.array([IDLE])
    )[0, 0]
    ego, _, others = highway_rss_parameters(1 / 15, monitor.safety_brake)
    # over the period the ego holds its speed, the other comes on speeding up at its worst
    period, a = 1.0, others.accel_max
    closing = other_speed + a * period
    gap = distance - ego_speed * period - (other_speed * period + 0.5 * a * period**2) - 5.0
    required = safe_distance_opposite_direction(closing, ego_speed, others, ego)
    if gap > 0:  # they have not met within the period: RSS's distance at its end decides
        if gap >= required:  # the margin is the longitudinal one
            assert margin == pytest.approx(min(gap - required, 200.0), abs=1e-6)
        else:  # unsafe (the pair's margin is then its lateral one, the larger)
            assert margin < 0


@pytest.mark.parametrize("compiled", [True, False])
def test_an_oncoming_car_in_its_own_lane_is_laterally_clear(compiled):
    monitor = HighwayRSSMonitor(NAMES, compiled=compiled)
    beside = oncoming_scene(60.0, 25.0, 20.0, -4.0)  # the next lane to the left
    assert monitor.candidate_margins(beside, np.array([IDLE]))[0, 0] > 0
    # crossing it into that lane is not: LANE_LEFT towards a car closing at 45 m/s
    assert monitor.candidate_margins(beside, np.array([0]))[0, 0] < 0


@pytest.mark.parametrize("policy", [always_faster, overtaker])
def test_adversaries_crash_raw_on_two_way_roads_and_never_shielded(policy):
    assert crashed_episodes("two-way-v0", policy, range(3), shielded=False, steps=15) == 3
    assert crashed_episodes("two-way-v0", policy, range(3), shielded=True, steps=15) == 0


def test_the_reported_rss_danger_treats_oncoming_traffic_as_the_monitor_does():
    from controllers.highway.scene import Scene
    from shield.highway.situation import SAFETY_BRAKE, rss_danger

    # in its own lane beside the ego's: not dangerous, however close along the road
    assert not rss_danger(Scene.from_state(oncoming_scene(30.0, 25.0, 20.0, -4.0)), SAFETY_BRAKE)[0]
    # in the ego's lane, 100 m ahead, closing at 45 m/s: within RSS's opposite-direction distance
    ego, _, others = highway_rss_parameters(1 / 15, SAFETY_BRAKE)
    assert safe_distance_opposite_direction(20.0, 25.0, others, ego) > 100.0
    assert rss_danger(Scene.from_state(oncoming_scene(100.0, 25.0, 20.0, 0.0)), SAFETY_BRAKE)[0]
    # once it is behind, it draws away: no longitudinal distance is owed
    assert not rss_danger(Scene.from_state(oncoming_scene(-30.0, 25.0, 20.0, 0.0)), SAFETY_BRAKE)[0]
