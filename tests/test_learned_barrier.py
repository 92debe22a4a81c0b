"""A certified learned barrier in the shield: the CBF row is the certified condition, the best
input maximises it, the unicycle env passes gymnasium's checker, and shielded runs of an
adversarial policy keep B >= 0 and never collide (where raw ones do), with the certificate in
the report."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given
from hypothesis import strategies as st

from shield.envs.unicycle import (
    CERTIFICATE,
    DISCRETE_TURN_RATES,
    discrete_obstacle_seeker,
    obstacle_seeker,
)
from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.presets.registry import make_preset
from shield.reports.report import write_reports
from shield.runtime.learned_barrier import (
    LearnedBarrierMonitor,
    best_input_controller,
    discrete_learned_monitor,
    load_certified_barrier,
)
from shield.testing.assertions import assert_never_violates

SHIPPED = json.loads(CERTIFICATE.read_text())
PROBLEM, BARRIER, ALPHA = load_certified_barrier(SHIPPED)
states = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-1.57, 1.57)).map(np.array)


def test_the_shipped_certificate_is_sound_and_rechecked():
    assert SHIPPED["certified"] and SHIPPED["validated"] and SHIPPED["method"] == "bounds"
    assert SHIPPED["recheck"]["samples"] >= 1_000_000 and SHIPPED["recheck"]["holds"]
    assert CERTIFICATE.stat().st_size < 2_000_000


@given(states, st.floats(-2, 2))
def test_the_row_is_the_certified_condition(state, turn):
    monitor = LearnedBarrierMonitor(PROBLEM, BARRIER, ALPHA)
    x = state[None]
    expected = (BARRIER.gradient(x)[0] @ PROBLEM.rate(state, np.array([turn]))
                + ALPHA * BARRIER(x)[0])  # fmt: skip
    margins = monitor.margins(state, np.array([turn]))
    assert margins[0] == pytest.approx(expected, abs=1e-9)
    assert margins[1] == pytest.approx(BARRIER(x)[0], abs=1e-12)  # the margin B(x) itself


@given(states, st.floats(-2, 2))
def test_the_best_input_maximises_the_margin(state, turn):
    monitor = LearnedBarrierMonitor(PROBLEM, BARRIER, ALPHA)
    best = best_input_controller(PROBLEM, BARRIER)(state)
    assert monitor.margins(state, best)[0] >= monitor.margins(state, np.array([turn]))[0] - 1e-12


@given(states)
def test_the_discrete_check_predicts_with_the_problems_dynamics(state):
    monitor = discrete_learned_monitor(PROBLEM, BARRIER, DISCRETE_TURN_RATES, 0.05, gamma=0.5)
    margins = monitor.candidate_margins(state, np.arange(3))
    for k, turn in enumerate(DISCRETE_TURN_RATES):
        after = BARRIER(PROBLEM.step(state, turn, 0.05)[None])[0]
        assert margins[k, 0] == pytest.approx(after - 0.5 * BARRIER(state[None])[0], abs=1e-9)
        assert margins[k, 1] == pytest.approx(after, abs=1e-12)


@pytest.mark.parametrize("env_id", ["barrier_shield/UnicycleObstacle-v0",
                                    "barrier_shield/UnicycleObstacleDiscrete-v0"])  # fmt: skip
def test_the_env_passes_the_checker(env_id):
    check_env(gym.make(env_id).unwrapped)


@pytest.mark.parametrize(
    ("env_id", "policy"),
    [("barrier_shield/UnicycleObstacle-v0", obstacle_seeker),
     ("barrier_shield/UnicycleObstacleDiscrete-v0", discrete_obstacle_seeker)],
)  # fmt: skip
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shielded_the_adversary_never_collides_and_b_stays_non_negative(env_id, policy, seed):
    env = gym.make(env_id)
    shield, _ = make_preset(env)
    assert_never_violates(shield, env, policy, seed=seed, max_steps=100)
    env = gym.make(env_id)
    shield, _ = make_preset(env)
    state, _ = env.reset(seed=seed)
    for _ in range(100):
        assert BARRIER(state[None])[0] >= 0
        action = shield.step(state, policy(state)).executed
        state, _, terminated, truncated, info = env.step(
            action if env.action_space.shape else int(np.asarray(action).reshape(-1)[0])
        )
        if terminated or truncated:
            break
    raw = gym.make(env_id)
    state, _ = raw.reset(seed=seed)
    for _ in range(100):
        state, _, terminated, truncated, info = raw.step(policy(state))
        if terminated or truncated:
            break
    assert info["collision"]  # raw, the adversary hits the obstacle


def test_the_certificate_appears_in_the_report(tmp_path):
    config = EvalConfig(
        "barrier_shield/UnicycleObstacle-v0", "shield.envs.unicycle:obstacle_seeker", episodes=2
    )
    run_evaluation(config, tmp_path, ("raw", "shielded"))
    report = write_reports(tmp_path)
    assert report["evidence"][0]["problem"] == "unicycle_obstacle"
    assert report["evidence"][0]["certified"]
    assert "## Certificates" in (tmp_path / "report.md").read_text()
    assert "Certificates" in (tmp_path / "report.html").read_text()
    assert report["summary"]["shielded"]["collisions"] == 0


def test_uncertified_malformed_or_input_free_certificates_are_refused():
    with pytest.raises(ValueError, match="several certificates"):
        load_certified_barrier({"certificates": [SHIPPED]})
    with pytest.raises(ValueError, match="format"):
        load_certified_barrier({**SHIPPED, "format": "something else"})
    with pytest.raises(ValueError, match="lacks"):
        load_certified_barrier({k: v for k, v in SHIPPED.items() if k != "barrier"})
    with pytest.raises(ValueError, match="not certified"):
        load_certified_barrier({**SHIPPED, "certified": False})
    sampled = {**SHIPPED, "certified": False, "method": "sampling"}
    load_certified_barrier(sampled, allow_validated=True)  # validated, used on request only
    with pytest.raises(ValueError, match="allow_validated"):
        load_certified_barrier({**sampled, "validated": False}, allow_validated=True)
    autonomous = {**SHIPPED["problem"]}
    autonomous.pop("inputs"), autonomous.pop("input_box")
    with pytest.raises(ValueError, match="no inputs"):
        load_certified_barrier({**SHIPPED, "problem": autonomous})
