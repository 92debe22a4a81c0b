"""Highway transitions: SBF-DRL's 25-number state (generated scenes and the simulator's own
world frame), the RSS situation as it stands (hand-computed margins and generated scenes),
collection that is deterministic for a seed, the loader's refusals, and the shipped sample
(its labels consistent, and remade byte for byte by the command its module documents,
through the example script)."""

from __future__ import annotations

import importlib.util
import json
import re
import shlex
from pathlib import Path

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.scene import HEADER, RANGE, ROW, Scene
from shield.highway import dataset
from shield.highway.collection import POLICIES, collect
from shield.highway.dataset import load_transitions, save_transitions, scene_of
from shield.highway.scene_reader import read_scene
from shield.highway.situation import rss_danger, situation_margins
from shield.highway.transitions import STATE_SIZE, sbf_state

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "tests" / "data" / "highway_transitions_sample.npz"
SIM_DT = 0.2  # s, highway-fast-v0's simulation step
finite = dict(allow_nan=False, allow_infinity=False)


def flat_scene(ego: list[float], others: list[list[float]], sim_dt: float = SIM_DT) -> np.ndarray:
    """A flat scene of highway-fast-v0's header; rows ``s, d, v_s, v_d`` (heading 0, 5 x 2 m
    boxes) unless a row gives all eight values."""
    header = [sim_dt, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0]
    rows = [row if len(row) == 8 else [*row, 0.0, 5.0, 2.0, 0.0] for row in [ego, *others]]
    return np.array(header + [value for row in rows for value in row])


@st.composite
def scenes(draw, most: int = 8) -> np.ndarray:
    """A flat scene with the ego at ``s = 0`` (off its lane centre by up to 2 m) and 0 to ``most``
    others within the scene's range."""
    coordinate = st.floats(-50.0, 50.0, **finite)
    ego = [0.0, draw(st.floats(-2.0, 2.0)), draw(st.floats(0.0, 40.0)), draw(st.floats(-3, 3))]
    others = [
        [draw(coordinate), draw(st.floats(-10.0, 10.0)), draw(st.floats(0.0, 40.0)),
         draw(st.floats(-3.0, 3.0))]
        for _ in range(draw(st.integers(0, most)))
    ]  # fmt: skip
    return flat_scene(ego, others)


@given(scenes())
def test_the_state_is_the_ego_then_its_four_nearest_relative_to_it_then_zeros(state):
    scene = Scene.from_state(state)
    rows = sbf_state(scene).reshape(5, 5)
    assert rows.shape == (5, 5) and STATE_SIZE == 25
    np.testing.assert_array_equal(rows[0], [1.0, 0.0, 0.0, scene.ego[2], scene.ego[3]])
    relative = scene.others[:, :4] - scene.ego[:4]
    present = min(len(relative), 4)
    np.testing.assert_array_equal(rows[1:, 0], [1.0] * present + [0.0] * (4 - present))
    np.testing.assert_array_equal(rows[1 + present :], 0.0)
    distance = np.hypot(relative[:, 0], relative[:, 1])
    chosen = []
    for row in rows[1 : 1 + present, 1:]:  # each row is one of the others, relative to the ego
        matches = np.flatnonzero((relative == row).all(axis=1))
        chosen.append(next(k for k in matches if k not in chosen))
    assert (np.diff(distance[chosen]) >= 0).all()  # nearest first
    left_out = np.setdiff1d(np.arange(len(relative)), chosen)
    assert not len(left_out) or distance[chosen].max() <= distance[left_out].min()


def test_the_state_of_a_real_scene_is_highway_envs_world_frame_relative_to_the_ego():
    """highway-fast-v0's road is straight along the world's x axis, lane ids growing with y, so
    the ego lane's frame is the world's, shifted: the state read from the simulator's vehicles
    directly must be the one read through the scene."""
    env = gym.make("highway-fast-v0", config={"vehicles_density": 1.5})
    env.reset(seed=1)
    for _ in range(4):
        base = env.unwrapped
        ego = base.vehicle
        others = [
            v for v in base.road.vehicles if v is not ego and abs(v.position[0] - ego.position[0])
            <= RANGE
        ]  # fmt: skip
        others.sort(key=lambda v: float(np.linalg.norm(v.position - ego.position)))
        expected = np.zeros((5, 5))
        expected[0] = (1.0, 0.0, 0.0, *ego.velocity)
        for row, other in zip(expected[1:], others[:4], strict=False):
            row[:] = (1.0, *(other.position - ego.position), *(other.velocity - ego.velocity))
        state = sbf_state(Scene.from_state(read_scene(env)))
        np.testing.assert_allclose(state.reshape(5, 5), expected, atol=1e-9)
        assert (expected[1:, 0] == 1).all()  # four neighbours present: the check has teeth
        env.step(1)  # IDLE
    env.close()


