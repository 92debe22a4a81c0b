"""RSS and the certified pair barrier as one monitor (``highway-learned``, ``-instead``): the one
compiled call gives the numpy margins and the two monitors' margins exactly; ``instead`` keeps
RSS's overlap check ahead, ``rss_behind`` and ``road`` and puts the pair barrier in place of
``rss_ahead``; the preset builds, its safety controller is judged by the same margins, an action
its monitors reject is never executed, and it drives highway-fast-v0."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from _highway_scenes import scenes
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.rule_based import aggressive_driver
from shield.highway import kernel_call
from shield.highway.adapter import HighwayAdapter
from shield.highway.learned_monitor import HighwayLearnedMonitor
from shield.highway.monitor import BRAKE_CANDIDATE, PEDAL_CANDIDATES, HighwayRSSMonitor
from shield.presets.registry import PRESETS, make_preset
from shield.runtime.meta_controller import Mode
from shield.runtime.wrapper import ShieldWrapper

compiled_only = pytest.mark.skipif(
    kernel_call.compiled_margins is None,
    reason="the compiled kernel was not built (no C compiler at install)",
)
CANDIDATES = np.array([*range(5), BRAKE_CANDIDATE, *PEDAL_CANDIDATES])


@pytest.fixture(scope="module")
def instead():
    """The ``highway-learned-instead`` shield on highway-fast-v0 (the certificate re-proven
    once for the module)."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    return make_preset(env, "highway-learned-instead")[0]


@pytest.fixture(scope="module")
def beside(instead) -> HighwayLearnedMonitor:
    """The ``beside`` monitor on the same RSS and pair barrier monitors."""
    monitor = instead.monitors[0]
    return HighwayLearnedMonitor(monitor.rss_monitor, monitor.pair, "beside")


@compiled_only
@given(scenes(), st.booleans())
def test_the_one_compiled_call_gives_the_numpy_margins(instead, beside, state, replace):
    monitor = instead.monitors[0] if replace else beside
    np.testing.assert_allclose(
        monitor.candidate_margins(state, CANDIDATES),
        monitor._margins_python(state, CANDIDATES),
        rtol=1e-9,
        atol=1e-9,
    )


@compiled_only
@given(scenes())
def test_beside_is_the_two_monitors_side_by_side_exactly(beside, state):
    apart = np.hstack([beside.rss_monitor.candidate_margins(state, CANDIDATES),
                       beside.pair.candidate_margins(state, CANDIDATES)])  # fmt: skip
    np.testing.assert_array_equal(beside.candidate_margins(state, CANDIDATES), apart)


@given(scenes())
def test_instead_replaces_rss_ahead_and_keeps_its_overlap_check_and_the_rest(
    instead, beside, state
):
    monitor = instead.monitors[0]
    replaced = dict(zip(monitor.names, monitor.candidate_margins(state, CANDIDATES).T, strict=True))
    kept = dict(zip(beside.names, beside.candidate_margins(state, CANDIDATES).T, strict=True))
    for name in ("pair_barrier", "rss_behind", "road"):
        np.testing.assert_array_equal(replaced[name], kept[name])
    # rss_ahead is the least of the overlap check and RSS's rule: never above boxes_ahead
    assert (replaced["boxes_ahead"] >= kept["rss_ahead"]).all()


def test_the_preset_names_its_margins_and_judges_its_safety_controller_by_them(instead):
    assert "highway-learned-instead" in PRESETS
    assert instead.names == ("pair_barrier", "boxes_ahead", "rss_behind", "road")
    assert instead.evidence[0]["problem"] == "following_pair" and instead.evidence[0]["certified"]
    state = np.array([0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0,
                      0.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0,
                      30.0, 0.0, 20.0, 0.0, 0.0, 5.0, 2.0, 0.0])  # fmt: skip
    braking = instead.safety_controller.maneuver_margins(state)
    expected = instead.monitors[0].candidate_margins(state, np.array([BRAKE_CANDIDATE]))[0]
    np.testing.assert_array_equal(braking, expected)


@given(scenes(), st.integers(0, 4))
def test_an_action_the_instead_monitors_reject_is_never_executed(instead, state, proposal):
    instead.reset()
    decision = instead.step(state, proposal)
    if decision.mode is Mode.AC:
        margins = instead.monitors[0].margins(state, decision.executed)
        assert (margins >= 0).all()
        assert decision.executed_margins == dict(zip(instead.names, margins.tolist(), strict=True))
    else:  # the safety controller's pedal or braking, judged by the same margins
        executed = np.array(list(decision.executed_margins.values()))
        braking = instead.monitors[0].braking_margins(state)
        if (instead.monitors[0].pedal_margins(state) >= 0).all(axis=1).any():
            assert (executed >= 0).all()  # a pedal that keeps every margin drives
        elif not np.array_equal(executed, braking):  # else braking, or a pedal keeping more
            assert (executed >= 0).sum() > (braking >= 0).sum()


