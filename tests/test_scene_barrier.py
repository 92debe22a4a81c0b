"""The scene barrier over the 25-number state: its file is refused when tampered with, the numpy
evaluation is the torch network's, the hinge losses and the bound are what they say, a training
run works on the sample file, the monitor's margins are the barrier at the predicted state, the
preset with it is never less cautious, and the word is ``validated``, never ``certified``."""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
import torch
from _highway_scenes import NAMES, scenes
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.scene import Scene
from shield.cli.main import main
from shield.highway import presets
from shield.highway.dataset import load_transitions, scene_of
from shield.highway.monitor import (
    BRAKE_CANDIDATE,
    PEDAL_CANDIDATES,
    CandidateMonitor,
    HighwayRSSMonitor,
)
from shield.highway.scene_barrier import (
    MODEL,
    PAIR_FEATURES,
    load_scene_barrier,
    pair_features,
    save_scene_barrier,
)
from shield.highway.scene_data import (
    SAFE_MARGIN,
    contracted_scenes,
    edge_states,
    is_overlap,
    labelled_states_of,
    overlap_states,
    scene_sets,
)
from shield.highway.scene_learner import (
    SceneTraining,
    barrier_network,
    hinge_losses,
    to_scene_barrier,
    train_scene_barrier,
)
from shield.highway.scene_monitor import HighwaySceneBarrierMonitor
from shield.highway.scene_validation import ValidationSettings, validate_scene_barrier
from shield.highway.transitions import sbf_state
from shield.presets.registry import make_preset
from verifiers.certify.sampling import violation_bound

SAMPLE = Path(__file__).parent / "data" / "highway_transitions_sample.npz"
CANDIDATES = np.array([*range(5), BRAKE_CANDIDATE, *PEDAL_CANDIDATES])
RSS = HighwayRSSMonitor(NAMES, 6.0)
MONITOR = HighwaySceneBarrierMonitor(RSS)


def shipped_arrays() -> dict[str, np.ndarray]:
    """The shipped file's arrays."""
    with np.load(MODEL, allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def rewrite(path: Path, **changes: np.ndarray) -> Path:
    """A copy of the shipped file at ``path`` with some arrays replaced (None: removed)."""
    arrays = shipped_arrays()
    arrays.update(changes)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


def test_the_shipped_file_loads_small_and_validated_or_not_never_certified():
    barrier = load_scene_barrier()
    assert MODEL.stat().st_size < 2 * 1024 * 1024
    assert barrier.status in ("validated", "not validated")
    assert "certified" not in json.dumps(barrier.record).lower().replace("not certified", "")
    for condition in barrier.record["conditions"].values():
        n, k = condition["samples"], condition["violations"]
        assert condition["rate"] == pytest.approx(k / n)
        if k == 0:
            assert condition["bound"] == pytest.approx(math.log(1 / barrier.record["delta"]) / n)
        else:
            assert condition["bound"] is None


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda a: {"weight_0": a["weight_0"][:8]}, "layer 0"),
        (lambda a: {"weight_1": a["weight_1"].T[:, :3]}, "layer 1"),
        (lambda a: {"bias_1": np.full_like(a["bias_1"], np.nan)}, "NaN"),
        (lambda a: {"weight_0": np.where(a["weight_0"] > 0, np.inf, 0.0)}, "NaN or inf"),
        (lambda a: {"scale": np.zeros(9)}, "scale"),
        (lambda a: {"mean": np.zeros(25)}, "pair feature"),
        (lambda a: {"weight_2": None}, "arrays"),
        (lambda a: {"extra": np.zeros(3)}, "arrays"),
        (lambda a: {"record": np.array("not json")}, "JSON"),
        (lambda a: {"record": np.array(json.dumps({"status": "certified"}))}, "keys"),
        (lambda a: {"record": np.zeros(3)}, "record"),
        (lambda a: {"mean": a["mean"].astype(np.float32)}, "float64"),
        (lambda a: {"cap": np.array(0.0)}, "cap"),
        (lambda a: {"cap": np.array(np.nan)}, "cap"),
        (lambda a: {"cap": np.ones(2)}, "cap"),
        (lambda a: {"cap": None}, "arrays"),
    ],
)
def test_a_tampered_file_is_refused_saying_what_is_wrong(tmp_path, change, words):
    with pytest.raises(ValueError, match=words):
        load_scene_barrier(rewrite(tmp_path / "bad.npz", **change(shipped_arrays())))


def test_a_pickle_and_a_non_archive_are_refused(tmp_path):
    pickled = rewrite(tmp_path / "pickle.npz", mean=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match="plain arrays"):
        load_scene_barrier(pickled)
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="plain arrays"):
        load_scene_barrier(tmp_path / "junk.npz")
    with zipfile.ZipFile(tmp_path / "empty.npz", "w"):
        pass
    with pytest.raises(ValueError, match="arrays"):
        load_scene_barrier(tmp_path / "empty.npz")
    with pytest.raises(FileNotFoundError):
        load_scene_barrier(tmp_path / "none.npz")


