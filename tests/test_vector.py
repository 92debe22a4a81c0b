"""``shield.vector``: the shield over SyncVectorEnv and AsyncVectorEnv in both autoreset modes
decides exactly as one ShieldWrapper per environment would (its Box corrections solved in one
batch), resets each sub-environment's shield with it, and trains SB3's PPO behind the shield."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from unittest import mock

import gymnasium as gym
import highway_env  # noqa: F401 - registers highway-env's ids
import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st

from shield.highway.adapter import HighwayAdapter
from shield.presets.registry import make_preset
from shield.runtime import vector
from shield.runtime.adapters import ObservationState
from shield.runtime.decision import step_cost
from shield.runtime.deployment import ShieldedPolicy
from shield.runtime.meta_controller import Mode
from shield.runtime.wrapper import ShieldWrapper
from shield.vector import SafetyStateLink, ShieldVectorWrapper, make_shielded_vec_env, shielded_env

BOX = "barrier_shield/IntegratorObstacles-v0"
DISCRETE = "barrier_shield/IntegratorObstaclesDiscrete-v0"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "train_ppo_vec_shielded.py"
EPISODE = 16  # steps, so that every sub-environment ends and restarts within a test
VECTORS = {"sync": SyncVectorEnv, "async": AsyncVectorEnv}
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def make(env_id: str, max_steps: int = EPISODE) -> gym.Env:
    return gym.make(env_id, max_steps=max_steps)


def preset_shield(env_id: str):
    return lambda: make_preset(make(env_id))[0]


def vector_run(vector: type, mode: AutoresetMode, env_id: str, actions: np.ndarray, seeds):
    """Every step's (decision or None, reward, ended) per sub-environment, shielded together."""
    count = actions.shape[1]
    envs = vector([lambda: make(env_id) for _ in range(count)], autoreset_mode=mode)
    shielded = ShieldVectorWrapper(envs, preset_shield(env_id), intervention_penalty=0.25)
    shielded.reset(seed=list(seeds))
    steps = []
    try:
        for batch in actions:
            _, reward, terminated, truncated, info = shielded.step(batch)
            assert list(info["_shield"]) == [d is not None for d in info["shield"]]
            steps.append(list(zip(info["shield"], reward, terminated | truncated, strict=True)))
    finally:
        shielded.close()
    return steps


def alone_run(mode: AutoresetMode, env_id: str, actions: np.ndarray, seed: int, column: int):
    """The same as one ShieldWrapper would decide for one sub-environment's column of actions:
    the episode restarts as the vector environment restarts it (no seed: its generator goes on),
    and with NEXT_STEP the step after an end is the reset, with no decision."""
    env = make(env_id)
    wrapped = ShieldWrapper(env, make_preset(make(env_id))[0], intervention_penalty=0.25)
    wrapped.reset(seed=seed)
    steps, restart = [], False
    for batch in actions:
        if restart and mode is AutoresetMode.NEXT_STEP:
            wrapped.reset()
            steps.append((None, 0.0, False))
            restart = False
            continue
        _, reward, terminated, truncated, info = wrapped.step(batch[column])
        steps.append((info["shield"], reward, terminated or truncated))
        restart = terminated or truncated
        if restart and mode is AutoresetMode.SAME_STEP:
            wrapped.reset()
            restart = False
    return steps


