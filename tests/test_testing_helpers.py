"""The helpers users write their property-based suites with, used on our own shield."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from test_wrapper import make_shield

from shield.envs.integrators import SingleIntegratorObstacles
from shield.runtime.meta_controller import MetaController, SwitchingConfig
from shield.testing.assertions import assert_never_violates
from shield.testing.strategies import actions, adversarial_action_sequences, states_in_box

SPACE = SingleIntegratorObstacles().action_space


@given(sequence=adversarial_action_sequences(SPACE, length=80))
def test_our_shield_never_violates_under_adversarial_actions(sequence, never_violates):
    env = SingleIntegratorObstacles()
    assert never_violates(make_shield(env), env, sequence) >= 1


def test_the_assertion_fails_on_a_shield_that_lets_everything_through():
    env = SingleIntegratorObstacles()
    shield = make_shield(env, style="switch")
    shield.switching = MetaController(SwitchingConfig(-1e9, -1e9, 1))  # never switches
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
