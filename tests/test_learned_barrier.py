"""A certified learned barrier in the shield: the CBF row is the certified condition, the best
input maximises it, the unicycle env passes gymnasium's checker, and shielded runs of an
adversarial policy keep B >= 0, never collide (where raw ones do) and stay in the domain, where
the certificate proves {B >= 0} lies, until the time limit; the certificate is in the report."""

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
    DISCRETE_ACTIONS,
    discrete_obstacle_seeker,
    nearest_discrete_action,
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
states = st.tuples(st.floats(-2, 2), st.floats(-2.5, 2.5), st.floats(-1.57, 1.57)).map(np.array)
inputs = st.tuples(st.floats(-2, 2), st.floats(0, 1)).map(np.array)  # turn rate, speed


def test_the_shipped_certificate_is_sound_and_rechecked():
    assert SHIPPED["certified"] and SHIPPED["validated"] and SHIPPED["method"] == "bounds"
    assert SHIPPED["recheck"]["samples"] >= 1_000_000 and SHIPPED["recheck"]["holds"]
    assert SHIPPED["conditions"]["inside_domain"]["status"] == "proven"
    assert CERTIFICATE.stat().st_size < 2_000_000
    load_certified_barrier(SHIPPED, require_invariant=True)


@given(states, inputs)
def test_the_row_is_the_certified_condition(state, action):
    monitor = LearnedBarrierMonitor(PROBLEM, BARRIER, ALPHA)
    x = state[None]
    expected = BARRIER.gradient(x)[0] @ PROBLEM.rate(state, action) + ALPHA * BARRIER(x)[0]
    margins = monitor.margins(state, action)
    assert margins[0] == pytest.approx(expected, abs=1e-9)
    assert margins[1] == pytest.approx(BARRIER(x)[0], abs=1e-12)  # the margin B(x) itself


@given(states, inputs)
def test_the_best_input_maximises_the_margin(state, action):
    monitor = LearnedBarrierMonitor(PROBLEM, BARRIER, ALPHA)
    best = best_input_controller(PROBLEM, BARRIER)(state)
    assert monitor.margins(state, best)[0] >= monitor.margins(state, action)[0] - 1e-12


@given(states)
def test_standing_still_keeps_b_in_the_discrete_check(state):
    monitor = discrete_learned_monitor(PROBLEM, BARRIER, DISCRETE_ACTIONS, 0.05, gamma=0.5)
    stop = int(np.flatnonzero((DISCRETE_ACTIONS == 0.0).all(axis=1))[0])
    margins = monitor.candidate_margins(state, np.arange(len(DISCRETE_ACTIONS)))
    if BARRIER(state[None])[0] >= 0:  # standing still, B(x+) = B(x) >= (1 - gamma) B(x)
        assert margins[stop, 0] >= 0 and margins[stop, 1] >= 0


@given(inputs)
def test_the_nearest_discrete_action_is_one_of_the_grid(action):
    k = nearest_discrete_action(action)
    gaps = np.abs(DISCRETE_ACTIONS - action) / np.ptp(DISCRETE_ACTIONS, axis=0)
    assert np.square(gaps[k]).sum() == pytest.approx(np.square(gaps).sum(axis=1).min())


@given(states)
def test_the_discrete_check_predicts_with_the_problems_dynamics(state):
    monitor = discrete_learned_monitor(PROBLEM, BARRIER, DISCRETE_ACTIONS, 0.05, gamma=0.5)
    margins = monitor.candidate_margins(state, np.arange(len(DISCRETE_ACTIONS)))
    for k, action in enumerate(DISCRETE_ACTIONS):
        after = BARRIER(PROBLEM.step(state, action, 0.05)[None])[0]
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
    # the episode ends at the time limit: the shielded vehicle neither leaves the domain (where
    # the guarantee would end) nor hits the obstacle
    assert truncated and not terminated and not info["left_domain"]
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
