"""The compiled highway RSS kernel computes what the numpy monitor computes, on generated scenes
(every layout the adapter can write: any lane, speed, heading, vehicles ahead, behind, beside
and crossing) and on scenes read from the simulator."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from _highway_scenes import NAMES, scenes
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.scene import HEADER, ROW
from shield.highway import kernel_call
from shield.highway.monitor import BRAKE_CANDIDATE, PEDAL_CANDIDATES, HighwayRSSMonitor

pytestmark = pytest.mark.skipif(
    kernel_call.compiled_margins is None,
    reason="the compiled kernel was not built (no C compiler at install)",
)


@given(scenes(), st.sampled_from([4.0, 6.0, 8.0]))
def test_the_kernel_gives_the_numpy_margins_on_generated_scenes(state, safety_brake):
    compiled = HighwayRSSMonitor(NAMES, safety_brake)
    reference = HighwayRSSMonitor(NAMES, safety_brake, compiled=False)
    candidates = np.array([*range(5), BRAKE_CANDIDATE, *PEDAL_CANDIDATES])
    np.testing.assert_allclose(
        compiled.candidate_margins(state, candidates),
        reference.candidate_margins(state, candidates),
        rtol=1e-9,
        atol=1e-9,
    )


@pytest.mark.parametrize("env_id", ["highway-fast-v0", "merge-v0", "roundabout-v0"])
def test_the_kernel_gives_the_numpy_margins_along_an_episode(env_id):
    from shield.highway.scene_reader import read_scene

    env = gym.make(env_id)
    env.reset(seed=5)
    names = env.unwrapped.action_type.actions
    compiled, reference = HighwayRSSMonitor(names), HighwayRSSMonitor(names, compiled=False)
    rng = np.random.default_rng(5)
    candidates = np.arange(len(names))
    for _ in range(12):
        state = read_scene(env)
        np.testing.assert_allclose(
            compiled.candidate_margins(state, candidates),
            reference.candidate_margins(state, candidates),
            rtol=1e-9,
            atol=1e-9,
        )
        *_, terminated, truncated, _ = env.step(int(rng.integers(len(names))))
        if terminated or truncated:
            break


def test_the_kernel_refuses_a_scene_of_the_wrong_length():
    monitor = HighwayRSSMonitor(NAMES)
    state = np.zeros(HEADER + ROW + 3)
    state[:2] = 0.2, 1.0  # a valid step, so that the kernel sees it
    with pytest.raises(ValueError, match="highway scene"):
        monitor.candidate_margins(state, np.arange(5))


@pytest.mark.parametrize("where", [HEADER + 1, HEADER + 2, 2, HEADER + ROW])
def test_both_paths_refuse_a_scene_with_nan(where):
    header = [0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0]
    ego = [0.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0]
    other = [30.0, 0.0, 20.0, 0.0, 0.0, 5.0, 2.0, 0.0]
    state = np.array([*header, *ego, *other])
    state[where] = np.nan  # the ego's d, its speed, the lane width, the other's s
    for monitor in (HighwayRSSMonitor(NAMES), HighwayRSSMonitor(NAMES, compiled=False)):
        with pytest.raises(ValueError, match="NaN"):
            monitor.candidate_margins(state, np.arange(5))
