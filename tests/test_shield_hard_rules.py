"""The hard rules, each at the place a review found it could break: nothing unvalidated reaches
the environment, and runtime faults never escape the step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from shield.envs.integrators import MultiAgentIntegrators, SingleIntegratorObstacles
from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.presets.registry import make_preset
from shield.reports.report import write_reports
from shield.runtime.core import Shield
from shield.runtime.decision import ShieldFault
from shield.runtime.discrete import DiscreteShield
from shield.runtime.meta_controller import Mode, SwitchDecision
from shield.runtime.multi_agent import MultiAgentShield


class AlwaysAC:
    """A (badly) learned switching policy: it always hands control to the AC."""

    def reset(self) -> None:
        pass

    def decide(self, margins, correction_exists=True, fault=False) -> SwitchDecision:
        return SwitchDecision(Mode.AC, None, "", 0, 0.0)


def box_shield(style="hybrid", safety_controller=lambda s: np.zeros(2), **kwargs) -> Shield:
    """The obstacle env's preset monitors, with this safety controller and options."""
    monitors = make_preset(SingleIntegratorObstacles())[0].monitors
    return Shield(monitors, safety_controller, -np.ones(2), np.ones(2), style=style, **kwargs)


class OffsetMonitor:
    """Margins of a MultiDiscrete action with start [1, -1]: x velocity a0 - 2, unsafe if > 0."""

    names = ("east",)

    def margins(self, state, action):
        assert 1 <= action[0] <= 3 and -1 <= action[1] <= 1, action  # only actions in the space
        return np.array([-(action[0] - 2.0)])


@given(proposal=st.tuples(st.integers(1, 3), st.integers(-1, 1)))
def test_multidiscrete_with_a_start_only_executes_actions_in_the_space(proposal):
    space = gym.spaces.MultiDiscrete([3, 3], start=[1, -1])
    shield = DiscreteShield([OffsetMonitor()], lambda s: np.array([2, 0]), space, style="filter")
    decision = shield.step(np.zeros(2), np.array(proposal))
    assert space.contains(decision.executed.astype(space.dtype)) and not decision.fault
    assert decision.executed[0] <= 2  # the unsafe east actions are corrected


@pytest.mark.parametrize("style", ["switch", "hybrid"])
def test_a_switching_policy_cannot_hand_a_fault_or_an_uncorrectable_step_to_the_ac(style):
    shield = box_shield(style, switching=AlwaysAC())
    for proposal in (np.array([np.nan, 0.0]), None, "x"):
        decision = shield.step(np.zeros(2), proposal)
        assert decision.mode is Mode.SC and decision.fault
        np.testing.assert_array_equal(decision.executed, np.zeros(2))
    decision = shield.step(np.zeros(2), np.zeros(2), policy_fault="the policy raised")
    assert decision.mode is Mode.SC and np.isfinite(decision.executed).all()


def test_a_failing_safety_controller_holds_its_last_action_or_uses_the_emergency_one():
    def feedback(state):
        return -0.5 * state  # NaN in, NaN out

    shield = box_shield(safety_controller=feedback)
    first = shield.step(np.array([1.0, 0.4]), np.array([np.nan, 0.0]))  # SC acts, fine
    decision = shield.step(np.array([np.nan, 0.0]), np.zeros(2))
    assert "held" in decision.fault
    np.testing.assert_array_equal(decision.executed, first.executed)
    shield.reset()  # nothing is held across episodes, and no emergency action: stop
    with pytest.raises(ShieldFault, match="safety controller failed"):
        shield.step(np.array([np.nan, 0.0]), np.zeros(2))
    rescued = box_shield(safety_controller=feedback, emergency_action=np.zeros(2))
    assert rescued.step(np.array([np.nan, 0.0]), np.zeros(2)).executed.tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="emergency_action"):
        box_shield(emergency_action=np.array([np.nan, 0.0]))


@pytest.mark.parametrize(
    ("state", "proposal", "message"),
    [
        (np.zeros(2), [10**400, 0], "invalid"),
        ([[0.0, 1.0], [2.0]], np.zeros(2), "not an array of numbers"),
        ("north", np.zeros(2), "not an array of numbers"),
    ],
)
def test_unconvertible_states_and_proposals_are_faults(state, proposal, message):
    decision = box_shield().step(state, proposal)
    assert message in decision.fault and decision.mode is Mode.SC


def test_a_failing_commit_model_hands_the_later_agents_to_their_safety_controllers():
    env = MultiAgentIntegrators(n_agents=3, action_type="discrete")
    shields = make_preset(env)[0].shields

    def broken_commit(state, agent, executed):
        raise RuntimeError("prediction model crashed")

    shield = MultiAgentShield(shields, broken_commit)
    state, _ = env.reset(seed=0)
    decision = shield.step(state, (7, 7, 7))
    assert not decision.agents[0].fault
    assert all("commit model failed" in d.fault for d in decision.agents[1:])
    assert [int(a) for a in decision.executed[1:]] == [4, 4]


def test_the_report_survives_a_run_killed_before_its_first_episode(tmp_path):
    config = EvalConfig("barrier_shield/IntegratorObstacles-v0", "random", 2, max_steps=20)
    run_evaluation(config, tmp_path, ("raw",))
    (tmp_path / "shielded.jsonl").write_text('{"episode": 0, "seed"')  # killed mid-line
    report = write_reports(tmp_path)
    assert report["runs"] == ["raw"]


def test_a_preset_for_another_env_is_refused_clearly():
    with pytest.raises(ValueError, match="is for MultiAgentIntegrators"):
        make_preset(SingleIntegratorObstacles(), "integrator-agents")
    with pytest.raises(ValueError, match="style"):
        make_preset(SingleIntegratorObstacles(), style="brave")