# RSS by hand, highway-fast-v0 (sim step 0.2 s), the shield's 6 m/s^2 safety brake. The ego
# responds for 0.2 s at up to 3.5 m/s^2, then brakes at 6; a vehicle ahead brakes at 6 at once;
# one behind responds for 0.5 s at up to 3 m/s^2, then brakes at 4, the ego ahead at 8.
AHEAD_SAFE = 30 * 0.2 + 0.5 * 3.5 * 0.2**2 + (30 + 3.5 * 0.2) ** 2 / 12 - 20**2 / 12
BEHIND_SAFE = 25 * 0.5 + 0.5 * 3 * 0.5**2 + (25 + 3 * 0.5) ** 2 / 8 - 25**2 / 16
# laterally both drift towards each other at 0.2 m/s^2 for their response times, brake at
# 0.8 m/s^2; fluctuation margin 0.1 m
LATERAL_SAFE = (
    0.5 * 0.2 * 0.2**2 + (0.2 * 0.2) ** 2 / 1.6 + 0.5 * 0.2 * 0.5**2 + (0.2 * 0.5) ** 2 / 1.6 + 0.1
)

# a vehicle on the left drifting right (towards the ego) at 1 m/s: 0.5 s at up to 0.2 m/s^2
# more, then braking at 0.8 m/s^2; the ego's share and the margin as above
DRIFTING_SAFE = (
    1 * 0.5 + 0.5 * 0.2 * 0.5**2 + (1 + 0.2 * 0.5) ** 2 / 1.6
    + 0.5 * 0.2 * 0.2**2 + (0.2 * 0.2) ** 2 / 1.6 + 0.1
)  # fmt: skip


@pytest.mark.parametrize(
    ("ego", "other", "lon", "lat"),
    [
        ([0, 0, 30, 0], [60, 0, 20, 0], 55 - AHEAD_SAFE, -2 - LATERAL_SAFE),  # ahead, same lane
        ([0, 0, 30, 0], [60, 4, 20, 0], 55 - AHEAD_SAFE, 2 - LATERAL_SAFE),  # ahead, one right
        ([0, 0, 25, 0], [-40, 0, 25, 0], 35 - BEHIND_SAFE, -2 - LATERAL_SAFE),  # behind
        ([0, 1, 30, 0], [60, -3, 20, 0], 55 - AHEAD_SAFE, 2 - LATERAL_SAFE),  # ego off centre
        ([0, 0, 30, 0], [60, -4, 20, 1], 55 - AHEAD_SAFE, 2 - DRIFTING_SAFE),  # drifting in
    ],
)
def test_the_situation_margins_are_rss_computed_by_hand(ego, other, lon, lat):
    scene = Scene.from_state(flat_scene(ego, [other]))
    margins = situation_margins(scene, 6.0)
    np.testing.assert_allclose(np.concatenate(margins), [lon, lat], atol=1e-9)
    is_dangerous, margin = rss_danger(scene, 6.0)
    assert margin == pytest.approx(max(lon, lat)) and is_dangerous == (max(lon, lat) <= 0)


def test_a_lone_ego_is_safe_and_crossing_traffic_is_in_lateral_conflict():
    assert rss_danger(Scene.from_state(flat_scene([0, 0, 30, 0], [])), 6.0) == (False, RANGE)
    crossing = [10.0, 8.0, 5.0, 0.0, 0.6, 5.0, 2.0, 0.0]  # heading 0.6 rad off the lane
    scene = Scene.from_state(flat_scene([0, 0, 30, 0], [crossing]))
    assert situation_margins(scene, 6.0)[1][0] == -RANGE and rss_danger(scene, 6.0)[0]