def test_a_status_other_than_validated_is_refused(tmp_path):
    record = {**load_scene_barrier().record, "status": "certified"}
    with pytest.raises(ValueError, match="status"):
        load_scene_barrier(rewrite(tmp_path / "c.npz", record=np.array(json.dumps(record))))


def random_states(rng: np.random.Generator, count: int) -> np.ndarray:
    """``(count, 25)`` states: the ego's velocity, and four rows each present or not, relative
    positions within 30 m along and 8 m across, relative velocities within 10 and 2 m/s."""
    rows = np.zeros((count, 5, 5))
    rows[:, 0, 0] = 1.0
    rows[:, 0, 3], rows[:, 0, 4] = rng.uniform(0, 35, count), rng.uniform(-2, 2, count)
    rows[:, 1:, 0] = rng.integers(0, 2, (count, 4))
    rows[:, 1:, 1:] = rng.uniform(-1, 1, (count, 4, 4)) * [30.0, 8.0, 10.0, 2.0]
    rows[:, 1:, 1:] *= rows[:, 1:, :1]  # absent rows are zeros
    return rows.reshape(count, 25)


def small_barrier(seed: int, cap: float = np.inf):
    """A random barrier with a (9-8-1) pair network and a spread normalisation."""
    network = barrier_network([len(PAIR_FEATURES), 8, 1], seed)
    mean, scale = np.linspace(-1, 1, 9), np.linspace(0.5, 20, 9)
    return network, to_scene_barrier(network, mean, scale, {}, cap)


@given(st.integers(0, 2**16), st.sampled_from([np.inf, 0.05, 1.0]))
def test_the_numpy_evaluation_is_the_torch_pair_network_least_over_vehicles_capped(seed, cap):
    torch.set_num_threads(1)
    network, barrier = small_barrier(seed, cap)
    states = random_states(np.random.default_rng(seed), 16)
    rows = states.reshape(-1, 5, 5)
    for state, row in zip(states, rows, strict=True):
        features = (pair_features(state)[0][0] - barrier.mean) / barrier.scale
        values = network(torch.from_numpy(features))[:, 0].detach().numpy()
        values = [values[k] for k in range(4) if row[k + 1, 0] >= 0.5]
        expected = min([cap, *values])
        assert barrier(state[None])[0] == pytest.approx(expected, abs=1e-12)


@given(st.integers(0, 2**16))
def test_the_barrier_ignores_the_rows_order_and_absent_rows_and_a_vehicle_more_only_lowers_it(
    seed,
):
    _, barrier = small_barrier(seed, 1.0)
    rng = np.random.default_rng(seed)
    states = random_states(rng, 32)
    rows = states.reshape(-1, 5, 5)
    shuffled = rows.copy()
    shuffled[:, 1:] = rows[:, 1 + rng.permutation(4)]
    np.testing.assert_allclose(barrier(shuffled.reshape(-1, 25)), barrier(states), atol=1e-12)
    absent = rows[:, 1:, 0] < 0.5
    noisy = rows.copy()
    noisy[:, 1:, 1:][absent] = rng.normal(size=(int(absent.sum()), 4)) * 50  # ignored
    np.testing.assert_array_equal(barrier(noisy.reshape(-1, 25)), barrier(states))
    fewer = rows.copy()
    fewer[:, 1] = 0.0  # the first row's vehicle gone
    assert (barrier(fewer.reshape(-1, 25)) >= barrier(states)).all()
    assert barrier(np.eye(1, 25)).item() == 1.0 and barrier.uncapped(np.eye(1, 25)).item() == np.inf


@given(st.integers(0, 2**16))
def test_the_separation_feature_is_negative_exactly_on_the_overlap_states(seed):
    states = random_states(np.random.default_rng(seed), 64)
    features, present = pair_features(states)
    np.testing.assert_array_equal(((features[..., 8] < 0) & present).any(axis=1),
                                  is_overlap(states))  # fmt: skip


def test_the_shipped_barrier_is_capped_at_the_training_margin():
    barrier = load_scene_barrier()
    assert barrier.cap == barrier.record["epsilon"]
    assert barrier(load_transitions(SAMPLE)["state"]).max() <= barrier.cap


