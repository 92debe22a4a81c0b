"""The certified pair barrier in the highway shield (``highway-learned``): a candidate with a
non-negative pair margin leaves the ego able to stop, whatever the vehicle ahead does, behind a
vehicle in lateral conflict after the period (the exact kernel as the oracle), and a vehicle it
leaves out stays laterally clear in RSS's lateral worst case; the compiled kernel gives the
numpy margins (its bound table, which spares the network states that cannot lower a margin,
bounds the network from below), and the preset builds with the certificate as evidence and
drives an aggressive policy without a collision."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from _highway_scenes import NAMES, scenes
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.highway.geometry import half_extents
from controllers.highway.rule_based import aggressive_driver
from controllers.highway.scene import HEADER, ROW, Scene
from shield.highway.kernel_call import KernelCall
from shield.highway.monitor import (
    BRAKE_CANDIDATE,
    PEDAL_CANDIDATES,
    HighwayRSSMonitor,
    highway_rss_parameters,
)
from shield.highway.pair_barrier import OUTSIDE, HighwayPairBarrierMonitor
from shield.presets.registry import make_preset, preset_for
from shield.runtime.wrapper import ShieldWrapper
from verifiers.certify.problems.following import (
    D_MAX,
    EGO_BRAKE,
    GAP_MIN,
    OTHER_BRAKE,
    V_MAX,
    V_REST,
    least_gap,
)

CANDIDATES = np.array([*range(5), BRAKE_CANDIDATE, *PEDAL_CANDIDATES])
RSS = HighwayRSSMonitor(NAMES, EGO_BRAKE)


@pytest.fixture(scope="module")
def pair() -> HighwayPairBarrierMonitor:
    return HighwayPairBarrierMonitor(RSS)  # re-proves the certificate (once per process)


def follow_scene(gap: float, ego_speed: float, other_speed: float) -> np.ndarray:
    """The ego centred in the middle lane of three, one vehicle ahead in its lane (a bumper
    gap of ``gap`` m), highway-fast-v0's steps."""
    header = [0.2, 1.0, 4.0, 1, 1, ego_speed, 0, 20.0, 30.0, 3, 0]
    ego = [0.0, 0.0, ego_speed, 0.0, 0.0, 5.0, 2.0, 0.0]
    other = [gap + 5.0, 0.0, other_speed, 0.0, 0.0, 5.0, 2.0, 0.0]
    return np.array(header + ego + other)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 120.0), st.floats(3.0, 31.0), st.floats(0.0, 31.0), st.integers(0, 2**32 - 1))
def test_a_safe_pair_margin_leaves_the_ego_able_to_stop_whatever_the_other_does(
    pair, gap, ego_speed, other_speed, seed
):
    state = follow_scene(gap, ego_speed, other_speed)
    margins = pair.candidate_margins(state, CANDIDATES)[:, 0]
    scene = Scene.from_state(state)
    targets = RSS.targets(scene, CANDIDATES)
    path = RSS.rollout(scene, CANDIDATES, targets)
    in_conflict = RSS.lateral_margins(scene, path, targets)[:, 0] < 0  # after the period
    rng = np.random.default_rng(seed)
    for k in np.flatnonzero((margins >= 0) & in_conflict):
        for _ in range(20):  # the other's acceleration, held over 0.2 s steps, braking to a stop
            position, speed = gap + 5.0, other_speed
            for accel in rng.uniform(-OTHER_BRAKE, 3.0, size=5):
                moving = 0.2 if accel >= 0 else min(0.2, speed / -accel)
                position += speed * moving + 0.5 * accel * moving**2
                speed = max(0.0, speed + accel * 0.2)
            # bumper to bumper along the lane: both 5 m long, the ego's box turned by its heading
            ego_along = half_extents(5.0, 2.0, path[-1, 3, k])[0]
            end_gap = position - path[-1, 0, k] - (ego_along + 2.5)
            ego_end = path[-1, 2, k] * np.cos(path[-1, 3, k])
            # the handover: an ego slower than V_REST stops within V_REST^2 / (2 EGO_BRAKE)
            kept = GAP_MIN if ego_end >= V_REST else GAP_MIN - V_REST**2 / (2 * EGO_BRAKE)
            assert float(least_gap(end_gap, ego_end, speed, EGO_BRAKE, OTHER_BRAKE)) >= kept


