"""The highway safety controller that brakes no harder than the scene requires (RSSFollower),
and the shielded ego's acceleration cap: properties on generated scenes against the numpy
monitor as the oracle, and the dense-traffic episode that used to crash (issue 14)."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers the environments)
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.rule_based import RSSFollower
from controllers.highway.scene import Scene
from shield.highway.actuator import ACCELERATION_CAP
from shield.highway.monitor import PEDALS, HighwayRSSMonitor
from shield.highway.scene_reader import read_scene
from shield.presets.registry import make_preset
from shield.runtime.wrapper import ShieldWrapper
from tests._highway_scenes import NAMES, scenes


def follower(monitor: HighwayRSSMonitor) -> RSSFollower:
    return RSSFollower(NAMES, 6.0, monitor.braking_margins, PEDALS, monitor.pedal_margins)


@given(scenes())
def test_the_follower_takes_the_largest_pedal_the_oracle_finds_safe_else_brakes(state):
    oracle = HighwayRSSMonitor(NAMES, compiled=False)
    margins = oracle.pedal_margins(state)  # (len(PEDALS), 3), numpy
    safe = [p for p, m in zip(PEDALS, margins, strict=True) if (m >= 0).all()]
    controller = follower(HighwayRSSMonitor(NAMES))  # the compiled kernel where it serves
    chosen = controller.acceleration(state)
    if safe:
        assert chosen == max(safe)
        np.testing.assert_allclose(
            controller.maneuver_margins(state), margins[PEDALS.index(chosen)], atol=1e-9
        )
    else:  # the RSS proper response, braking, unless a pedal keeps more margins
        braking = oracle.braking_margins(state)
        kept = (margins >= 0).sum(axis=1)
        if kept.max() <= (braking >= 0).sum():
            assert chosen == -6.0
            np.testing.assert_allclose(controller.maneuver_margins(state), braking, atol=1e-9)
        else:
            assert (margins[PEDALS.index(chosen)] >= 0).sum() == kept.max()


@given(scenes(), st.floats(0.0, 40.0))
def test_no_rollout_accelerates_past_the_cap(state, target):
    monitor = HighwayRSSMonitor(NAMES, compiled=False)
    scene = Scene.from_state(state)
    candidates = np.array([*NAMES, -1, *range(-2, -2 - len(PEDALS), -1)])
    path = monitor.rollout(scene, candidates)  # (K+1, 4, N)
    gained = np.diff(path[:, 2], axis=0)  # per simulation step
    assert (gained <= ACCELERATION_CAP * scene.sim_dt + 1e-9).all()


def test_a_car_already_following_at_a_safe_gap_is_not_braked():
    # the lead 60 m ahead at the ego's 20 m/s: holding speed is safe, so the SC does not brake
    state = np.array(
        [
            *[1 / 15, 1.0, 4.0, 0, 1, 20.0, 0, 20.0, 30.0, 3, 0],
            *[0.0, 0.0, 20.0, 0.0, 0.0, 5.0, 2.0, 0.0],
            *[60.0, 0.0, 20.0, 0.0, 0.0, 5.0, 2.0, 0.0],
        ]
    )
    assert follower(HighwayRSSMonitor(NAMES)).acceleration(state) >= 0.0


def test_dense_traffic_seed_782_follows_the_lead_and_does_not_crash():
    # issue 14's case: density 2.5, ego spacing 0.5, leftmost lane, a policy that always asks
    # FASTER. The shield used to brake from 25 to 1 m/s behind a lead that pulled away, hand
    # back, let FASTER take the ego to 21.8 m/s in one second, and hit a car that cut in.
    config = {"vehicles_density": 2.5, "ego_spacing": 0.5, "initial_lane_id": 0}
    env = gym.make("highway-fast-v0", config=config)
    shield, adapter = make_preset(env)
    wrapped = ShieldWrapper(env, shield, adapter)
    wrapped.reset(seed=782)
    faster = env.unwrapped.action_type.actions_indexes["FASTER"]
    speeds, leads = [], []
    for _ in range(20):
        scene = Scene.from_state(read_scene(env))
        in_lane = [o for o in scene.others if abs(o[1] - scene.ego[1]) < 2.0 and o[0] > 0]
        lead = min(in_lane, key=lambda o: o[0]) if in_lane else None
        speeds.append(float(scene.ego[2]))
        leads.append(np.inf if lead is None else float(lead[2]))
        *_, terminated, truncated, info = wrapped.step(faster)
        assert not info["crashed"]
        if terminated or truncated:
            break
    speeds = np.array(speeds)
    assert (np.diff(speeds) <= ACCELERATION_CAP + 1e-6).all()  # re-acceleration is bounded
    # once the scene's start (spawned closer than RSS allows) and the real cut-in at the first
    # step are behind, the ego keeps within 4 m/s of its lane's lead: it does not crawl
    assert (speeds[3:] >= np.minimum(np.array(leads[3:]), 20.0) - 4.0).all()