def same_decision(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return (
        a.mode is b.mode and a.intervened == b.intervened and a.fault == b.fault
        and np.array_equal(a.executed, b.executed) and a.solver_status == b.solver_status
        and a.executed_margins.keys() == b.executed_margins.keys()
        and np.array_equal(list(a.executed_margins.values()), list(b.executed_margins.values()),
                           equal_nan=True)
    )  # fmt: skip


def random_actions(env_id: str, steps: int, count: int, seed: int) -> np.ndarray:
    """Random actions, most of them heading for the obstacles (+x: the first one's edge is 1 m
    ahead of the start)."""
    space = make(env_id).action_space
    space.seed(seed)
    rng = np.random.default_rng(seed)
    ahead = np.array([1.0, 0.0]) if env_id == BOX else 7  # discrete 7: velocity (1, 0)

    def one():
        return ahead if rng.random() < 0.6 else space.sample()

    return np.array([[one() for _ in range(count)] for _ in range(steps)])


@pytest.mark.parametrize("vector", sorted(VECTORS))
@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("env_id", [BOX, DISCRETE])
def test_the_vector_shield_decides_as_one_wrapper_per_environment(vector, mode, env_id):
    seeds = (3, 4, 5)
    actions = random_actions(env_id, 3 * EPISODE, len(seeds), seed=7)
    together = vector_run(VECTORS[vector], mode, env_id, actions, seeds)
    for column, seed in enumerate(seeds):
        alone = alone_run(mode, env_id, actions, seed, column)
        for t, ((d_vec, r_vec, end_vec), (d_one, r_one, end_one)) in enumerate(
            zip((step[column] for step in together), alone, strict=True)
        ):
            assert same_decision(d_vec, d_one), (column, t)
            assert r_vec == pytest.approx(r_one) and bool(end_vec) == bool(end_one), (column, t)
    decisions = [d for step in together for d, _, _ in step if d is not None]
    assert any(d.intervened for d in decisions)  # random actions meet the obstacles
    skipped = sum(d is None for step in together for d, _, _ in step)
    assert skipped == (len(seeds) * 2 if mode is AutoresetMode.NEXT_STEP else 0)


def equal_to_alone(count: int, seed: int) -> None:
    actions = random_actions(BOX, EPISODE, count, seed)
    together = vector_run(SyncVectorEnv, AutoresetMode.NEXT_STEP, BOX, actions, range(count))
    for column in range(count):
        alone = alone_run(AutoresetMode.NEXT_STEP, BOX, actions, column, column)
        assert all(
            same_decision(step[column][0], one[0])
            for step, one in zip(together, alone, strict=True)
        )


@settings(max_examples=10)
@given(st.integers(0, 2**16), st.integers(1, 5))
def test_the_batched_box_corrections_are_the_single_filters(seed, count):
    with mock.patch.object(vector, "BATCH_MIN", 1):  # small batches, batched all the same
        equal_to_alone(count, seed)


def test_a_batch_of_the_default_size_decides_as_single_filters():
    solve = vector.BatchCBFQPFilter.solve
    with mock.patch.object(vector.BatchCBFQPFilter, "solve", autospec=True,
                           side_effect=solve) as batched:  # fmt: skip
        equal_to_alone(vector.BATCH_MIN + 1, seed=11)
    assert batched.call_count >= EPISODE - 1  # a batch nearly every step (none on the reset's)


def test_shields_a_batch_would_not_decide_for_exactly_solve_alone():
    def daqp_shield():
        shield = preset_shield(BOX)()
        shield.qp = type(shield.qp)(replace(shield.qp.config, backend="daqp"))
        return shield

    envs = SyncVectorEnv([lambda: make(BOX)] * (vector.BATCH_MIN + 1))
    shielded = ShieldVectorWrapper(envs, daqp_shield)
    assert all(batch is None for batch in shielded._batch)
    budgeted = preset_shield(BOX)
    shields = [budgeted() for _ in range(vector.BATCH_MIN + 1)]
    for shield in shields:
        shield.time_budget_s = 1.0
    assert all(b is None for b in ShieldVectorWrapper(envs, shields)._batch)


def test_a_reset_mask_resets_only_those_shields():
    envs = SyncVectorEnv([lambda: make(BOX, 200) for _ in range(2)],
                         autoreset_mode=AutoresetMode.SAME_STEP)  # fmt: skip
    shielded = ShieldVectorWrapper(envs, preset_shield(BOX))
    shielded.reset(seed=[0, 1])
    for shield in shielded.shields:
        shield.switching.mode = Mode.SC  # as if each had just taken over
    shielded.reset(options={"reset_mask": np.array([True, False])})
    assert [s.switching.mode for s in shielded.shields] == [Mode.AC, Mode.SC]


def test_shields_and_adapters_are_one_per_sub_environment():
    envs = SyncVectorEnv([lambda: make(BOX)] * 2)
    one = preset_shield(BOX)()
    with pytest.raises(ValueError, match="one Shield given for 2 sub-environments"):
        ShieldVectorWrapper(envs, one)
    with pytest.raises(ValueError, match="the same object is given for two"):
        ShieldVectorWrapper(envs, [one, one])
    with pytest.raises(ValueError, match="one HighwayAdapter given"):
        ShieldVectorWrapper(envs, preset_shield(BOX), HighwayAdapter())
    with pytest.raises(ValueError, match="listed twice"):
        ShieldedPolicy(lambda o: o, [one, one])
    agents = SyncVectorEnv([lambda: gym.make("barrier_shield/IntegratorAgents-v0")] * 2)
    with pytest.raises(ValueError, match="Tuple"):
        ShieldVectorWrapper(agents, lambda: make_preset(agents.envs[0])[0])


def test_other_autoreset_modes_and_unreadable_states_are_refused():
    disabled = SyncVectorEnv([lambda: make(BOX)], autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="NEXT_STEP and SAME_STEP, not DISABLED"):
        ShieldVectorWrapper(disabled, preset_shield(BOX))
    with pytest.raises(ValueError, match="3 given for 2 sub-environments"):
        ShieldVectorWrapper(SyncVectorEnv([lambda: make(BOX)] * 2), [preset_shield(BOX)()] * 3)
    highway = AsyncVectorEnv([lambda: gym.make("highway-fast-v0")] * 2)
    try:
        with pytest.raises(ValueError, match="SafetyStateLink"):
            ShieldVectorWrapper(highway, lambda: make_preset(gym.make("highway-fast-v0"))[0],
                                HighwayAdapter)  # fmt: skip
    finally:
        highway.close()


def test_highway_env_in_both_vector_envs_decides_as_one_wrapper_each():
    config = {"config": {"duration": 4, "vehicles_count": 15}}
    actions = np.array([[3, 4], [3, 3], [4, 3], [0, 2], [3, 3], [3, 1], [2, 3]])
    runs = {}
    for mode in ("sync", "async"):
        shielded = make_shielded_vec_env("highway-fast-v0", 2, vectorization_mode=mode,
                                         env_kwargs=config)  # fmt: skip
        assert shielded.linked == (mode == "async")
        shielded.reset(seed=[10, 11])
        try:
            runs[mode] = [shielded.step(batch)[4]["shield"] for batch in actions]
        finally:
            shielded.close()
    for column, seed in enumerate((10, 11)):
        env = shielded_env(gym.make("highway-fast-v0", **config))
        env.reset(seed=seed)
        restart = False
        for t, batch in enumerate(actions):
            if restart:  # NEXT_STEP: this step resets the sub-environment
                env.reset()
                restart = False
                assert runs["sync"][t][column] is None and runs["async"][t][column] is None
                continue
            _, _, terminated, truncated, info = env.step(batch[column])
            restart = terminated or truncated
            for mode in runs:
                assert same_decision(runs[mode][t][column], info["shield"]), (mode, column, t)
    assert any(d is not None and d.intervened for step in runs["sync"] for d in step)


class Recording(ObservationState):
    """The observation as the state, and every decision ``before_step`` was handed."""

    def __init__(self) -> None:
        super().__init__()
        self.handed: list = []

    def before_step(self, env, decision) -> None:
        self.handed.append(decision)


def test_the_link_carries_the_state_and_hands_each_decision_to_the_pedal():
    adapters = [Recording() for _ in range(2)]
    factories = [lambda a=a: SafetyStateLink(make(BOX), a) for a in adapters]
    shielded = ShieldVectorWrapper(SyncVectorEnv(factories), preset_shield(BOX))
    assert shielded.linked
    observation, info = shielded.reset(seed=[0, 1])
    assert np.array_equal(info["shield_state"][1].values, observation[1])
    decided = []
    for batch in random_actions(BOX, EPISODE + 2, 2, seed=5):
        decided.append(shielded.step(batch)[4]["shield"])
    for i, adapter in enumerate(adapters):
        mine = [step[i] for step in decided if step[i] is not None]
        assert adapter.handed == mine  # every decision, none for the reset's step


def example():
    """The PPO example's module (its callback counts the shield's infos)."""
    spec = importlib.util.spec_from_file_location("train_ppo_vec_shielded", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ppo_trains_behind_the_shield_in_make_vec_env_and_deploys_on_the_batch():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    penalty = {"intervention_penalty": 0.1}
    vec = make_vec_env(BOX, n_envs=2, seed=0, env_kwargs={"max_steps": 100},
                       wrapper_class=shielded_env, wrapper_kwargs=penalty)  # fmt: skip
    model = sb3.PPO("MlpPolicy", vec, n_steps=256, batch_size=128, n_epochs=2, seed=0,
                    device="cpu")  # fmt: skip
    before = [p.detach().clone() for p in model.policy.parameters()]
    watch = example().ShieldCounts()  # the example's counter of the shield's infos
    model.learn(total_timesteps=3072, callback=watch)
    assert watch.steps >= 3072 and watch.collisions == 0 and watch.interventions > 0
    after = list(model.policy.parameters())
    assert any((a != p.detach()).any() for a, p in zip(before, after, strict=True))
    raw = make_vec_env(BOX, n_envs=3, seed=1, env_kwargs={"max_steps": 100})
    deployed = ShieldedPolicy(model, preset_shield(BOX))
    rewards, _ = evaluate_policy(deployed, raw, n_eval_episodes=6, return_episode_rewards=True)
    assert len(rewards) == 6 and len(deployed.shields) == 3
    assert len(deployed.last_decision) == 3


class CrashOnThirdStep(gym.Wrapper):
    """Reports a collision and ends the episode on its third step."""

    def reset(self, **kwargs):
        self.steps = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, _, truncated, info = self.env.step(action)
        self.steps += 1
        crash = self.steps == 3
        return observation, reward, crash, truncated, {**info, "collision": crash}


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
def test_a_collision_costs_one_on_its_step_in_both_autoreset_modes(mode):
    envs = SyncVectorEnv([lambda: CrashOnThirdStep(make(BOX))] * 2, autoreset_mode=mode)
    shielded = ShieldVectorWrapper(envs, preset_shield(BOX), cost=True)
    shielded.reset(seed=[0, 1])
    costs = [shielded.step(np.zeros((2, 2)))[4]["cost"].tolist() for _ in range(4)]
    assert costs[2] == [1.0, 1.0] and costs[0] == costs[1] == [0.0, 0.0]


def test_the_safety_gymnasium_cost_of_a_step():
    envs = SyncVectorEnv([lambda: make(BOX)] * 2)
    shielded = ShieldVectorWrapper(envs, preset_shield(BOX), cost=True)
    shielded.reset(seed=[0, 1])
    single = ShieldWrapper(make(BOX), preset_shield(BOX)(), cost=True)
    single.reset(seed=0)
    for batch in random_actions(BOX, 2 * EPISODE, 2, seed=3):
        info = shielded.step(batch)[4]
        assert set(info["cost"][info["_cost"]]) <= {0.0}  # the shield keeps every margin
        assert single.step(batch[0])[4]["cost"] == 0.0
    decision = single.shield.step(np.zeros(2), np.zeros(2))
    for margins, info, cost in (
        ({"a": 0.5}, {}, 0.0),
        ({"a": -1e-9}, {}, 0.0),  # round-off
        ({"a": float("nan")}, {}, 0.0),  # unknown is no violation
        ({"a": 0.5, "b": -0.01}, {}, 1.0),
        ({"a": 0.5}, {"collision": True}, 1.0),
        ({"a": 0.5}, {"crashed": True}, 1.0),
    ):
        decision.executed_margins = margins
        assert step_cost(decision, info) == cost


def test_the_training_example_runs(tmp_path):
    pytest.importorskip("stable_baselines3")
    script = EXAMPLE
    run = subprocess.run(
        [sys.executable, str(script), "--env", BOX, "--steps", "256", "--eval-episodes", "2",
         "--out", str(tmp_path / "ppo.zip")],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert "trained 256 steps behind the shield: 0 collisions" in run.stdout
    assert "shielded: mean reward" in run.stdout and (tmp_path / "ppo.zip").exists()