@given(scenes(), st.floats(0.0, 30.0), st.sampled_from([4.0, 6.0, 8.0]))
def test_a_vehicle_ahead_further_away_gains_exactly_the_distance_longitudinally(
    state, further, safety_brake
):
    scene = Scene.from_state(state)
    ahead = scene.others[:, 0] > 0
    lon, lat = situation_margins(scene, safety_brake)
    moved = state.copy()
    moved[HEADER + ROW :: ROW][ahead] += further  # the others' s
    lon_moved, lat_moved = situation_margins(Scene.from_state(moved), safety_brake)
    np.testing.assert_allclose(lon_moved[ahead] - lon[ahead], further, atol=1e-9)
    np.testing.assert_array_equal(lat_moved, lat)
    is_dangerous, margin = rss_danger(scene, safety_brake)
    assert is_dangerous == (margin <= 0) == bool(((lon <= 0) & (lat <= 0)).any())


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory) -> dict[str, dict]:
    """Every policy, one episode of 5 steps: twice with seed 7, once with seed 8."""
    runs = {}
    for name, seed in (("first", 7), ("again", 7), ("other", 8)):
        runs[name] = collect(POLICIES, (1.0,), episodes=1, max_steps=5, seed=seed)
    return runs


def test_the_same_seed_gives_byte_identical_arrays_and_files(small_runs, tmp_path):
    first, again = small_runs["first"], small_runs["again"]
    assert first.keys() == again.keys() == set(dataset.KEYS)
    for key in first:
        assert first[key].dtype == again[key].dtype and first[key].shape == again[key].shape
        assert first[key].tobytes() == again[key].tobytes(), key
    paths = [save_transitions(tmp_path / f"{n}.npz", small_runs[n]) for n in ("first", "again")]
    assert paths[0].read_bytes() == paths[1].read_bytes()
    np.testing.assert_array_equal(np.unique(first["policy"]), np.arange(4))


def test_another_seed_gives_other_transitions(small_runs):
    first, other = small_runs["first"], small_runs["other"]
    assert (first["seed"] == 7).all() and (other["seed"] == 8).all()
    assert first["state"].shape != other["state"].shape or not np.array_equal(
        first["state"], other["state"]
    )


def test_the_written_file_loads_as_it_was_written(small_runs, tmp_path):
    path = save_transitions(tmp_path / "deep" / "runs.npz", small_runs["first"])
    loaded = load_transitions(path)
    assert all(loaded[k].tobytes() == small_runs["first"][k].tobytes() for k in dataset.KEYS)
    assert [p.name for p in path.parent.iterdir()] == ["runs.npz"]  # no temporary file left


def _broken(arrays: dict, how: str) -> dict:
    arrays = dict(arrays)
    if how == "missing":
        del arrays["collision"]
    elif how == "unexpected":
        arrays["extra"] = np.zeros(3)
    elif how == "shape":
        arrays["state"] = arrays["state"][:, :24]
    elif how == "rows":
        arrays["action"] = arrays["action"][:-1]
    elif how == "dtype":
        arrays["action"] = arrays["action"].astype(np.int32)
    elif how == "width":
        arrays["scene"] = arrays["scene"][:, :-1]
    elif how == "widths":
        arrays["scene"] = np.pad(arrays["scene"], ((0, 0), (0, 8)), constant_values=np.nan)
    elif how == "nan":
        arrays["next_scene"] = arrays["next_scene"].copy()
        arrays["next_scene"][0, 12] = np.nan  # inside the ego's row
    elif how == "policy":
        arrays["policy"] = arrays["policy"] + 5
    elif how == "policies":
        arrays["policies"] = np.arange(2)
    return arrays


@pytest.mark.parametrize(
    ("how", "named"),
    [
        ("missing", "missing keys \\['collision'\\]"),
        ("unexpected", "unexpected keys \\['extra'\\]"),
        ("shape", "'state' has shape \\(25, 24\\), expected \\(25, 25\\)"),
        ("rows", "'action' has shape \\(24,\\), expected \\(25,\\)"),
        ("dtype", "'action' has dtype int32, expected int64"),
        ("width", "'scene' has width 130"),
        ("widths", "'scene' and 'next_scene' are padded to different widths"),
        ("nan", "'next_scene' holds NaN"),
        ("policy", "'policy' holds indices outside"),
        ("policies", "'policies' must be a 1-d str array"),
    ],
)
def test_the_loader_refuses_a_file_that_does_not_fit_naming_what(how, named, tmp_path):
    path = tmp_path / "broken.npz"
    np.savez(path, **_broken(load_transitions(SAMPLE), how))
    with pytest.raises(ValueError, match=f"broken.npz: {named}"):
        load_transitions(path)
    with pytest.raises(ValueError, match=named):
        save_transitions(tmp_path / "out.npz", _broken(load_transitions(SAMPLE), how))


