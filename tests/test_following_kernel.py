"""The following pair's viability kernel: the closed-form least gap against simulation (both
braking hardest), no ego behaviour doing better than braking hardest, no behaviour of the other
doing worse than its hardest braking, and RSS's safe distance inside the kernel; and the pair
barrier problem's dynamics and the facts its faces and sets rest on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.problems.following import (
    D_MAX,
    EGO_BRAKE,
    GAP_MIN,
    OTHER_BRAKE,
    V_MAX,
    V_REST,
    following_pair,
    gap_while_braking,
    least_gap,
)
from verifiers.rss.distances import safe_distance_same_direction
from verifiers.rss.parameters import RSSParameters

DT = 1e-3  # s, the simulation's step
SPEED_CAP = 40.0  # m/s, the fastest speed drawn

gaps = st.floats(0.0, 150.0)
speeds = st.floats(0.0, SPEED_CAP)
brakes = st.floats(1.0, 10.0)


def simulate(d, v_e, v_o, ego_accels, other_accels, steps):
    """The gaps after every step, each vehicle's acceleration (m/s^2, negative braking) held
    for its step and its speed kept >= 0 (a vehicle that stops stands): exact kinematics."""
    gap, result = d, [d]
    for k in range(steps):
        travel = []
        for v, a in ((v_e, ego_accels[k]), (v_o, other_accels[k])):
            moving = DT if a >= 0 else min(DT, v / -a)  # a braking vehicle may stop in the step
            travel.append(v * moving + 0.5 * a * moving**2)
        v_e, v_o = (max(0.0, v + a * DT) for v, a in ((v_e, ego_accels[k]), (v_o, other_accels[k])))
        gap += travel[1] - travel[0]
        result.append(gap)
    return np.array(result)


def steps_to_stop(v_e, v_o, ego_brake, other_brake):
    return int(max(v_e / ego_brake, v_o / other_brake) / DT) + 2


@given(gaps, speeds, speeds, brakes, brakes)
def test_the_least_gap_is_the_simulated_one_with_both_braking_hardest(d, v_e, v_o, b_e, b_o):
    steps = steps_to_stop(v_e, v_o, b_e, b_o)
    simulated = simulate(d, v_e, v_o, [-b_e] * steps, [-b_o] * steps, steps).min()
    closed = float(least_gap(d, v_e, v_o, b_e, b_o))
    # the simulation samples the gap every DT, whose rate is at most SPEED_CAP
    assert simulated - SPEED_CAP * DT <= closed <= simulated + 1e-9


@given(gaps, speeds, speeds, brakes, brakes, st.integers(0, 2**32 - 1))
def test_no_ego_behaviour_keeps_a_larger_gap_than_braking_hardest(d, v_e, v_o, b_e, b_o, seed):
    steps = steps_to_stop(v_e, v_o, b_e, b_o)
    rng = np.random.default_rng(seed)
    switches = np.sort(rng.integers(0, steps, size=4))  # a piecewise-constant acceleration
    levels = rng.uniform(-b_e, 3.5, size=5)
    ego = levels[np.searchsorted(switches, np.arange(steps), side="right")]
    simulated = simulate(d, v_e, v_o, ego, [-b_o] * steps, steps).min()
    assert simulated <= float(least_gap(d, v_e, v_o, b_e, b_o)) + SPEED_CAP * DT


@given(gaps, speeds, speeds, brakes, brakes, st.integers(0, 2**32 - 1))
def test_no_behaviour_of_the_other_leaves_a_smaller_gap_than_its_hardest_braking(
    d, v_e, v_o, b_e, b_o, seed
):
    steps = steps_to_stop(v_e, v_o, b_e, b_o)
    other = np.random.default_rng(seed).uniform(-b_o, 2.0, size=steps)
    simulated = simulate(d, v_e, v_o, [-b_e] * steps, other, steps).min()
    assert simulated >= float(least_gap(d, v_e, v_o, b_e, b_o)) - 1e-9


@given(speeds, speeds, st.floats(4.0, 10.0), st.floats(4.0, 10.0), st.floats(0.1, 2.0))
def test_rss_safe_distance_lies_inside_the_kernel(v_e, v_o, b_e, b_o, response_time):
    """RSS's follower accelerates for its response time and then brakes at brake_min <= the
    ego's hardest: its safe distance is never short of the kernel's."""
    rear = RSSParameters(response_time=response_time, brake_min=4.0, brake_max=max(4.0, b_e))
    front = RSSParameters(brake_max=b_o)
    d = float(safe_distance_same_direction(v_o, v_e, front, rear))
    assert float(least_gap(d, v_e, v_o, b_e, b_o)) >= -1e-9


def test_the_kernel_by_which_vehicle_stops_first():
    # equal braking, ego faster: the gap shrinks by the speed difference's share until the
    # other stops, then the ego closes in: least gap d + v_o^2/(2b) - v_e^2/(2b)
    assert float(least_gap(30.0, 20.0, 10.0, 8.0, 8.0)) == pytest.approx(30 + 100 / 16 - 400 / 16)
    # the ego brakes harder and is faster: the least gap is where the speeds meet,
    # t* = (20 - 10) / (10 - 2) = 1.25 s, before either stops
    expected = 10.0 + (10 * 1.25 - 1 * 1.25**2) - (20 * 1.25 - 5 * 1.25**2)
    assert float(least_gap(10.0, 20.0, 10.0, 10.0, 2.0)) == pytest.approx(expected)
    # the ego slower, braking at least as hard: the gap never shrinks
    assert float(least_gap(5.0, 10.0, 20.0, 8.0, 8.0)) == 5.0


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="> 0"):
        least_gap(1.0, 1.0, 1.0, 0.0, 8.0)
    with pytest.raises(ValueError, match=">= 0"):
        least_gap(1.0, -1.0, 1.0, 8.0, 8.0)


@given(gaps, speeds, speeds, brakes, st.floats(0.0, 5.0))
def test_when_the_other_brakes_at_least_as_hard_the_least_gap_is_now_or_at_the_end(
    d, v_e, v_o, b_e, harder
):
    """With ``b_o >= b_e`` the speeds never meet while both move, so the least gap is the gap
    now or the gap once both have stopped (what the pair problem's initial set relies on)."""
    b_o = b_e + harder
    final = d + v_o**2 / (2 * b_o) - v_e**2 / (2 * b_e)
    assert float(least_gap(d, v_e, v_o, b_e, b_o)) == pytest.approx(min(d, final), abs=1e-9)


@given(gaps, speeds, speeds, st.floats(0.0, 20.0), st.floats(0.0, 10.0))
def test_a_larger_gap_or_a_faster_other_is_never_less_safe(d, v_e, v_o, more_gap, faster):
    """The monotonicity that the pair problem's inside face (d = D_MAX) and its closed face at
    the other's top speed rest on."""
    base = float(least_gap(d, v_e, v_o, EGO_BRAKE, OTHER_BRAKE))
    assert float(least_gap(d + more_gap, v_e, v_o, EGO_BRAKE, OTHER_BRAKE)) >= base - 1e-9
    assert float(least_gap(d, v_e, v_o + faster, EGO_BRAKE, OTHER_BRAKE)) >= base - 1e-9


@given(st.floats(GAP_MIN, 150.0), st.floats(0.0, V_REST), speeds)
def test_an_ego_slower_than_the_handover_speed_stops_without_touching(d, v_e, v_o):
    """The pair problem's handover face: from a gap of at least GAP_MIN, an ego at most V_REST
    fast, braking, keeps a positive gap against every braking of the other."""
    assert V_REST**2 / (2 * EGO_BRAKE) < GAP_MIN
    assert float(least_gap(d, v_e, v_o, EGO_BRAKE, OTHER_BRAKE)) > 0.0


@given(gaps, st.floats(V_REST, V_MAX), st.floats(0.0, V_MAX), st.floats(0.05, 1.0))
def test_the_pair_problem_moves_as_the_kinematics_while_both_brake(d, v_e, v_o, dt):
    """The pair problem's dynamics, with the held braking and the other's hardest, against the
    closed-form gap, over a step before either vehicle stops."""
    pair = following_pair()
    dt = min(dt, 0.99 * v_e / EGO_BRAKE, 0.99 * v_o / OTHER_BRAKE) if v_o > 0 else 0.0
    moved = pair.step([d, v_e, v_o], pair.held_input, dt, disturbance=[-OTHER_BRAKE])
    gap = float(gap_while_braking(d, v_e, v_o, EGO_BRAKE, OTHER_BRAKE, dt))
    np.testing.assert_allclose(moved, [gap, v_e - EGO_BRAKE * dt, v_o - OTHER_BRAKE * dt],
                               atol=1e-9)  # fmt: skip


def test_the_pair_problem_initial_set_lies_inside_the_kernel_and_the_unsafe_set_outside():
    pair = following_pair()
    rng = np.random.default_rng(0)
    initial = pair.initial.sample(100_000, rng, pair.domain)
    assert (least_gap(*initial.T, EGO_BRAKE, OTHER_BRAKE) >= GAP_MIN + 0.5).all()
    unsafe = pair.unsafe.sample(10_000, rng, pair.domain)
    assert (unsafe[:, 0] <= GAP_MIN).all()
    # the inside face d = D_MAX lies in the kernel: the ego stops before the other's position
    assert D_MAX - V_MAX**2 / (2 * EGO_BRAKE) > GAP_MIN