def test_the_preset_drives_an_aggressive_policy_on_highway_fast(instead):
    env = gym.make("highway-fast-v0")
    wrapped = ShieldWrapper(env, instead, HighwayAdapter(instead.safety_controller))
    observation, _ = wrapped.reset(seed=4)
    for _ in range(8):
        observation, _, terminated, truncated, info = wrapped.step(aggressive_driver(observation))
        assert not info["crashed"]
        decision = info["shield"]
        assert decision.mode is Mode.SC or min(decision.executed_margins.values()) >= 0
        if terminated or truncated:
            break


def test_misuse_is_refused_with_what_to_do(beside):
    with pytest.raises(ValueError, match=r"'beside'.*'instead'"):
        HighwayLearnedMonitor(beside.rss_monitor, beside.pair, "replace")
    with pytest.raises(ValueError, match="same RSS monitor"):
        HighwayLearnedMonitor(HighwayRSSMonitor(beside.rss_monitor.action_names), beside.pair)


STATE = np.array([0.2, 1.0, 4.0, 1, 1, 25.0, 0, 20.0, 30.0, 3, 0,
                  0.0, 0.0, 25.0, 0.0, 0.0, 5.0, 2.0, 0.0])  # fmt: skip


def plan(beside, columns, steps=(0.2, 1.0), candidates=5) -> np.ndarray:
    """A kernel plan for the first ``candidates`` meta-actions (kernel_call's layout)."""
    kinds = beside.rss_monitor._kinds(np.arange(candidates))
    return np.concatenate([steps, [candidates], columns, kinds, beside.pair.kernel_parameters(0.2)])


@compiled_only
@pytest.mark.parametrize(
    "columns, match",
    [([0, 0, 1, 2, 3], "distinct"), ([0, 1, 2, 4, -1], "0 .. width"), ([-1] * 5, "at least one"),
     ([0.5, 1, 2, 3, 4], "distinct")],
)  # fmt: skip
def test_the_kernel_refuses_malformed_columns(beside, columns, match):
    with pytest.raises(ValueError, match=match):
        kernel_call.compiled_margins(STATE, plan(beside, columns), np.empty((5, 4)))


@compiled_only
def test_the_kernel_refuses_a_malformed_plan_or_output(beside):
    good = plan(beside, [0, 1, 2, -1, 3])
    for bad, match in [(good[:6], "starts with"), (good[:-1], "network"),
                       (plan(beside, [0, 1, 2, -1, -1]), "without pair_barrier"),
                       (np.concatenate([good[:2], [65], good[3:]]), "N <= 64")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            kernel_call.compiled_margins(STATE, bad, np.empty((5, 4)))
    table = 2 + 1 + 5 + 5 + len(beside.rss_monitor._rss(0.2)[3]) + len(beside.pair._pair_vector)
    no_cells = good.copy()
    no_cells[table] = 0  # the bound table's cell count along the gap
    with pytest.raises(ValueError, match="bound table"):
        kernel_call.compiled_margins(STATE, no_cells, np.empty((5, 4)))
    with pytest.raises(ValueError, match="out needs"):
        kernel_call.compiled_margins(STATE, good, np.empty((5, 3)))
    with pytest.raises(TypeError, match="3 arguments"):
        kernel_call.compiled_margins(STATE, good)


@compiled_only
def test_the_kernel_declines_a_plan_for_other_steps_or_a_state_it_cannot_read(beside):
    out = np.full((5, 4), 7.0)
    assert kernel_call.compiled_margins(STATE, plan(beside, [0, 1, 2, -1, 3]), out)
    assert not (out == 7.0).any()
    out[:] = 7.0
    declined = [(STATE, (0.1, 1.0)), (STATE, (0.2, 2.0)), (STATE.astype(np.float32), (0.2, 1.0)),
                (np.repeat(STATE, 2)[::2], (0.2, 1.0))]  # fmt: skip
    for state, steps in declined:
        assert not kernel_call.compiled_margins(state, plan(beside, [0, 1, 2, -1, 3], steps), out)
    assert (out == 7.0).all()
    # the monitor plans again for the state's steps, or converts the state, and answers the same
    slower = STATE.copy()
    slower[0] = 0.1  # another simulation step: another plan
    for state in (STATE, STATE.astype(np.float32), np.repeat(STATE, 2)[::2], slower, STATE):
        reference = beside._margins_python(np.asarray(state, dtype=float), np.arange(5))
        np.testing.assert_allclose(beside.candidate_margins(state, np.arange(5)), reference,
                                   rtol=1e-9, atol=1e-9)  # fmt: skip
