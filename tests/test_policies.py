"""Policy adapters, spec strings, and ShieldedPolicy with SB3's predict signature."""

from __future__ import annotations

import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from _blocked_imports import worktree_env
from test_wrapper import make_shield

from controllers.adversaries import HIGHWAY_CONTINUOUS, RACETRACK
from controllers.policies import (
    CallablePolicy,
    RandomPolicy,
    SB3Policy,
    TorchModulePolicy,
    action_mismatch,
    as_policy,
    load_policy,
)
from shield.envs.integrators import SingleIntegratorObstacles
from shield.runtime.deployment import ShieldedPolicy
from shield.runtime.meta_controller import Mode


def straight_ahead(observation):
    """A policy for the obstacle env: full speed along x."""
    return np.array([1.0, 0.0])


def test_callables_and_specs_become_policies():
    env = SingleIntegratorObstacles()
    assert isinstance(as_policy(straight_ahead), CallablePolicy)
    assert isinstance(load_policy("random", env.action_space, seed=0), RandomPolicy)
    policy = load_policy("test_policies:straight_ahead", env.action_space)
    np.testing.assert_array_equal(policy(np.zeros(2)), [1.0, 0.0])
    with pytest.raises(ValueError, match="unknown policy spec"):
        load_policy("nonsense", env.action_space)
    with pytest.raises(FileNotFoundError):
        load_policy("sb3:DQN:/nonexistent.zip", env.action_space)
    with pytest.raises(ValueError, match=r"sb3:ALGO:path\.zip"):
        load_policy("sb3:DQN", env.action_space)


def test_an_exported_torch_program_loads_as_a_policy(tmp_path):
    torch = pytest.importorskip("torch")
    import gymnasium as gym

    program = torch.export.export(torch.nn.Linear(4, 2), (torch.zeros(4),))
    path = tmp_path / "policy.pt"
    torch.export.save(program, path)
    policy = load_policy(f"torch:{path}", gym.spaces.Discrete(2))
    assert isinstance(policy, TorchModulePolicy)
    assert policy(np.zeros(4)) in (0, 1)
    assert policy.q_values(np.zeros(4)).shape == (2,)


def test_an_sb3_dqn_gives_actions_and_q_values(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=0, verbose=0, seed=0)
    model.learn(64)
    model.save(tmp_path / "dqn.zip")
    policy = load_policy(f"sb3:DQN:{tmp_path / 'dqn.zip'}", gym.spaces.Discrete(2))
    assert isinstance(policy, SB3Policy)
    observation = np.zeros(4, dtype=np.float32)
    q = policy.q_values(observation)
    assert q.shape == (2,) and int(policy(observation)) == int(np.argmax(q))


def test_shielded_policy_has_the_sb3_signature_and_survives_a_raising_policy():
    env = SingleIntegratorObstacles()
    calls = []

    def flaky(observation):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("GPU fell off")
        return np.array([1.0, 0.0])

    deployed = ShieldedPolicy(flaky, make_shield(env))
    observation, _ = env.reset(seed=0)
    collisions = 0
    for t in range(80):
        action, state = deployed.predict(observation, episode_start=np.array([t == 0]))
        assert state is None
        if t == 2:
            assert "GPU fell off" in deployed.last_decision.fault
            assert deployed.last_decision.mode is Mode.SC
        observation, _, terminated, _, info = env.step(action)
        collisions += info["collision"]
        if terminated:
            break
    assert collisions == 0


SCRIPT = "from shield.cli.main import main\nraise SystemExit(main())\n"  # as the console script


