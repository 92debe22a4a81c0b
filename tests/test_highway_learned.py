"""The certified pair barrier in the highway shield (``highway-learned``): a candidate with a
non-negative pair margin leaves the ego able to stop whatever the vehicle ahead does (the exact
kernel as the oracle), the compiled kernel gives the numpy margins, and the preset builds with
the certificate as evidence and drives an aggressive policy without a collision."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from _highway_scenes import NAMES, scenes
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.highway.rule_based import aggressive_driver
from controllers.highway.scene import Scene
from shield.highway.monitor import BRAKE_CANDIDATE, HighwayRSSMonitor
from shield.highway.pair_barrier import HighwayPairBarrierMonitor
from shield.presets.registry import make_preset, preset_for
from shield.runtime.wrapper import ShieldWrapper
from verifiers.certify.problems.following import EGO_BRAKE, GAP_MIN, OTHER_BRAKE, least_gap

CANDIDATES = np.array([*range(5), BRAKE_CANDIDATE])
RSS = HighwayRSSMonitor(NAMES, EGO_BRAKE)


@pytest.fixture(scope="module")
def pair() -> HighwayPairBarrierMonitor:
    return HighwayPairBarrierMonitor(RSS)  # re-proves the certificate (once per process)


def follow_scene(gap: float, ego_speed: float, other_speed: float) -> np.ndarray:
    """The ego centred in the middle lane of three, one vehicle ahead in its lane (a bumper
    gap of ``gap`` m), highway-fast-v0's steps."""
    header = [0.2, 1.0, 4.0, 1, 1, ego_speed, 0, 20.0, 30.0, 3, 0]
    ego = [0.0, 0.0, ego_speed, 0.0, 0.0, 5.0, 2.0, 0.0]
    other = [gap + 5.0, 0.0, other_speed, 0.0, 0.0, 5.0, 2.0, 0.0]
    return np.array(header + ego + other)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 120.0), st.floats(3.0, 31.0), st.floats(0.0, 31.0), st.integers(0, 2**32 - 1))
def test_a_safe_pair_margin_leaves_the_ego_able_to_stop_whatever_the_other_does(
    pair, gap, ego_speed, other_speed, seed
):
    state = follow_scene(gap, ego_speed, other_speed)
    margins = pair.candidate_margins(state, CANDIDATES)[:, 0]
    path = RSS.rollout(Scene.from_state(state), CANDIDATES)
    rng = np.random.default_rng(seed)
    for k in np.flatnonzero(margins >= 0):
        for _ in range(20):  # the other's acceleration, held over 0.2 s steps, braking to a stop
            position, speed = gap + 5.0, other_speed
            for accel in rng.uniform(-OTHER_BRAKE, 3.0, size=5):
                moving = 0.2 if accel >= 0 else min(0.2, speed / -accel)
                position += speed * moving + 0.5 * accel * moving**2
                speed = max(0.0, speed + accel * 0.2)
            end_gap = position - path[-1, 0, k] - 5.0  # both 5 m long, heading along the lane
            ego_end = path[-1, 2, k] * np.cos(path[-1, 3, k])
            assert float(least_gap(end_gap, ego_end, speed, EGO_BRAKE, OTHER_BRAKE)) >= GAP_MIN


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_the_compiled_kernel_gives_the_numpy_pair_margins(pair, state):
    if not pair.compiled:
        pytest.skip("the compiled kernel was not built (no C compiler at install)")
    state = state.copy()
    state[0] = 0.2  # highway-fast-v0's simulation step (the network's inputs are the same)
    compiled = pair.candidate_margins(state, CANDIDATES)
    reference = pair._margins_python(state, CANDIDATES)
    np.testing.assert_allclose(compiled, reference, rtol=1e-9, atol=1e-9)


def test_a_close_slow_vehicle_ahead_makes_speeding_up_unsafe(pair):
    state = follow_scene(12.0, 30.0, 10.0)
    margins = pair.candidate_margins(state, CANDIDATES)[:, 0]
    assert margins[3] < 0  # FASTER
    far = pair.candidate_margins(follow_scene(150.0, 30.0, 10.0), CANDIDATES)[:, 0]
    assert (far >= 0).all()


def test_the_preset_builds_with_the_certificate_and_drives_an_aggressive_policy_safely():
    env = gym.make("highway-fast-v0")
    env.reset(seed=3)
    assert preset_for(env) == "highway-discrete"  # the learned one only on request
    shield, adapter = make_preset(env, "highway-learned")
    assert shield.evidence[0]["problem"] == "following_pair" and shield.evidence[0]["certified"]
    wrapped = ShieldWrapper(env, shield, adapter)
    observation, _ = wrapped.reset(seed=3)
    for _ in range(12):
        observation, _, terminated, truncated, info = wrapped.step(aggressive_driver(observation))
        assert not info["crashed"]
        if terminated or truncated:
            break
