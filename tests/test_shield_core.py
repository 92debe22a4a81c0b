"""The shield's step: every style keeps its promises, and no fault lets the proposal through."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from shield.runtime.core import Shield
from shield.runtime.decision import ShieldFault
from shield.runtime.meta_controller import MetaController, Mode, SwitchingConfig
from shield.runtime.monitors import BarrierMonitor
from verifiers import FilterConfig, SafetyFilter
from verifiers.systems import CircularObstacle, obstacle_barriers, unicycle_system

SYSTEM = unicycle_system()
LOW, HIGH = np.array([-2.0, -3.0]), np.array([2.0, 3.0])
MONITOR = BarrierMonitor(
    SafetyFilter(
        SYSTEM,
        obstacle_barriers(SYSTEM, [CircularObstacle(1.0, 0.0, 0.5), CircularObstacle(0, 2, 0.4)]),
        FilterConfig(n_inputs=2, lower=LOW, upper=HIGH),
    )
)


def brake(state):
    """The safety controller: full braking, no turning."""
    return np.array([-2.0 * np.sign(state[3]), 0.0])


def make(style, **kwargs):
    return Shield([MONITOR], brake, LOW, HIGH, style=style, **kwargs)


states = st.tuples(
    st.floats(-3, 3), st.floats(-3, 3), st.floats(-np.pi, np.pi), st.floats(-1.5, 1.5)
).map(np.array)
actions = st.tuples(st.floats(-2, 2), st.floats(-3, 3)).map(np.array)
bad_actions = st.sampled_from(
    [np.array([np.nan, 0.0]), np.array([np.inf, 0.0]), np.zeros(3), np.array([5.0, 0.0]), "x"]
)


@pytest.mark.parametrize("style", ["filter", "switch", "hybrid"])
@given(state=states, proposed=actions | bad_actions)
def test_the_executed_action_is_always_finite_and_within_bounds(style, state, proposed):
    decision = make(style).step(state, proposed)
    assert np.isfinite(decision.executed).all()
    assert (decision.executed >= LOW).all() and (decision.executed <= HIGH).all()
    if decision.fault:
        assert decision.mode is Mode.SC
        np.testing.assert_array_equal(decision.executed, brake(state))


@given(state=states, proposed=actions)
def test_filter_style_executes_a_safe_correction_or_the_safety_controller(state, proposed):
    decision = make("filter").step(state, proposed)
    if decision.mode is Mode.AC:
        assert decision.solver_status == "optimal"
        assert min(decision.executed_margins.values()) >= -1e-7
        if min(decision.margins.values()) >= 0:
            np.testing.assert_array_equal(decision.executed, proposed)
    else:
        assert decision.solver_status == "infeasible"
        np.testing.assert_array_equal(decision.executed, brake(state))


@given(state=states, proposed=actions)
def test_switch_style_passes_the_proposal_untouched_while_the_ac_drives(state, proposed):
    shield = make("switch")
    decision = shield.step(state, proposed)
    if decision.mode is Mode.AC:
        assert decision.executed is decision.proposed or np.array_equal(decision.executed, proposed)
        assert min(decision.margins.values()) >= shield.switching.config.switch_threshold
        assert not decision.intervened


def test_hybrid_switches_to_sc_when_no_correction_exists_and_back_after_the_dwell():
    shield = make("hybrid", switching=MetaController(SwitchingConfig(0.0, 0.0, 2)))
    # heading straight at the obstacle at speed, 0.1 m from its edge: no input can avoid it
    doomed = np.array([0.4 - 0.1, 0.0, 0.0, 1.5])
    decision = shield.step(doomed, np.array([2.0, 0.0]))
    assert decision.mode is Mode.SC and decision.event is not None
    assert decision.solver_status == "infeasible" and decision.reason
    far = np.array([-2.5, 0.0, np.pi, 0.5])  # driving away
    assert shield.step(far, np.array([0.0, 0.0])).mode is Mode.SC  # dwell 1 of 2
    back = shield.step(far, np.array([0.0, 0.0]))
    assert back.mode is Mode.AC and back.event is not None


def test_faults_are_recorded_or_raised_with_strict():
    decision = make("hybrid").step(np.array([np.nan, 0, 0, 0]), np.zeros(2))
    assert decision.fault == "the state contains NaN or inf" and decision.mode is Mode.SC
    with pytest.raises(ShieldFault, match="NaN"):
        make("hybrid", strict=True).step(np.zeros(4), np.array([np.nan, 0.0]))


def test_a_failing_safety_controller_uses_the_emergency_action_or_stops_the_run():
    def broken(state):
        raise RuntimeError("sensor lost")

    shield = Shield([MONITOR], broken, LOW, HIGH, emergency_action=np.array([-2.0, 0.0]))
    decision = shield.step(np.zeros(4), np.array([np.nan, 0.0]))
    assert "sensor lost" in decision.fault
    np.testing.assert_array_equal(decision.executed, [-2.0, 0.0])
    with pytest.raises(ShieldFault, match="safety controller failed"):
        Shield([MONITOR], broken, LOW, HIGH).step(np.zeros(4), np.array([np.nan, 0.0]))


def test_decisions_flatten_to_json_friendly_dicts():
    import json

    record = make("hybrid").step(np.array([-2.0, 0.0, 0.0, 1.0]), np.array([1.0, 0.0])).as_dict()
    assert set(record) >= {"mode", "event", "proposed", "executed", "margins", "fault"}
    json.dumps(record)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [(dict(style="panic"), "style"), (dict(action_low=np.array([3.0, 0.0])), "low <= high")],
)
def test_bad_shield_configuration_is_rejected(kwargs, message):
    arguments = dict(monitors=[MONITOR], safety_controller=brake, action_low=LOW, action_high=HIGH)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        Shield(**arguments)


def test_an_assessment_over_its_time_budget_is_a_fault_and_the_sc_acts():
    slow_rows = MONITOR.rows

    class SlowMonitor:
        names = MONITOR.names

        def rows(self, state):
            import time

            time.sleep(0.003)
            return slow_rows(state)

    shield = Shield([SlowMonitor()], brake, LOW, HIGH, time_budget_s=0.001)
    decision = shield.step(np.array([-2.0, 0.0, 0.0, 1.0]), np.array([1.0, 0.0]))
    assert "over its budget" in decision.fault and decision.mode is Mode.SC
    np.testing.assert_array_equal(decision.executed, brake(np.array([0, 0, 0, 1.0])))
    with pytest.raises(ValueError, match="time_budget_s"):
        Shield([MONITOR], brake, LOW, HIGH, time_budget_s=0)


class FaultyMonitor:
    """The real monitor, made to fail one way."""

    names = MONITOR.names

    def __init__(self, kind):
        self.kind = kind

    def rows(self, state):
        A, b = MONITOR.rows(state)
        if self.kind == "raises":
            raise RuntimeError("lidar lost")
        if self.kind == "nan_rows":
            return A * np.nan, b
        return A, b


@pytest.mark.parametrize(
    ("kind", "style", "message"),
    [
        ("raises", "hybrid", "lidar lost"),
        ("raises", "switch", "lidar lost"),
        ("nan_rows", "filter", "rows contain NaN"),
        ("solver_raises", "hybrid", "the filter failed: MemoryError"),
    ],
)
def test_every_monitor_and_filter_fault_lets_the_sc_act_and_the_loop_go_on(kind, style, message):
    def crash(*args):
        raise MemoryError("solver workspace")

    def make(**kwargs):
        shield = Shield([FaultyMonitor(kind)], brake, LOW, HIGH, style=style, **kwargs)
        if kind == "solver_raises":
            shield.qp.solve = crash
        return shield

    shield = make()
    state = np.array([-1.0, 0.0, 0.0, 1.0])
    for _ in range(5):
        decision = shield.step(state, np.array([2.0, 0.0]))
        assert message in decision.fault and decision.mode is Mode.SC
        np.testing.assert_array_equal(decision.executed, brake(state))
        state = SYSTEM.step(state, decision.executed, 0.05)
    with pytest.raises(ShieldFault):
        make(strict=True).step(state, np.array([2.0, 0.0]))


# Margins of round-off size, and the hand-back from the safety controller's resting state: the
# README's setting, a point p' = u (|u_i| <= 1) by a disc of radius 0.5 at the origin, with
# h = |p|^2 - 0.25 and alpha(h) = h, so the row is -2p·u <= h; the SC stops (h stays constant).
def _disc_monitor():
    import casadi as ca

    from verifiers import ControlAffineSystem, HighOrderCBF

    x = ca.SX.sym("x", 2)
    system = ControlAffineSystem.from_casadi(x, ca.SX.zeros(2, 1), ca.SX.eye(2), "integrator")
    disc = HighOrderCBF(system, lambda p: p[0] ** 2 + p[1] ** 2 - 0.25, 1.0, name="disc")
    return BarrierMonitor(SafetyFilter(system, [disc]))


DISC = _disc_monitor()


def _disc_shield(style, **kwargs):
    return Shield([DISC], lambda p: np.zeros(2), -np.ones(2), np.ones(2), style, **kwargs)


def _by_the_disc(angle, gap, along, margin):
    """A state ``gap`` m outside the disc, and the proposal with that margin (m/s), moving
    ``along`` m/s tangentially."""
    normal = np.array([np.cos(angle), np.sin(angle)])
    state = (0.5 + gap) * normal
    h = state @ state - 0.25
    towards = (margin - h) / (2 * (0.5 + gap))  # the margin h + 2 p·u, solved along the normal
    return state, towards * normal + along * np.array([-normal[1], normal[0]])


near_the_disc = dict(
    angle=st.floats(-np.pi, np.pi), gap=st.floats(0, 0.05), along=st.floats(-0.5, 0.5)
)


@pytest.mark.parametrize("style", ["switch", "hybrid"])
@given(**near_the_disc, fraction=st.floats(-0.99, 0.99))
def test_margins_of_round_off_size_never_hand_over(style, angle, gap, along, fraction):
    shield = _disc_shield(style)
    state, _ = _by_the_disc(angle, gap, along, 0.0)
    tolerance = shield.qp.config.row_tolerances(shield.monitors[0].rows(state)[1])[0]
    state, proposal = _by_the_disc(angle, gap, along, fraction * tolerance)
    decision = shield.step(state, proposal)
    assert abs(decision.margins["disc"]) < tolerance
    assert decision.mode is Mode.AC and decision.event is None, decision.reason
    # and a violation beyond the tolerance still hands over in simplex style
    _, unsafe = _by_the_disc(angle, gap, along, -2 * tolerance)
    if style == "switch":
        assert shield.step(state, unsafe).event is not None


@given(**near_the_disc, push=st.floats(0.1, 0.9), dwell=st.none() | st.integers(1, 6))
def test_the_hand_back_is_reached_from_the_safety_controllers_resting_state(
    angle, gap, along, push, dwell
):
    switching = None if dwell is None else MetaController(SwitchingConfig(0.0, 0.0, dwell))
    shield = _disc_shield("hybrid", switching=switching)
    dwell = shield.switching.config.dwell_steps
    state, _ = _by_the_disc(angle, gap, along, 0.0)
    _, proposal = _by_the_disc(angle, gap, along, -push)  # the policy keeps pushing at the disc
    assert shield.step(state, np.array([np.nan, 0.0])).event is not None  # a fault: the SC stops
    modes = []
    for _ in range(dwell + 1):
        decision = shield.step(state, proposal)
        modes.append(decision.mode)
        state = state + 0.1 * decision.executed  # at rest while the SC drives
    assert modes == [Mode.SC] * (dwell - 1) + [Mode.AC] * 2, decision.reason
    assert min(decision.executed_margins.values()) >= -1e-8  # the policy drives, corrected


def test_a_hybrid_hand_back_the_correction_can_never_meet_is_refused():
    with pytest.raises(ValueError, match="recovery_threshold"):
        _disc_shield("hybrid", switching=MetaController(SwitchingConfig(0.0, 0.5, 10)))


def test_the_compiled_nan_test_is_built_where_ci_runs_and_agrees_with_numpy():
    import os

    from shield.runtime import core

    if core._compiled_all_finite is None:
        if os.environ.get("CI"):
            pytest.fail("the shield's compiled NaN test was not built: the C extension failed")
        pytest.skip("the shield's compiled NaN test is not built here (no C compiler at install)")
    rng = np.random.default_rng(0)
    for scale in (1.0, 1e150, 1e160):
        values = rng.normal(size=(3, 40)) * scale
        for poison in (None, np.nan, np.inf, -np.inf):
            array = values.copy()
            if poison is not None:
                array[1, 8] = poison
            with np.errstate(over="ignore"):  # the sum of squares of 1e160s overflows
                expected = bool(np.isfinite(array.ravel().dot(array.ravel())))
                assert core.all_finite(array[:, ::2]) is expected  # a strided view: numpy's path
            assert core._compiled_all_finite(array) is expected
    # not a C-contiguous float64 buffer: no answer, numpy's path decides
    for other in (np.ones(4, dtype=np.float32), np.ones((4, 4))[:, 0], [1.0, 2.0]):
        assert core._compiled_all_finite(other) is None
    assert core.all_finite(np.ones((4, 4))[:, 0]) and not core.all_finite(np.array([np.nan]))
