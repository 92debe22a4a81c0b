"""The scene barrier's simulator search and refinement: a recorded transition rebuilt in
highway-env repeats its recording (and a wrong one is refused), a perturbed copy leaves the
simulator it copies alone, the decrease search's points are simulator transitions whose margins
only go down, and a refinement round adds what the searches found and is deterministic."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from shield.highway.dataset import load_transitions, scene_of
from shield.highway.monitor import HighwayRSSMonitor
from shield.highway.scene_barrier import PAIR_FEATURES, pair_features
from shield.highway.scene_data import is_overlap, scene_sets
from shield.highway.scene_learner import (
    SceneTraining,
    barrier_network,
    load_layers,
    to_scene_barrier,
    train_scene_barrier,
)
from shield.highway.scene_reader import read_scene
from shield.highway.scene_refinement import (
    WEIGHT,
    RefinementSettings,
    refine_scene_barrier,
    with_counterexamples,
)
from shield.highway.scene_replay import Replay, perturbed_copy, rebuild, replays_of, step_copy
from shield.highway.scene_validation import (
    SearchResult,
    ValidationSettings,
    decrease_guide,
    decrease_margins,
    search_decrease,
)
from shield.highway.transitions import STATE_SIZE

SAMPLE = Path(__file__).parent / "data" / "highway_transitions_sample.npz"
ARRAYS = load_transitions(SAMPLE)
RSS = HighwayRSSMonitor({0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"})
TINY = ValidationSettings(starts=2, steps=2, proposals=3)
WIDTHS = [len(PAIR_FEATURES), 8, 1]  # a small pair network


@pytest.fixture(scope="module")
def sets_and_barrier():
    """The sample file's sets and a barrier trained on them for a few epochs."""
    torch.set_num_threads(1)
    sets = scene_sets(ARRAYS, RSS, np.random.default_rng(0))
    barrier, _ = train_scene_barrier(sets, SceneTraining(hidden=(8,), epochs=20), seed=3)
    return sets, barrier


def _rows_driven_by_meta_actions() -> np.ndarray:
    """Rows of the sample whose policy drives by meta-actions alone (not the IDM's pedal)."""
    names = ARRAYS["policies"][ARRAYS["policy"]]
    return np.flatnonzero((names != "idm") & (ARRAYS["step"] > 0))


def test_a_rebuilt_transition_repeats_its_recording_and_a_wrong_one_is_refused():
    row = int(_rows_driven_by_meta_actions()[0])
    (replay,) = replays_of(ARRAYS, np.array([row]))
    assert len(replay.actions) == ARRAYS["step"][row] + 1 and replay.action == ARRAYS["action"][row]
    env = rebuild(replay)
    scene, next_scene, crashed = step_copy(env, replay.action)
    np.testing.assert_allclose(scene, scene_of(ARRAYS["scene"][row]), atol=1e-9)
    np.testing.assert_allclose(next_scene, scene_of(ARRAYS["next_scene"][row]), atol=1e-9)
    assert crashed == bool(ARRAYS["collision"][row])
    np.testing.assert_array_equal(read_scene(env), scene)  # the copy stepped, not env
    with pytest.raises(RuntimeError, match="did not repeat"):
        rebuild(Replay(replay.policy, replay.density, replay.seed + 1, replay.actions, scene))


def test_a_perturbed_copy_moves_the_others_and_leaves_the_original_alone():
    (replay,) = replays_of(ARRAYS, _rows_driven_by_meta_actions()[:1])
    env = rebuild(replay)
    before = read_scene(env)
    moved = read_scene(perturbed_copy(env, np.random.default_rng(0)))
    np.testing.assert_array_equal(read_scene(env), before)
    assert moved.shape == before.shape and not np.allclose(moved, before)


def test_the_decrease_search_walks_simulator_transitions_down_their_margin(sets_and_barrier):
    sets, barrier = sets_and_barrier
    result = search_decrease(barrier, sets, 0.5, TINY, np.random.default_rng(1), 6.0)
    margin = decrease_guide(barrier, result.path[:, :STATE_SIZE], result.path[:, STATE_SIZE:],
                            0.5)  # fmt: skip
    starts = np.sort(decrease_guide(barrier, sets.before, sets.after, 0.5))[: TINY.starts]
    assert result.summary["worst_margin"] <= starts[0] + 1e-12
    assert (margin < starts[-1] + 1e-9).all()  # each point below the margin it started from
    assert not is_overlap(result.path[:, :STATE_SIZE]).any()
    found = decrease_margins(barrier, result.found[:, :STATE_SIZE], result.found[:, STATE_SIZE:],
                             0.5)  # fmt: skip
    assert (found < 0).all() and len(found) == result.summary["violations"]
    with pytest.raises(ValueError, match="one replay per transition"):
        search_decrease(barrier, replace(sets, replays=()), 0.5, TINY, np.random.default_rng(1),
                        6.0)  # fmt: skip


