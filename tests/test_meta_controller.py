"""The meta-controller's switching rule, as properties over generated margin sequences."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shield.runtime.meta_controller import MetaController, Mode, SwitchEvent, SwitchingConfig

margin = st.one_of(st.floats(-5, 5), st.just(math.nan))
step = st.tuples(
    st.dictionaries(st.sampled_from(["gap", "lane", "speed"]), margin, min_size=1),
    st.sampled_from([True, True, True, False]),  # a safe correction exists (mostly)
    st.sampled_from([False, False, False, False, True]),  # the step had a fault (rarely)
)
configs = st.builds(
    lambda s, band, dwell: SwitchingConfig(s, s + band, dwell),
    st.floats(-1, 1),
    st.floats(0, 2),
    st.integers(1, 6),
)


def lowest(margins):
    return min(-math.inf if v != v else v for v in margins.values())


def calm(config, margins, feasible, fault):
    return feasible and not fault and lowest(margins) >= config.recovery_threshold


@given(config=configs, steps=st.lists(step, min_size=1, max_size=60))
def test_the_ac_never_drives_an_unsafe_step(config, steps):
    controller = MetaController(config)
    for margins, feasible, fault in steps:
        before = controller.mode
        decision = controller.decide(margins, feasible, fault)
        unsafe = fault or not feasible or lowest(margins) < config.switch_threshold
        if before is Mode.AC and unsafe:
            assert decision.mode is Mode.SC and decision.event is SwitchEvent.FSC
            assert decision.reason
        if unsafe:
            assert decision.mode is Mode.SC  # in SC, an unsafe step never returns control


@given(config=configs, steps=st.lists(step, min_size=1, max_size=80))
def test_control_returns_only_after_the_dwell_time(config, steps):
    controller = MetaController(config)
    streak = 0
    for margins, feasible, fault in steps:
        before = controller.mode
        decision = controller.decide(margins, feasible, fault)
        streak = streak + 1 if (before is Mode.SC and calm(config, margins, feasible, fault)) else 0
        if decision.event is SwitchEvent.RSC:
            assert before is Mode.SC and streak >= config.dwell_steps
            streak = 0
        elif before is Mode.SC:
            assert decision.mode is Mode.SC
            assert streak < config.dwell_steps
            assert decision.calm_steps == streak


@given(config=configs, steps=st.lists(step, min_size=1, max_size=80))
def test_no_chatter_between_switches(config, steps):
    controller = MetaController(config)
    events = []
    for t, (margins, feasible, fault) in enumerate(steps):
        decision = controller.decide(margins, feasible, fault)
        if decision.event is not None:
            events.append((t, decision.event))
    for (t0, e0), (t1, e1) in itertools.pairwise(events):
        assert e0 is not e1  # FSC and RSC alternate
        if e0 is SwitchEvent.FSC:
            assert t1 - t0 >= config.dwell_steps


def test_reset_hands_control_back_to_the_ac():
    controller = MetaController(SwitchingConfig(0.0, 1.0, 3))
    assert controller.decide({"gap": -1.0}).event is SwitchEvent.FSC
    controller.reset()
    assert controller.mode is Mode.AC
    assert controller.decide({"gap": 0.5}).mode is Mode.AC


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(switch_threshold=1.0, recovery_threshold=0.5), "at least"),
        (dict(dwell_steps=0), "positive integer"),
        (dict(switch_threshold=math.nan), "finite"),
    ],
)
def test_bad_switching_configuration_is_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SwitchingConfig(**kwargs)
