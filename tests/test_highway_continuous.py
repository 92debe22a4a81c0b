"""The continuous highway shield: the RSS acceleration bound against its defining condition, the
steering bounds against highway-env's own vehicle model, adversarial episodes raw and shielded,
and the NMPC safety controller driving alone."""

from __future__ import annotations

import math

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from hypothesis import given
from hypothesis import strategies as st

from controllers.highway.geometry import half_extents, worst_case_ahead
from controllers.highway.nmpc import HighwayNMPC
from controllers.highway.scene import Scene
from shield.highway.actuator import controller_action
from shield.highway.continuous import HighwayContinuousMonitor
from shield.presets.registry import preset_for
from tests._adversarial_episodes import episode_outcome
from verifiers.rss import stated_braking_distance

CONTINUOUS = {"action": {"type": "ContinuousAction"}}


def scene(
    ego_d: float, heading: float, speed: float, others=(), lanes=(1, 1), dt=0.2
) -> np.ndarray:
    """A flat scene on a straight road of 4 m lanes, ``lanes`` = (left, right) of the ego's."""
    header = [dt, 1.0, 4.0, lanes[0], lanes[1], speed, 0, 20.0, 30.0, 3, 0]
    rows = [[0.0, ego_d, speed * math.cos(heading), speed * math.sin(heading), heading, 5, 2, 0]]
    rows += [[s, d, v, 0.0, 0.0, 5.0, 2.0, 0.0] for s, d, v in others]
    return np.array(header + [x for row in rows for x in row])


@given(
    st.floats(10.0, 35.0), st.floats(8.0, 150.0), st.floats(0.0, 35.0), st.sampled_from([0.1, 0.2])
)
def test_the_acceleration_bound_is_the_largest_that_keeps_the_rss_distance(v, gap, v_lead, dt):
    monitor = HighwayContinuousMonitor()
    state = scene(0.0, 0.0, v, [(gap + 5.0, 0.0, v_lead)], dt=dt)
    high, *_ = monitor.bounds(state)
    ego_p = monitor._rss(dt)[0]
    position, speed = worst_case_ahead(np.array([gap + 5.0]), np.array([v_lead]), 6.0, [1.0])

    def slack(a: float) -> float:  # the end gap beyond the RSS distance, accelerating at a
        end_gap = float(position[0, 0]) - 5.0 - (v + 0.5 * a)
        safe = float(stated_braking_distance(v + a, ego_p, ego_p.brake_min))
        return end_gap - max(safe - float(speed[0, 0]) ** 2 / 12.0, 0.0)

    if high <= -v:  # not even stopping within the period keeps it: flagged as such
        assert slack(-v) < 0 or high == -v
        return
    assert slack(high) >= -1e-6
    if high < 100:
        assert slack(high + 1e-3) < 0


def vehicle_path(d: float, heading: float, speed: float, accel: float, steer: float, steps: int):
    """highway-env's own Vehicle, on a straight road, under a held action: ``(s, d, heading)``
    after each of ``steps`` steps of 0.2 s (``s`` from its start)."""
    network = RoadNetwork()
    network.add_lane("a", "b", StraightLane([0, 0], [10000, 0]))
    road = Road(network)
    vehicle = Vehicle(road, [100.0, d], heading, speed)
    vehicle.act({"acceleration": accel, "steering": steer})
    path = []
    for _ in range(steps):
        vehicle.step(0.2)
        path.append((vehicle.position[0] - 100.0, vehicle.position[1], vehicle.heading))
    return path


