"""The helpers users write their property-based suites with, used on our own shield."""

from __future__ import annotations

import subprocess

import gymnasium as gym
import numpy as np
import pytest
from _blocked_imports import python_without, worktree_env
from hypothesis import given
from test_wrapper import make_shield

from shield.envs.integrators import SingleIntegratorObstacles
from shield.testing.assertions import assert_never_violates
from shield.testing.strategies import actions, adversarial_action_sequences, states_in_box

SPACE = SingleIntegratorObstacles().action_space


@given(sequence=adversarial_action_sequences(SPACE, length=80))
def test_our_shield_never_violates_under_adversarial_actions(sequence, never_violates):
    env = SingleIntegratorObstacles()
    assert never_violates(make_shield(env), env, sequence) >= 1


class BlindMonitor:
    """A monitor that sees no danger: every action has margin 1."""

    names = ("blind",)

    def rows(self, state):
        return np.zeros((1, 2)), np.ones(1)

    def margins(self, state, action):
        return np.ones(1)


def test_the_assertion_fails_on_a_shield_that_lets_everything_through():
    # the shield executes no action its monitors reject, whatever its switching policy says
    # (test_learned_meta_controller), so only monitors blind to the danger let everything through
    env = SingleIntegratorObstacles()
    shield = make_shield(env, style="switch")
    shield.monitors, shield.names = (BlindMonitor(),), BlindMonitor.names
    with pytest.raises(AssertionError, match=r"margin|violation"):
        assert_never_violates(shield, env, lambda observation: np.array([1.0, 0.0]), seed=0)


@given(
    box=actions(gym.spaces.Box(-1.0, 2.0, shape=(3,))),
    discrete=actions(gym.spaces.Discrete(4, start=2)),
    multi=actions(gym.spaces.MultiDiscrete([3, 5])),
    pair=actions(gym.spaces.Tuple((gym.spaces.Discrete(2), gym.spaces.Box(0.0, 1.0, (2,))))),
    state=states_in_box([-1.0, 0.0], [1.0, 0.5]),
)
def test_strategies_stay_inside_their_spaces(box, discrete, multi, pair, state):
    assert gym.spaces.Box(-1.0, 2.0, shape=(3,)).contains(box)
    assert gym.spaces.Discrete(4, start=2).contains(discrete)
    assert gym.spaces.MultiDiscrete([3, 5]).contains(multi)
    assert pair[0] in (0, 1) and ((pair[1] >= 0) & (pair[1] <= 1)).all()
    assert (-1 <= state[0] <= 1) and (0 <= state[1] <= 0.5)


def test_unbounded_boxes_are_refused():
    with pytest.raises(ValueError, match="finite"):
        actions(gym.spaces.Box(-np.inf, np.inf, shape=(2,)))


PLUGIN_USER = """
def test_the_plugin_is_loaded_and_its_fixture_works(request, never_violates):
    assert request.config.pluginmanager.hasplugin("barrier_shield")
    assert callable(never_violates)
"""


def test_the_pytest_plugin_loads_without_hypothesis(tmp_path):
    # Any project's test run in an environment holding barrier-shield without its [test] extra:
    # pytest loads the plugin, which must not need hypothesis.
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_other_project.py").write_text(PLUGIN_USER)
    run = subprocess.run(
        python_without(
            ["hypothesis"],
            "import pytest; raise SystemExit(pytest.main(['-q', '-p', 'no:hypothesispytest', "
            "'-p', 'no:cacheprovider', 'test_other_project.py']))",
        ),
        capture_output=True, text=True, cwd=tmp_path, env=worktree_env(), timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    assert "1 passed" in run.stdout and "Error while loading plugin" not in run.stderr
