"""DiscreteShield: every executed action is in the space and safe, the policy's preference wins
among the safe ones, and every fault lets the safety controller act."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given
from hypothesis import strategies as st

from shield.envs.integrators import SingleIntegratorObstacles, action_velocity
from shield.presets.registry import make_preset
from shield.runtime.decision import ShieldFault
from shield.runtime.discrete import DiscreteShield
from shield.runtime.meta_controller import Mode
from shield.runtime.wrapper import ShieldWrapper
from shield.testing.assertions import assert_never_violates
from shield.testing.strategies import adversarial_action_sequences, states_in_box

KINDS = ("discrete", "multidiscrete")
positions = states_in_box([-1.0, -1.5], [5.5, 1.5])


def shield_for(
    kind: str, style: str = "hybrid"
) -> tuple[DiscreteShield, SingleIntegratorObstacles]:
    env = SingleIntegratorObstacles(action_type=kind)
    return make_preset(env, style=style)[0], env


def true_margins(env: SingleIntegratorObstacles, state: np.ndarray, action) -> np.ndarray:
    """The oracle: the discrete-time condition computed from the env's own geometry."""
    after = state + env.dt * action_velocity(env.action_type, action)
    return env.clearances(after) - 0.5 * env.clearances(state)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("style", ["filter", "switch", "hybrid"])
@given(state=positions, data=st.data())
def test_the_executed_action_is_in_the_space_and_safe_unless_the_sc_drives(
    kind, style, state, data
):
    shield, env = shield_for(kind, style)
    proposed = data.draw(st.sampled_from(list(shield.candidates)))
    decision = shield.step(state, proposed)
    assert env.action_space.contains(shield.env_action(decision.executed, env.action_space))
    np.testing.assert_allclose(
        list(decision.margins.values()), true_margins(env, state, proposed), atol=1e-9
    )
    outside = (env.clearances(state) >= 0).all()
    if outside and style != "switch":  # staying put is always safe outside the obstacles
        assert decision.mode is Mode.AC
        assert (true_margins(env, state, decision.executed) >= -1e-12).all()
    if min(decision.margins.values()) >= 0 and decision.mode is Mode.AC:
        np.testing.assert_array_equal(decision.executed, proposed)  # a safe proposal is kept


@given(
    state=positions, index=st.integers(0, 8), dtype=st.sampled_from([np.int64, np.int32, np.uint8])
)
def test_an_integer_of_any_kind_is_the_same_proposal(state, index, dtype):
    shield, _ = shield_for("discrete")
    decisions = [shield.step(state, a) for a in (index, dtype(index), np.array(index, dtype))]
    for decision in decisions[1:]:
        np.testing.assert_array_equal(decision.executed, decisions[0].executed)
        assert decision.margins == decisions[0].margins and not decision.fault
    assert "not in the action space" in shield.step(state, np.array(9)).fault


@given(state=positions, index=st.integers(0, 4))
def test_a_decision_cannot_change_the_actions_later_decisions_execute(state, index):
    """The executed actions are the shield's shared arrays: read-only, and a caller cannot make
    them writeable again, so no caller changes what a later decision executes."""
    shield, _ = shield_for("discrete")
    decision = shield.step(state, np.int64(index))
    with pytest.raises(ValueError):
        decision.executed[...] = 4
    with pytest.raises(ValueError):
        decision.executed.flags.writeable = True
    again = shield.step(state, np.int64(index))
    np.testing.assert_array_equal(again.executed, decision.executed)


@given(state=positions, scores=st.lists(st.floats(-10, 10), min_size=9, max_size=9))
def test_the_correction_is_the_safe_action_the_policy_values_most(state, scores):
    shield, env = shield_for("discrete", "filter")
    proposed = int(np.argmax(scores))
    decision = shield.step(state, proposed, preferences=np.array(scores))
    safe = [a for a in range(9) if (true_margins(env, state, a) >= 0).all()]
    if safe:
        assert decision.mode is Mode.AC
        assert scores[int(decision.executed)] == max(scores[a] for a in safe)


@given(state=positions)
def test_without_preferences_the_nearest_safe_multidiscrete_action_is_taken(state):
    shield, env = shield_for("multidiscrete", "filter")
    proposed = np.array([2, 1])  # full speed in +x
    decision = shield.step(state, proposed)
    safe = [c for c in shield.candidates if (true_margins(env, state, c) >= 0).all()]
    if safe and decision.intervened:
        fewest = min(int((c != proposed).sum()) for c in safe)
        assert int((decision.executed != proposed).sum()) == fewest