def test_a_policy_module_in_the_current_folder_is_found_as_python_m_would(tmp_path):
    # The `shield` console script's path starts at its own folder (the venv's bin), not at the
    # current folder: the spec's module must still be found where the user is.
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / "shield_script.py").write_text(SCRIPT)
    project = tmp_path / "project"
    project.mkdir()
    (project / "mypol.py").write_text(
        "import numpy as np\n\ndef go_right(observation):\n    return np.array([1.0, 0.0])\n"
    )
    run = subprocess.run(
        [sys.executable, str(tmp_path / "bin" / "shield_script.py"), "eval", "--env",
         "barrier_shield/IntegratorObstacles-v0", "--policy", "mypol:go_right", "--episodes", "1",
         "--max-steps", "3", "--out", "run"],
        capture_output=True, text=True, cwd=project, env=worktree_env(), timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert (project / "run" / "report.json").exists()


def test_spec_strings_that_cannot_load_say_why(tmp_path):
    space = SingleIntegratorObstacles().action_space
    for spec, message in [
        ("no_such_module_here:f", "no policy module 'no_such_module_here' in the current folder"),
        ("..:f", "importing the policy module '..' failed"),
        ("os:sep", "not a callable policy"),
        ("os:nothing", "has no attribute"),
        ("sb3:NoAlgo:" + __file__, "has no algorithm 'NoAlgo'"),
        ("sb3:DQN:" + __file__, "does not load as a stable_baselines3 DQN model"),
        ("torch:" + __file__, "does not load as a torch.export program"),
    ]:
        with pytest.raises(ValueError, match=re.escape(message)):
            load_policy(spec, space)


def test_an_sb3_zip_of_another_algorithm_is_refused_with_a_message(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=64, batch_size=32, device="cpu").save(
        tmp_path / "ppo.zip"
    )
    with pytest.raises(ValueError, match="saved by another algorithm"):
        load_policy(f"sb3:DQN:{tmp_path / 'ppo.zip'}", gym.spaces.Discrete(2))


def test_a_policy_tells_the_spaces_it_was_made_for(tmp_path):
    torch = pytest.importorskip("torch")
    import gymnasium as gym

    program = torch.export.export(torch.nn.Linear(4, 2), (torch.zeros(4),))
    torch.export.save(program, tmp_path / "policy.pt")
    policy = load_policy(f"torch:{tmp_path / 'policy.pt'}", gym.spaces.Discrete(2))
    box4, box2 = gym.spaces.Box(-1, 1, (4,)), gym.spaces.Box(-1, 1, (2,))
    assert policy.mismatch(box4, gym.spaces.Discrete(2)) == ""
    assert "observations of shape (4,)" in policy.mismatch(box2, gym.spaces.Discrete(2))
    assert "output has shape (2,)" in policy.mismatch(box4, gym.spaces.Discrete(5))


@pytest.mark.parametrize(
    ("action", "space", "fits"),
    [
        (np.array([0.5, -2.0]), gym.spaces.Box(-1, 1, (2,)), True),  # out of bounds: a fault
        (np.array([0.5, 0.1, 0.0]), gym.spaces.Box(-1, 1, (2,)), False),
        (np.int64(3), gym.spaces.Discrete(5), True),
        (7, gym.spaces.Discrete(5), False),
        (np.array([0.2, 0.3]), gym.spaces.Discrete(5), False),
        ("left", gym.spaces.Discrete(5), False),
        ([1, 2], gym.spaces.MultiDiscrete([3, 3]), True),
        ([1, 2, 0], gym.spaces.MultiDiscrete([3, 3]), False),
        ((1, np.zeros(2)), gym.spaces.Tuple((gym.spaces.Discrete(2), gym.spaces.Box(0, 1, (2,)))),
         True),
        ((1,), gym.spaces.Tuple((gym.spaces.Discrete(2), gym.spaces.Box(0, 1, (2,)))), False),
    ],
)  # fmt: skip
def test_an_action_of_another_environment_is_told_apart(action, space, fits):
    assert (action_mismatch(action, space) == "") is fits


SCENARIO_POLICIES = {
    "highway-dqn": ("highway-fast-v0", {}),
    "highway-dqn-sr": ("highway-fast-v0", {}),
    "intersection-dqn": ("intersection-v0", {}),
    "exit-dqn": ("exit-v0", {}),
    "two-way-dqn": ("two-way-v0", {}),
    "racetrack-sac": ("racetrack-v0", RACETRACK),
    "highway-sac": ("highway-fast-v0", HIGHWAY_CONTINUOUS),
    "highway-sac-alone": ("highway-fast-v0", HIGHWAY_CONTINUOUS),
}


@pytest.mark.parametrize("name", sorted(SCENARIO_POLICIES))
def test_every_shipped_policy_is_small_loads_and_acts_in_its_scenario(name):
    """Each shipped policy file is under 2 MB, loads as a ``torch.export`` program (no
    pickles), fits its scenario's spaces and gives a valid action there."""
    import highway_env  # noqa: F401 - registers the environments

    from controllers.policies import SHIPPED

    assert set(SHIPPED) == set(SCENARIO_POLICIES)
    assert SHIPPED[name].stat().st_size < 2_000_000
    env_id, config = SCENARIO_POLICIES[name]
    env = gym.make(env_id, config=config)
    policy = load_policy(name, env.action_space)
    assert not policy.mismatch(env.observation_space, env.action_space)
    observation, _ = env.reset(seed=0)
    action = policy(observation)
    if isinstance(env.action_space, gym.spaces.Box):
        action = np.asarray(action, dtype=env.action_space.dtype)
    assert env.action_space.contains(action)