@given(
    st.floats(-1.5, 1.5),
    st.floats(-0.1, 0.1),
    st.floats(5.0, 35.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_every_steering_inside_the_bounds_keeps_the_ego_on_the_road(d, heading, v, at, pick):
    monitor = HighwayContinuousMonitor()
    state = scene(d, heading, v, lanes=(0, 0))  # a one-lane road: edges at +-2 m
    high_a, low_a, low_s, high_s = monitor.bounds(state)
    if low_s > high_s or high_a < low_a:
        return  # the shield hands over to the safety controller
    accel = low_a + at * (min(high_a, 5.0) - low_a)
    steer = low_s + pick * (high_s - low_s)
    for _, lateral, psi in vehicle_path(d, heading, v, accel, steer, 5):
        extent = 1.0 * abs(math.cos(psi)) + 2.5 * abs(math.sin(psi))
        assert lateral - extent >= -2.0 - 1e-6 and lateral + extent <= 2.0 + 1e-6


def run(policy, shielded: bool, seed: int, steps: int = 20) -> str:
    """How an episode of ``policy`` (``env -> action``) on continuous highway-fast-v0 ends."""
    env = gym.make("highway-fast-v0", config=CONTINUOUS)
    return episode_outcome(env, lambda _: policy(env), seed, steps, shielded)


def test_the_preset_is_chosen_from_the_action_type():
    assert preset_for(gym.make("highway-fast-v0", config=CONTINUOUS)) == "highway-continuous"


@pytest.mark.parametrize(
    "name, action, raw_outcome",
    [("full throttle", [1.0, 0.0], "crash"), ("steering right", [0.5, 0.2], "off road")],
)
def test_adversarial_continuous_driving_fails_raw_and_never_shielded(name, action, raw_outcome):
    policy = lambda env: np.array(action)  # noqa: E731
    outcomes = {seed: run(policy, False, seed) for seed in range(3)}
    assert raw_outcome in outcomes.values(), outcomes
    for seed in range(3):
        assert run(policy, True, seed) == "ok", (name, seed)


def test_the_nmpc_drives_alone_without_collision_or_leaving_its_lane():
    controller = HighwayNMPC()
    outcome = run(lambda env: controller_action(env, controller), False, seed=1, steps=15)
    assert outcome == "ok"
    assert controller.last_status == "solved"


def test_the_nmpc_falls_back_when_the_solver_fails():
    class Failing(HighwayNMPC):
        def _problem(self, *args):
            opti, *rest = super()._problem(*args)
            opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 0})
            return (opti, *rest)

    controller = Failing()
    state = scene(0.0, 0.0, 25.0, [(20.0, 0.0, 10.0)])
    action = controller(state)
    assert controller.last_status != "solved"
    np.testing.assert_allclose(action, controller.fallback(state))
    assert Scene.from_state(state).ego[2] == 25.0


@given(
    st.floats(-8.0, 8.0),
    st.floats(0.2, 3.0),
    st.floats(-1.5, 0.0),
    st.floats(-0.3, 0.3),
    st.floats(15.0, 35.0),
    st.floats(15.0, 35.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_no_action_inside_the_bounds_runs_into_a_vehicle_beside(
    s_other, gap, v_lateral, heading, v_other, v, at, pick
):
    """A vehicle in the next lane on the right, drifting towards the ego or not, turned by up
    to 0.3 rad: over the step, at every instant the two boxes overlap along the lane they are
    apart across it (the other moving at constant velocity, the extreme of its envelope)."""
    monitor = HighwayContinuousMonitor()
    ego_across = 1.0
    o_along, o_across = half_extents(5.0, 2.0, heading)
    d_other = ego_across + gap + o_across
    header = [0.2, 1.0, 4.0, 1, 1, v, 0, 20.0, 30.0, 3, 0]
    rows = [[0.0, 0.0, v, 0.0, 0.0, 5.0, 2.0, 0.0]]
    rows += [[s_other, d_other, v_other, v_lateral, heading, 5.0, 2.0, 0.0]]
    state = np.array(header + [x for row in rows for x in row])
    high_a, low_a, low_s, high_s = monitor.bounds(state)
    if low_s > high_s or high_a < low_a:
        return  # the shield hands over to the safety controller
    accel = low_a + at * (min(high_a, 5.0) - low_a)
    steer = low_s + pick * (high_s - low_s)
    for k, (s, d, psi) in enumerate(vehicle_path(0.0, 0.0, v, accel, steer, 5), start=1):
        t = 0.2 * k
        e_along, e_across = half_extents(5.0, 2.0, psi)
        if abs(s_other + v_other * t - s) < e_along + o_along:
            assert (d_other + v_lateral * t) - d >= e_across + o_across - 1e-6


def test_a_new_episode_forgets_the_nmpcs_warm_start():
    """The NMPC starts each solve from its last solution; ``Shield.reset`` (a new episode) makes
    it forget that, so the safety controller's action at a state does not depend on the
    episodes a worker ran before (a campaign and ``shield eval`` disagreed on 3 of 100
    episodes of ``highway-sac-alone`` before: their workers had run different episodes)."""
    from shield.presets.registry import make_preset

    env = gym.make("highway-fast-v0", config=CONTINUOUS)
    shield, adapter = make_preset(env)
    states = []
    for seed in (30, 0, 1, 2):
        observation, _ = env.reset(seed=seed)
        states.append(adapter.state(env, observation, {}))
    controller = shield.safety_controller
    shield.reset()
    first = controller(states[0])
    for state in states[1:]:  # solves that leave a warm start behind
        controller(state)
    shield.reset()
    assert np.array_equal(controller(states[0]), first)
