"""Junctions (intersection-v0, roundabout-v0): the yield rule over conflict zones, beside RSS.

The state is the highway scene (in the ego's route frame: vehicles on its route's lanes ahead
placed by arc length along it) in the joint layout of :mod:`~shield.highway.multi_agent` with one
vehicle, followed by the conflict rows of :func:`~shield.highway.conflicts.conflict_rows`:
``[1, len(scene), scene..., rows...]``, so the RSS monitor and the safety controller read the
scene through :class:`~shield.highway.multi_agent.AgentMonitor` and
:class:`~shield.highway.multi_agent.AgentController` unchanged.

:class:`ConflictZoneMonitor` gives each candidate one margin, ``conflict_zones`` (m, ``>= 0``
safe): per zone and vehicle, three ways to be safe at the end of the candidate's policy period
(after ad-rss-lib's intersection checks):

1. **the ego waits**: it has not entered the zone and can still stop before it (responding at
   the next simulation step, then braking at ``ego.brake_min``): its distance to the zone less
   that stopping distance;
2. **the other yields**: the ego's lane has priority, and the other, having come on at its
   worst over the period (accelerating at ``others.accel_max``), can still stop before the zone
   (responding within ``others.response_time``, braking at ``others.brake_min``): its distance
   less that;
3. **the ego clears first**: the ego leaves the zone (its rear bumper past the zone's end),
   going on from its speed at the period's end at :data:`GOING_ACCELERATION` up to its top
   target speed, at least :data:`CLEARANCE` s before the other can enter it accelerating at its
   worst (from now, up to its lane's speed limit): that time lead times the ego's speed.

These are combined as the two plans the ego can hold after the period, each over every zone:
**stop** (braking: 1 or 2 for every zone it has not cleared within the period, so it never
stops inside a zone whose vehicle may come) or **go on** (2 or 3 for every zone). The margin is
the better plan's least margin. A zone the ego has entered can only be made safe by going on
(or 2): braking inside a junction, in the way of crossing traffic, is unsafe, so the safety
controller, which takes the largest pedal whose margins hold, clears the zone; and it stops
before a zone rather than inside it. The
other vehicles' possible lanes are every branch of the lane graph (their routes are intents,
not promises); the ego's are its route.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from controllers.highway.scene import RANGE, Scene
from verifiers.rss import stated_braking_distance

from .adapter import HighwayAdapter
from .conflicts import ROW, conflict_rows
from .curved_road import route_chain, route_frame
from .monitor import CandidateMonitor, HighwayRSSMonitor, highway_rss_parameters
from .multi_agent import agent_scene
from .scene_reader import read_scene

CLEARANCE = 0.5  # s, how long before the other can arrive the ego must have left a zone
OTHERS_TOP_SPEED = 15.0  # m/s, the fastest a vehicle reaches in a junction on a lane with no limit
GOING_ACCELERATION = 2.0  # m/s^2, what the plan to go on through a junction accelerates at


def junction_state(env: gym.Env) -> np.ndarray:
    """The junction state (module docstring) of the env's ego, its scene in the route frame
    (:func:`~shield.highway.curved_road.route_frame`): a vehicle on a lane of the ego's route
    ahead is placed by its arc length along the route, so that one stopped on the exit the ego
    is about to take (a wreck) is ahead of it, not beside the ring it is still on."""
    scene = read_scene(env, frame=route_frame(route_chain(env)))
    rows = conflict_rows(env)
    return np.concatenate([[1.0, float(len(scene))], scene, rows.reshape(-1)])


def junction_rows(state: np.ndarray) -> np.ndarray:
    """``(K, ROW)``: the conflict rows of a junction state; ``ValueError`` on a bad layout."""
    state = np.asarray(state, dtype=float)
    scene = agent_scene(state, 0)
    rest = state[2 + len(scene) :]
    if rest.size % ROW:
        raise ValueError(f"a junction state's conflict rows have {ROW} values each")
    return rest.reshape(-1, ROW)


def _time_to_cover(distance: np.ndarray, speed: np.ndarray, accel: float, top: np.ndarray):
    """Seconds to cover ``distance`` (m, >= 0) from ``speed`` accelerating at ``accel`` up to
    ``top`` (m/s), then at ``top``."""
    speed = np.maximum(speed, 0.0)
    ramp_time = np.maximum(top - speed, 0.0) / accel
    ramp = speed * ramp_time + 0.5 * accel * ramp_time**2
    within = (-speed + np.sqrt(speed**2 + 2 * accel * distance)) / accel
    after = ramp_time + (distance - ramp) / np.maximum(top, 1e-9)
    return np.where(distance <= ramp, within, after)


class ConflictZoneMonitor(CandidateMonitor):
    """The ``conflict_zones`` margin of every meta-action (see the module docstring), the ego's
    motion over the period from ``rss_monitor``'s rollout (so pedal and braking candidates are
    judged too)."""

    names = ("conflict_zones",)

    def __init__(self, rss_monitor: HighwayRSSMonitor) -> None:
        self.rss_monitor = rss_monitor

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 1)``: each candidate's least margin over the zones (``RANGE`` with none)."""
        candidates = np.asarray(candidates).reshape(-1)
        rows = junction_rows(state)
        margins = np.full((len(candidates), 1), RANGE)
        if not len(rows):
            return margins
        scene = Scene.from_state(agent_scene(state, 0))
        path = self.rss_monitor.rollout(scene, candidates)  # (K+1, 4, N)
        ego_p, _, others_p = highway_rss_parameters(scene.sim_dt, self.rss_monitor.safety_brake)
        period = (path.shape[0] - 1) * scene.sim_dt
        travel, speed = path[:, 0, :], path[-1, 2, :]  # (K+1, N), (N,)
        ego_in, ego_out = rows[:, 0:1] - travel[-1], rows[:, 1:2] - travel[-1]  # (R, N)
        other_in, other_v = rows[:, 2:3], rows[:, 4:5]  # (R, 1)
        priority = rows[:, 5:6]
        # the other yields: the ego has priority, and the other, come on at its worst, can stop
        # before the zone
        a = others_p.accel_max
        came = other_in - (other_v * period + 0.5 * a * period**2)
        other_stop = stated_braking_distance(other_v + a * period, others_p, others_p.brake_min)
        yields = np.where((priority > 0) & (other_in > 0), came - other_stop, -RANGE)
        # the ego clears a zone first: its rear leaves it CLEARANCE s before the other can enter
        steps = np.arange(path.shape[0]) * scene.sim_dt
        left = travel[None, :, :] >= rows[:, 1, None, None]  # (R, K+1, N)
        within = np.where(left.any(axis=1), steps[np.argmax(left, axis=1)], np.inf)
        # going on: from the period's end speed at GOING_ACCELERATION up to its top target speed
        ego_top = np.maximum(speed, scene.speed_grid[1])
        going_time = _time_to_cover(np.maximum(ego_out, 0.0), speed, GOING_ACCELERATION, ego_top)
        going_exit = period + going_time
        limit = rows[:, 6:7]
        top = np.maximum(other_v, np.where(limit > 0, limit, OTHERS_TOP_SPEED))
        reach = _time_to_cover(np.maximum(other_in, 0.0), other_v, a, top)
        arrival = np.where(other_in > 0, reach, 0.0)

        def first(exit_time: np.ndarray) -> np.ndarray:
            lead = (arrival - exit_time - CLEARANCE) * np.maximum(speed, 1.0)
            return np.where(np.isfinite(lead), lead, -RANGE)

        # the plan to stop after the period: before every zone not yet cleared (or in one whose
        # other yields); the plan to go on, accelerating from the period's end speed: clear every
        # zone first
        stop = stated_braking_distance(np.maximum(speed, 0.0), ego_p, ego_p.brake_min)
        stopping = np.maximum(np.maximum(ego_in - stop, yields), first(within)).min(axis=0)
        going = np.maximum(yields, first(np.minimum(within, going_exit))).min(axis=0)
        best = np.maximum(stopping, going)
        margins[:, 0] = np.minimum(best, RANGE)
        return margins


class JunctionAdapter(HighwayAdapter):
    """The state adapter of the junction presets: the junction state (module docstring)."""

    def _read(self, env: gym.Env) -> np.ndarray:
        """The scene and the conflict rows."""
        return junction_state(env)


def has_conflicts(env: gym.Env) -> bool:
    """Whether the env's road network has conflict zones (crossing or merging lanes)."""
    from .conflicts import lane_conflicts

    road = getattr(env.unwrapped, "road", None)
    return road is not None and bool(lane_conflicts(road.network))