@given(
    st.lists(st.floats(-5, 5), max_size=6), st.lists(st.floats(-5, 5), max_size=6),
    st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), max_size=6),
    st.floats(0.1, 2.0), st.floats(0.05, 1.0),
)  # fmt: skip
def test_the_hinge_losses_vanish_exactly_where_the_conditions_hold(
    safe, unsafe, pairs, epsilon, gamma
):
    t = torch.tensor
    before, after = (
        t([p[0] for p in pairs], dtype=torch.float64),
        t([p[1] for p in pairs], dtype=torch.float64),
    )
    losses = hinge_losses(t(safe, dtype=torch.float64), t(unsafe, dtype=torch.float64), before,
                          after, epsilon, gamma)  # fmt: skip
    assert all(float(v) >= 0 for v in losses.values())
    assert (float(losses["safe"]) == 0) == all(b >= epsilon for b in safe)
    assert (float(losses["unsafe"]) == 0) == all(b <= -epsilon for b in unsafe)
    holds = all(a >= (1 - gamma) * b for b, a in pairs)
    assert (float(losses["decrease"]) == 0) == holds


@given(st.integers(1, 10**7), st.floats(1e-9, 0.999), st.integers(1, 1000))
def test_the_bound_is_ln_one_over_delta_over_n_and_shrinks_with_more_samples(n, delta, more):
    assert violation_bound(n, delta) == pytest.approx(math.log(1 / delta) / n)
    assert violation_bound(n + more, delta) < violation_bound(n, delta)
    assert violation_bound(n, min(0.9999, delta * 1.01)) <= violation_bound(n, delta)
    with pytest.raises(ValueError):
        violation_bound(0, delta)


def test_overlap_states_are_collisions_by_geometry():
    arrays = load_transitions(SAMPLE)
    states = overlap_states(arrays["state"], np.random.default_rng(0))
    assert is_overlap(states).all() and not is_overlap(arrays["state"][~arrays["collision"]]).any()


@given(st.integers(0, 2**16))
def test_a_contracted_copy_moves_one_near_vehicle_towards_the_ego_and_edge_states_are_safe(seed):
    arrays = load_transitions(SAMPLE)
    rng = np.random.default_rng(seed)
    scene = scene_of(arrays["scene"][rng.integers(len(arrays["scene"]))])
    copies = contracted_scenes(scene, rng, 8)
    ego, others = scene[11:13], scene[19:].reshape(-1, 8)
    nearest = np.argsort(np.hypot(*(others[:, :2] - ego).T), kind="stable")[:4]
    for copy in copies:
        moved = copy[19:].reshape(-1, 8)
        changed = np.flatnonzero((moved != others).any(axis=1))
        assert len(changed) <= 1 and set(changed) <= set(nearest)
        assert (np.abs(moved[:, :2] - ego) <= np.abs(others[:, :2] - ego) + 1e-12).all()
        np.testing.assert_array_equal(moved[:, 2:], others[:, 2:])
    safe_scenes = [scene_of(s) for s in arrays["scene"][arrays["rss_margin"] >= SAFE_MARGIN][:3]]
    edge = edge_states(safe_scenes, np.random.default_rng(seed), 2, 4, 6.0)
    replay = np.random.default_rng(seed)  # the same draws: the proposals edge_states judged
    proposals = [c for s in safe_scenes for c in contracted_scenes(s, replay, 8)]
    states, margins = labelled_states_of(proposals, 6.0)
    assert (np.isneginf(margins) == is_overlap(states)).all()
    groups = margins.reshape(-1, 4)  # every edge state: the safe proposal of least margin
    expected = [states[4 * g + np.argmin(np.where(m >= SAFE_MARGIN, m, np.inf))]
                for g, m in enumerate(groups) if (m >= SAFE_MARGIN).any()]  # fmt: skip
    np.testing.assert_array_equal(edge, np.array(expected).reshape(-1, 25))


def test_a_short_training_run_on_the_sample_file_gives_a_judged_barrier(tmp_path):
    torch.set_num_threads(1)
    arrays = load_transitions(SAMPLE)
    sets = scene_sets(arrays, RSS, np.random.default_rng(0), perturbed=2)
    assert len(sets.safe) > np.sum(~arrays["rss_dangerous"] & ~arrays["collision"])
    barrier, losses = train_scene_barrier(sets, SceneTraining(hidden=(16,), epochs=30), seed=1)
    again, _ = train_scene_barrier(sets, SceneTraining(hidden=(16,), epochs=30), seed=1)
    np.testing.assert_array_equal(barrier(sets.safe), again(sets.safe))  # deterministic
    record = validate_scene_barrier(barrier, sets, 0.2, ValidationSettings(starts=2, steps=2),
                                    seed=2, safety_brake=6.0)  # fmt: skip
    assert record["status"] in ("validated", "not validated") and set(losses) == {
        "safe", "unsafe", "decrease"}  # fmt: skip
    barrier.record.update(record)
    assert (
        load_scene_barrier(save_scene_barrier(tmp_path / "b.npz", barrier)).status
        == (record["status"])
    )