@given(st.integers(0, 2**16), st.floats(0.05, 3.0), st.floats(0.05, 1.0), st.floats(0.1, 5.0))
def test_the_decrease_guide_is_negative_exactly_where_the_margin_is(seed, cap, gamma, spread):
    network = barrier_network(WIDTHS, seed)
    states = ARRAYS["state"]
    features, present = pair_features(states)
    mean, scale = features[present].mean(axis=0), spread * features[present].std(axis=0) + 1.0
    barrier = to_scene_barrier(network, mean, scale, {}, cap)
    before, after = states, ARRAYS["next_state"]
    margins = decrease_margins(barrier, before, after, gamma)
    guide = decrease_guide(barrier, before, after, gamma)
    np.testing.assert_array_equal(guide < 0, margins < 0)
    inside = (barrier.uncapped(before) <= cap) & (barrier.uncapped(after) <= cap)
    np.testing.assert_allclose(guide[inside], margins[inside], atol=1e-12)


def test_training_goes_on_from_a_barrier_and_refuses_other_widths(sets_and_barrier):
    _, barrier = sets_and_barrier
    network = barrier_network(WIDTHS, seed=99)
    load_layers(network, barrier, WIDTHS)
    copy = to_scene_barrier(network, barrier.mean, barrier.scale, barrier.record)
    states = ARRAYS["state"]
    np.testing.assert_array_equal(copy(states), barrier(states))
    with pytest.raises(ValueError, match="layer widths"):
        load_layers(barrier_network([9, 4, 1], 0), barrier, [9, 4, 1])


def test_a_refinement_round_adds_the_searches_paths_and_is_deterministic(sets_and_barrier):
    sets, barrier = sets_and_barrier
    settings = RefinementSettings(rounds=1, epochs=3, search=TINY)
    training = SceneTraining(hidden=(8,), epochs=20)
    refined, history = refine_scene_barrier(barrier, sets, training, settings, 7, 6.0)
    again, _ = refine_scene_barrier(barrier, sets, training, settings, 7, 6.0)
    np.testing.assert_array_equal(refined(sets.safe), again(sets.safe))
    assert set(history[0]) == {"safe", "unsafe", "decrease"}
    assert refined.record["refinement"]["history"] == history
    added = {name: s["added"] for name, s in history[0].items()}
    counts = refined.record["data"]
    assert counts["safe"] == len(sets.safe) + added["safe"]
    assert counts["transitions"] == len(sets.before) + added["decrease"]
    assert all(n % WEIGHT == 0 for n in added.values())


def test_found_transitions_join_without_a_replay_and_are_no_search_start(sets_and_barrier):
    sets, barrier = sets_and_barrier
    # the worst transition there can be: from the highest-scored safe state to a collision
    worst = np.hstack([sets.safe[[np.argmax(barrier(sets.safe))]],
                       sets.unsafe[[np.argmin(barrier(sets.unsafe))]]])  # fmt: skip
    searches = {name: SearchResult({}, np.zeros((0, width)), path) for name, width, path in (
        ("safe", STATE_SIZE, np.zeros((0, STATE_SIZE))),
        ("unsafe", STATE_SIZE, np.zeros((0, STATE_SIZE))),
        ("decrease", 2 * STATE_SIZE, worst),
    )}  # fmt: skip
    grown = with_counterexamples(sets, searches)
    assert len(grown.before) == len(grown.replays) == len(sets.before) + WEIGHT
    assert grown.replays[-1] is None and grown.safe.shape == sets.safe.shape
    result = search_decrease(barrier, grown, 0.5, replace(TINY, steps=0),
                             np.random.default_rng(0), 6.0)  # fmt: skip
    worst_margin = decrease_margins(barrier, worst[:, :STATE_SIZE], worst[:, STATE_SIZE:], 0.5)
    assert result.summary["worst_margin"] > worst_margin[0]  # it started from recorded ones
