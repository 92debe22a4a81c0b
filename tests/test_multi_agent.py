"""MultiAgentShield on Tuple action spaces: every agent shielded, no two agents cleared into the
same space in one step, faults per agent, and the joint record."""

from __future__ import annotations

import json

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import assume, given
from hypothesis import strategies as st

from shield.envs.integrators import MultiAgentIntegrators, action_velocity
from shield.evaluation.recorder import json_safe
from shield.presets.registry import make_preset
from shield.runtime.meta_controller import Mode
from shield.runtime.wrapper import ShieldWrapper
from shield.testing.assertions import assert_never_violates
from shield.testing.strategies import actions, adversarial_action_sequences

N = 3
joint_positions = st.lists(st.floats(-2.5, 2.5), min_size=2 * N, max_size=2 * N).map(np.array)


def setup(kind: str):
    env = MultiAgentIntegrators(n_agents=N, action_type=kind)
    return env, make_preset(env)[0]


@given(state=joint_positions, data=st.data())
def test_discrete_agents_are_never_cleared_into_each_other(state, data):
    env, shield = setup("discrete")
    assume((env.separations(state) >= 0).all())
    proposed = data.draw(actions(env.action_space))
    decision = shield.step(state, proposed)
    moved = state.reshape(N, 2) + env.dt * np.array(
        [action_velocity("discrete", a) for a in decision.executed]
    )
    assert (env.separations(moved) >= -1e-12).all()
    assert len(decision.agents) == N and decision.mode in (Mode.AC, Mode.SC)


@given(state=joint_positions, data=st.data())
def test_reciprocal_box_shields_keep_every_pairs_full_condition(state, data):
    env, shield = setup("box")
    assume((env.separations(state) >= 0).all())
    decision = shield.step(state, data.draw(actions(env.action_space)))
    p, u = state.reshape(N, 2), np.array(decision.executed)
    pairs = zip(*np.triu_indices(N, 1), strict=True)
    for (i, j), h in zip(pairs, env.separations(state), strict=True):
        hdot = 2 * (p[i] - p[j]) @ (u[i] - u[j])
        assert hdot + 1.0 * h >= -1e-6 * max(1.0, abs(h))  # the pair's CBF condition, gain 1


@pytest.mark.parametrize("kind", ["box", "discrete"])
def test_crossing_agents_driving_straight_at_their_goals_never_collide(kind):
    env, shield = setup(kind)
    wrapped = ShieldWrapper(env, shield)
    check_env(wrapped, skip_render_check=True)

    def greedy(observation):
        heading = env.goals - observation.reshape(N, 2)
        if kind == "box":
            return tuple(np.clip(2 * heading, -1, 1))
        steps = np.sign(np.round(heading, 1)).astype(int) + 1
        return tuple(int(3 * a + b) for a, b in steps)

    for seed in range(3):
        assert_never_violates(shield, env, greedy, seed=seed, max_steps=120)


@pytest.mark.parametrize("kind", ["box", "discrete"])
@given(data=st.data())
def test_adversarial_joint_actions_never_violate(kind, data):
    env, shield = setup(kind)
    sequence = data.draw(adversarial_action_sequences(env.action_space, length=40))
    assert_never_violates(shield, env, sequence, seed=data.draw(st.integers(0, 20)))


def test_a_joint_action_of_the_wrong_length_is_every_agents_fault():
    env, shield = setup("discrete")
    state, _ = env.reset(seed=0)
    decision = shield.step(state, (7, 7))
    assert all("2 parts" in d.fault for d in decision.agents)
    assert [int(a) for a in decision.executed] == [4] * N and decision.mode is Mode.SC
    bad_part = shield.step(state, (7, 99, 7))
    assert [bool(d.fault) for d in bad_part.agents] == [False, True, False]
    assert bad_part.fault.startswith("agent 1:")


def test_the_joint_decision_reads_like_one_decision():
    env, shield = setup("box")
    state, _ = env.reset(seed=1)
    record = shield.step(state, tuple(np.zeros((N, 2)))).as_dict()
    assert set(record["margins"]) == {
        f"agent{i}.agent_{j}" for i in range(N) for j in range(N) if i != j
    }
    assert record["agent_modes"] == ["AC"] * N and len(record["executed"]) == N
    json.dumps(json_safe(record))
    with pytest.raises(ValueError, match="agents"):
        ShieldWrapper(MultiAgentIntegrators(n_agents=2), shield)