def test_the_loader_refuses_pickles_single_arrays_and_other_files(tmp_path):
    arrays = load_transitions(SAMPLE)
    np.savez(tmp_path / "objects.npz", **{**arrays, "config": np.array([{"a": 1}], object)})
    with pytest.raises(ValueError, match="'config' does not load without pickle"):
        load_transitions(tmp_path / "objects.npz")
    np.save(tmp_path / "one.npy", arrays["state"])
    with pytest.raises(ValueError, match=r"one \.npy array, not an \.npz archive"):
        load_transitions(tmp_path / "one.npy")
    (tmp_path / "text.npz").write_text("state,action\n")
    with pytest.raises(ValueError, match=r"not an \.npz of plain arrays"):
        load_transitions(tmp_path / "text.npz")
    with pytest.raises(FileNotFoundError):
        load_transitions(tmp_path / "absent.npz")


def test_the_sample_loads_and_its_labels_are_consistent():
    data = load_transitions(SAMPLE)
    config = json.loads(str(data["config"]))
    assert SAMPLE.stat().st_size < 200_000
    assert list(data["policies"]) == ["aggressive", "dqn"] and config["densities"] == [1.5]
    assert data["collision"].any() and data["rss_dangerous"].any()
    assert (~data["rss_dangerous"]).any()
    np.testing.assert_array_equal(data["rss_dangerous"], data["rss_margin"] <= 0)
    episodes = np.unique(data["episode"])
    np.testing.assert_array_equal(episodes, np.arange(4))
    for episode in episodes:
        rows = np.flatnonzero(data["episode"] == episode)
        np.testing.assert_array_equal(data["step"][rows], np.arange(len(rows)))
        for key in ("policy", "density", "seed"):
            assert len(np.unique(data[key][rows])) == 1, key
        assert data["seed"][rows[0]] == config["seed"] + episode % config["episodes"]
        last = rows[-1]
        assert data["terminated"][last] or data["truncated"][last]
        assert not (data["terminated"][rows[:-1]] | data["truncated"][rows[:-1]]).any()
        assert not data["collision"][rows[:-1]].any()  # a collision ends its episode
        np.testing.assert_array_equal(data["next_state"][rows[:-1]], data["state"][rows[1:]])
        np.testing.assert_array_equal(data["next_scene"][rows[:-1]], data["scene"][rows[1:]])
    # highway-fast-v0 terminates on a crash only
    np.testing.assert_array_equal(data["collision"], data["terminated"])
    for i in range(len(data["state"])):  # the state and the labels follow from the scenes
        for state, scene in (("state", "scene"), ("next_state", "next_scene")):
            np.testing.assert_array_equal(
                data[state][i], sbf_state(Scene.from_state(scene_of(data[scene][i])))
            )
        before = Scene.from_state(scene_of(data["scene"][i]))
        is_dangerous, margin = rss_danger(before, config["safety_brake"])
        assert (is_dangerous, margin) == (data["rss_dangerous"][i], data["rss_margin"][i])


def test_the_documented_command_remakes_the_sample_byte_for_byte(tmp_path, capsys):
    command = re.search(r"python (examples/\S+\.py)(.*?\.npz)", dataset.__doc__, re.S)
    assert command is not None
    words = shlex.split(command.group(2).replace("\\\n", " "))
    words[words.index("--out") + 1] = str(tmp_path / "sample.npz")
    spec = importlib.util.spec_from_file_location("collect_highway_data", REPO / command.group(1))
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    script.main(words)
    assert "transitions of 4 episodes" in capsys.readouterr().out
    assert (tmp_path / "sample.npz").read_bytes() == SAMPLE.read_bytes(), (
        "the sample is not what its command makes now: remake it with the command in "
        "shield/highway/dataset.py's docstring"
    )