def lateral_excursion(v: float, p, towards: float, t: np.ndarray) -> np.ndarray:
    """Signed lateral travel (m, > 0 right) over the times ``t`` (s) of a vehicle at lateral
    speed ``v`` in RSS's lateral worst case: it accelerates ``towards`` (+1 right) at its
    ``lateral_accel_max`` for its response time, then brakes to lateral rest at its
    ``lateral_brake_min`` (at once, if it is moving away by then)."""
    accel, response = towards * p.lateral_accel_max, p.response_time
    v1, x1 = v + accel * response, v * response + 0.5 * accel * response**2
    after = np.zeros_like(t)
    if towards * v1 > 0:
        brake = -towards * p.lateral_brake_min
        braking = np.clip(t - response, 0.0, -v1 / brake)
        after = v1 * braking + 0.5 * brake * braking**2
    return np.where(t < response, v * t + 0.5 * accel * t**2, x1 + after)


@settings(max_examples=150, deadline=None)
@given(st.floats(1.0, 60.0), st.floats(3.0, 30.0), st.floats(0.0, 30.0), st.floats(-7.0, 7.0),
       st.floats(-1.5, 1.5))  # fmt: skip
def test_a_vehicle_out_of_lateral_conflict_after_the_period_stays_laterally_clear(
    gap, ego_speed, other_speed, offset, lateral_speed
):
    """The pair barrier leaves out a vehicle that RSS's lateral margin calls safe at the
    period's end: from anywhere the other may be then (where its lateral speed takes it, or
    stopped on the way there, or merging into the ego's target lane), at its lateral speed or at
    rest, in RSS's lateral worst case (both accelerating towards each other for their response
    times, then braking to lateral rest), the boxes never touch across the lane and end at
    least the fluctuation margin apart."""
    state = follow_scene(gap, ego_speed, other_speed)
    state[HEADER + ROW + 1 : HEADER + ROW + 4 : 2] = offset, lateral_speed
    scene = Scene.from_state(state)
    targets = RSS.targets(scene, CANDIDATES)
    path = RSS.rollout(scene, CANDIDATES, targets)
    lateral = RSS.lateral_margins(scene, path, targets)[:, 0]
    ego_p, _, others_p = highway_rss_parameters(0.2, EGO_BRAKE)
    mu = 0.5 * (ego_p.lateral_fluctuation_margin + others_p.lateral_fluctuation_margin)
    t = np.linspace(0.0, 12.0, 2401)
    for k in np.flatnonzero(lateral >= 0):
        ends = list(offset + lateral_speed * np.linspace(0.0, 1.0, 21))  # stopped on the way
        target = targets[1][k] * 4.0
        beyond = offset - target
        if abs(target) > 2.0 and np.sign(beyond) == np.sign(target) and abs(beyond) < 6.0:
            ends += list(np.linspace(offset, target, 21))  # it may merge into the target lane
        e_d, heading = path[-1, 1, k], path[-1, 3, k]
        ego_vd = path[-1, 2, k] * np.sin(heading)
        half_gap = 1.0 + half_extents(5.0, 2.0, heading)[1]
        for end in ends:
            side = 1.0 if end >= e_d else -1.0  # the other's side of the ego
            ego = e_d + lateral_excursion(ego_vd, ego_p, side, t)
            for speed in (0.0, lateral_speed):
                other = end + lateral_excursion(speed, others_p, -side, t)
                clear = side * (other - ego) - half_gap
                assert clear.min() >= -1e-9 and clear[-1] >= mu - 1e-9