@given(scenes())
def test_the_monitor_margin_is_the_barrier_at_the_predicted_state(state):
    margins = MONITOR.candidate_margins(state, CANDIDATES)
    assert margins.shape == (len(CANDIDATES), 1) and np.isfinite(margins).all()
    if MONITOR._kernel is not None:  # the compiled kernel gives the numpy margins
        np.testing.assert_allclose(margins, MONITOR._margins_python(state, CANDIDATES),
                                   rtol=1e-9, atol=1e-9)  # fmt: skip
    predicted = MONITOR.predicted_states(state, CANDIDATES)
    np.testing.assert_allclose(margins[:, 0], MONITOR.barrier(predicted), rtol=1e-9, atol=1e-9)
    scene = Scene.from_state(state)
    end = RSS.rollout(scene, CANDIDATES)[-1]
    for k in (0, len(CANDIDATES) - 1):  # the predicted state is sbf_state of the moved scene
        moved = scene.others.copy()
        moved[:, :2] += moved[:, 2:4] * scene.policy_dt
        ego = np.array([end[0, k], end[1, k], end[2, k] * np.cos(end[3, k]),
                        end[2, k] * np.sin(end[3, k]), 0, 5, 2, 0])  # fmt: skip
        flat = np.concatenate([state[:11], ego, moved.ravel()])
        np.testing.assert_allclose(predicted[k], sbf_state(Scene.from_state(flat)), atol=1e-9)


def test_a_vehicle_on_the_ego_at_the_step_end_gives_a_negative_margin():
    header = [0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0]
    ego = [0.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0]
    other = [1.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0]
    state = np.array(header + ego + other)
    colliding = is_overlap(MONITOR.predicted_states(state, CANDIDATES))
    assert colliding.sum() >= 3  # idling, speeding up, braking: still on the other vehicle
    assert (MONITOR.candidate_margins(state, CANDIDATES)[colliding] < 0).all()


class StubPair(CandidateMonitor):
    """The pair monitor's place in the preset, without re-proving its certificate (about 25 s;
    tests/test_highway_learned.py builds the real one): every candidate 1 m clear."""

    names = ("pair_barrier",)

    def __init__(self, rss_monitor: HighwayRSSMonitor) -> None:
        self.rss_monitor, self.evidence = rss_monitor, {"problem": "following_pair"}

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        return np.ones((np.size(candidates), 1))


@pytest.fixture(scope="module")
def shields():
    """``highway-learned`` and ``highway-learned-scene`` (the pair monitor stubbed)."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(presets, "HighwayPairBarrierMonitor", StubPair)
        return make_preset(env, "highway-learned")[0], make_preset(env, "highway-learned-scene")[0]


@given(scenes())
def test_the_scene_monitor_never_makes_an_unsafe_candidate_safe(shields, state):
    without, with_scene = (s.candidate_margins(state) for s in shields)
    safe_without, safe_with = (without >= 0).all(axis=1), (with_scene >= 0).all(axis=1)
    assert not (safe_with & ~safe_without).any()
    np.testing.assert_array_equal(with_scene[:, : without.shape[1]], without)


def test_the_preset_adds_the_scene_monitor_with_its_record_as_evidence(shields):
    without, scene = shields
    assert [m.names for m in scene.monitors] == [
        *(m.names for m in without.monitors), ("scene_barrier",)]  # fmt: skip
    state = np.array([0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0,
                      0.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0])  # fmt: skip
    braking = scene.safety_controller.maneuver_margins(state)
    assert braking.shape == (5,) and braking[-1] == scene.monitors[-1].braking_margins(state)[0]
    evidence = scene.evidence[-1]
    assert evidence["certified"] is False and evidence["method"] == "sampling + adversarial search"
    assert evidence["status"] == load_scene_barrier().status


def test_the_cli_prints_the_record_in_the_words_validated_and_never_certified(capsys):
    code = main(["scene-barrier"])
    out = capsys.readouterr().out
    status = load_scene_barrier().status
    assert code == (0 if status == "validated" else 1)
    assert f"status: {status}" in out and "ln(1/delta)/N" in out
    assert "certified" not in out.lower()


def test_the_cli_refuses_a_missing_or_tampered_file(tmp_path, capsys):
    assert main(["scene-barrier", "--model", str(tmp_path / "none.npz")]) == 2
    bad = rewrite(tmp_path / "bad.npz", bias_0=np.full_like(shipped_arrays()["bias_0"], np.nan))
    assert main(["scene-barrier", "--model", str(bad)]) == 2
    assert "NaN" in capsys.readouterr().err


def test_the_cli_command_has_help_in_the_same_words(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["scene-barrier", "--help"])
    out = capsys.readouterr().out
    assert exit_info.value.code == 0 and "usage: shield scene-barrier" in out
    assert "validated" in out and "certified" not in out.lower()