def raising_monitor(*_):
    raise RuntimeError("monitor lost")


@pytest.mark.parametrize(
    ("proposed", "state", "message"),
    [
        (9, np.zeros(2), "not in the action space"),
        (-1, np.zeros(2), "not in the action space"),
        (2.5, np.zeros(2), "not an integer"),
        (np.array([1, 2]), np.zeros(2), "shape"),
        ("left", np.zeros(2), "not an integer"),
        (4, np.array([np.nan, 0.0]), "NaN"),
    ],
)
def test_every_bad_input_is_a_fault_and_the_sc_acts(proposed, state, message):
    shield, _ = shield_for("discrete")
    decision = shield.step(state, proposed)
    assert message in decision.fault and decision.mode is Mode.SC
    assert int(decision.executed) == 4  # the preset's safety controller stays put
    with pytest.raises(ShieldFault, match=message):
        DiscreteShield(
            shield.monitors, shield.safety_controller, shield.action_space, strict=True
        ).step(state, proposed)


def test_a_failing_monitor_or_an_overrun_budget_is_a_fault():
    shield, _ = shield_for("discrete")
    shield.monitors[0].predict = raising_monitor
    decision = shield.step(np.zeros(2), 7)
    assert "monitor lost" in decision.fault and int(decision.executed) == 4

    slow, _ = shield_for("discrete")
    predict = slow.monitors[0].predict
    slow.monitors[0].predict = lambda s, c: (time.sleep(0.003), predict(s, c))[1]
    slow.time_budget_s = 0.001
    decision = slow.step(np.zeros(2), 7)
    assert "over its budget" in decision.fault and int(decision.executed) == 4


def test_a_safety_controller_outside_the_space_falls_back_to_the_emergency_action():
    shield, env = shield_for("discrete")
    broken = DiscreteShield(shield.monitors, lambda s: 11, env.action_space, emergency_action=4)
    decision = broken.step(np.zeros(2), 2.5)
    assert "safety controller failed" in decision.fault and int(decision.executed) == 4
    with pytest.raises(ShieldFault, match="safety controller"):
        DiscreteShield(shield.monitors, lambda s: 11, env.action_space).step(np.zeros(2), 2.5)


@pytest.mark.parametrize(
    ("space", "message"),
    [
        (gym.spaces.Box(-1, 1, (2,)), "Discrete and MultiDiscrete"),
        (gym.spaces.MultiDiscrete([[2, 2], [2, 2]]), "one-dimensional"),
        (gym.spaces.MultiDiscrete([10] * 4), "at most 4096"),
    ],
)
def test_unsupported_spaces_are_refused_clearly(space, message):
    shield, _ = shield_for("discrete")
    with pytest.raises((TypeError, ValueError), match=message):
        DiscreteShield(shield.monitors, lambda s: 0, space)


@pytest.mark.parametrize("kind", KINDS)
def test_the_wrapped_discrete_env_passes_the_checker_and_refuses_another_space(kind):
    env = SingleIntegratorObstacles(action_type=kind)
    shield, adapter = make_preset(env)
    check_env(ShieldWrapper(env, shield, adapter), skip_render_check=True)
    with pytest.raises(ValueError, match="action space"):
        ShieldWrapper(SingleIntegratorObstacles(action_type=KINDS[KINDS.index(kind) - 1]), shield)


@pytest.mark.parametrize("kind", KINDS)
@given(data=st.data())
def test_adversarial_discrete_sequences_never_violate(kind, data):
    shield, env = shield_for(kind)
    sequence = data.draw(adversarial_action_sequences(env.action_space, length=60))
    assert_never_violates(shield, env, sequence, seed=data.draw(st.integers(0, 50)))


def test_discrete_shield_works_in_sync_and_async_vector_envs():
    def make():
        env = SingleIntegratorObstacles(action_type="discrete")
        return ShieldWrapper(env, *make_preset(env))

    for vector in (gym.vector.SyncVectorEnv([make] * 2), gym.vector.AsyncVectorEnv([make] * 2)):
        vector.reset(seed=3)
        for _ in range(40):
            _, _, _, _, infos = vector.step(np.array([7, 7]))
            assert not infos["collision"].any()
        vector.close()