def test_a_vehicle_moving_away_within_reach_is_in_lateral_conflict(pair):
    """A vehicle alongside the ego 1 cm away across the lane, moving away at 0.3 m/s, may end
    its lane change at once: its speed away earns no lateral credit, so it stays in lateral
    conflict and the pair barrier refuses keeping alongside it."""
    state = follow_scene(-2.0, 25.0, 20.0)  # its centre 3 m ahead of the ego's
    state[HEADER + ROW + 1 : HEADER + ROW + 4 : 2] = 2.01, 0.3  # 1 cm between the 2 m boxes
    scene = Scene.from_state(state)
    targets = RSS.targets(scene, CANDIDATES)
    path = RSS.rollout(scene, CANDIDATES, targets)
    idle_faster = [1, 3]  # NAMES' IDLE and FASTER
    assert (RSS.lateral_margins(scene, path, targets)[idle_faster, 0] < 0).all()
    assert (pair.candidate_margins(state, CANDIDATES)[idle_faster, 0] < 0).all()


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_the_compiled_kernel_gives_the_numpy_pair_margins(pair, state):
    if not pair.compiled:
        pytest.skip("the compiled kernel was not built (no C compiler at install)")
    state = state.copy()
    state[0] = 0.2  # highway-fast-v0's simulation step (the network's inputs are the same)
    compiled = pair.candidate_margins(state, CANDIDATES)
    reference = pair._margins_python(state, CANDIDATES)
    np.testing.assert_allclose(compiled, reference, rtol=1e-9, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_kernels_bound_table_bounds_the_pair_margin_from_below_in_every_cell(pair, seed):
    table = pair._bound_table
    counts, steps, low = table[:3].astype(int), table[3:6], np.array([0.0, V_REST, 0.0])
    rng = np.random.default_rng(seed)
    inside = rng.uniform(low, [D_MAX, V_MAX, V_MAX], size=(2000, 3))
    edges = low + rng.integers(0, counts + 1, size=(500, 3)) * steps  # on the cells' faces
    points = np.vstack([inside, np.minimum(edges, [D_MAX, V_MAX, V_MAX])])
    cells = np.clip(((points - low) / steps).astype(int), 0, counts - 1)  # as the kernel looks up
    bounds = table[6:].reshape(counts)[tuple(cells.T)]
    assert (pair.network(points)[:, 0] * pair.metres_per_unit >= bounds).all()


@settings(max_examples=60, deadline=None)
@given(scenes(), st.integers(0, 80), st.integers(0, 2**32 - 1))
def test_the_bound_table_spares_the_network_only_states_that_cannot_lower_a_margin(
    pair, state, queue, seed
):
    """The kernel with its bound table gives, bit for bit, the margins of judging every pair
    state by the network (a table of -inf bounds spares none), and numpy's: up to 80 vehicles
    ahead in the ego's lane, of close margins, fill the kernel's store of waiting states (256)
    past its end."""
    if not pair.compiled:
        pytest.skip("the compiled kernel was not built (no C compiler at install)")
    rng = np.random.default_rng(seed)
    ego_d, ego_speed = state[HEADER + 1], state[HEADER + 2]
    rows = [[rng.uniform(8.0, 40.0), ego_d, ego_speed + rng.uniform(-8.0, 4.0), 0.0, 0.0, 5.0,
             2.0, 0.0] for _ in range(queue)]  # fmt: skip
    state = np.concatenate([state, np.ravel(rows)])
    state[0] = 0.2  # highway-fast-v0's simulation step (the network's inputs are the same)
    table = pair._bound_table.copy()
    table[6:] = -np.inf

    def every_state(sim_dt: float) -> np.ndarray:
        parameters = pair.kernel_parameters(sim_dt)
        start = len(parameters) - len(pair._flat_network) - len(table)
        parameters[start : start + len(table)] = table
        return parameters

    kinds = pair.rss_monitor._kinds(CANDIDATES)
    judged_all = KernelCall(pair.names, kinds, every_state, lambda s: pytest.fail("fallback"))
    margins = pair.candidate_margins(state, CANDIDATES)
    np.testing.assert_array_equal(margins, judged_all(state))
    reference = pair._margins_python(state, CANDIDATES)
    np.testing.assert_allclose(margins, reference, rtol=1e-9, atol=1e-9)


def test_a_close_slow_vehicle_ahead_makes_speeding_up_unsafe(pair):
    state = follow_scene(12.0, 30.0, 10.0)
    margins = pair.candidate_margins(state, CANDIDATES)[:, 0]
    assert margins[3] < 0  # FASTER
    far = pair.candidate_margins(follow_scene(150.0, 30.0, 10.0), CANDIDATES)[:, 0]
    # all safe, but the pedal at +3 m/s^2: it ends above V_MAX, outside the certificate
    assert (far[:-1] >= 0).all() and far[-1] == OUTSIDE


def test_the_preset_builds_with_the_certificate_and_drives_an_aggressive_policy_safely():
    env = gym.make("highway-fast-v0")
    env.reset(seed=3)
    assert preset_for(env) == "highway-discrete"  # the learned one only on request
    shield, adapter = make_preset(env, "highway-learned")
    assert shield.evidence[0]["problem"] == "following_pair" and shield.evidence[0]["certified"]
    wrapped = ShieldWrapper(env, shield, adapter)
    observation, _ = wrapped.reset(seed=3)
    for _ in range(12):
        observation, _, terminated, truncated, info = wrapped.step(aggressive_driver(observation))
        assert not info["crashed"]
        if terminated or truncated:
            break
