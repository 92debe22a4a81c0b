"""Curved roads (racetrack-v0): the ego's route frame and the road state of
:mod:`controllers.highway.road_ahead`.

highway-env's roads are chains of lane segments (straight, circular, sinusoidal), and a lane's
coordinates stop at its segment's ends: a vehicle one segment ahead, read in the ego's lane's
coordinates, lands off the true road (a straight lane's frame runs on past the curve). The
**route frame** chains the ego's lane through the lane graph, forwards and backwards, keeping its
lane number on each segment: a vehicle on a segment of the chain is placed by that segment's lane
(``s`` the arc length from the ego along the chain, ``d`` across that lane), elsewhere by the
ego's current lane. Where the graph branches the chain follows the ego's route, or stops.

The curvature profile samples the chain's lanes ``CURVE_STEP`` m apart over ``CURVE_SAMPLES``
samples; each is the lane's heading change over half a metre either side (exact on circular
lanes, whose curvature is constant).
"""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.highway.road_ahead import RoadAhead, road_state
from controllers.highway.scene import RANGE

from .adapter import HighwayAdapter
from .scene_reader import Frame, read_scene

CURVE_STEP = 1.0  # m between curvature samples
CURVE_SAMPLES = 120  # samples ahead of the ego: 119 m of road
CRACK_SAMPLE = 0.05  # m across the road between the samples of highway-env's off-road rule
CRACK_REACH = 0.6  # m either side of a boundary between lanes that the samples cover
CRACK_HEADING = 0.4  # rad either side of the ego's relative heading that the samples cover
_VEHICLE_LENGTH = 5.0  # m, highway-env's lanes count a centre this far past their ends as on
_CHAIN_LIMIT = 40  # segments walked either way at most (a loop is cut where it repeats)


def _lane_on(network: Any, start: str, end: str, lane_id: int) -> tuple[tuple, Any]:
    """The lane numbered ``lane_id`` (or the nearest there is) of the segment ``start -> end``."""
    lanes = network.graph[start][end]
    index = (start, end, min(int(lane_id), len(lanes) - 1))
    return index, lanes[index[2]]


def _successor(network: Any, index: tuple, route: list) -> tuple | None:
    """The segment after ``index``'s on the ego's ``route``, else its only one; None at a
    branch the route does not settle, or at a dead end."""
    _, end, _ = index
    ends = list(network.graph.get(end, {}))
    planned = [r[1] for r in route or [] if r[0] == end and r[1] in ends]
    if planned:
        return end, planned[0]
    return (end, ends[0]) if len(ends) == 1 else None


def _predecessor(network: Any, index: tuple) -> tuple | None:
    """The only segment leading into ``index``'s, or None."""
    starts = [start for start, ends in network.graph.items() if index[0] in ends]
    return (starts[0], index[0]) if len(starts) == 1 else None


def route_chain(env: gym.Env, vehicle: Any = None) -> list[tuple[tuple, Any, float]]:
    """The ego's route chain: ``(lane index, lane, offset)`` per segment, ``offset`` (m) the
    arc length from the ego to the lane's start (negative behind), over ``RANGE`` m either way."""
    base = env.unwrapped
    ego = vehicle if vehicle is not None else base.vehicle
    network = base.road.network
    lane = network.get_lane(ego.lane_index)
    offset = -float(lane.local_coordinates(ego.position)[0])
    chain = [(tuple(ego.lane_index), lane, offset)]
    seen = {tuple(ego.lane_index[:2])}
    route = getattr(ego, "route", None) or []
    index, ahead = tuple(ego.lane_index), offset + lane.length
    while ahead < RANGE and len(chain) < _CHAIN_LIMIT:
        segment = _successor(network, index, route)
        if segment is None or segment in seen:
            break
        index, next_lane = _lane_on(network, *segment, ego.lane_index[2])
        chain.append((index, next_lane, ahead))
        seen.add(segment)
        ahead += next_lane.length
    index, behind = tuple(ego.lane_index), offset
    while behind > -RANGE and len(chain) < 2 * _CHAIN_LIMIT:
        segment = _predecessor(network, index)
        if segment is None or segment in seen:
            break
        index, previous = _lane_on(network, *segment, ego.lane_index[2])
        behind -= previous.length
        chain.append((index, previous, behind))
        seen.add(segment)
    return chain


def route_frame(chain: list[tuple[tuple, Any, float]]) -> Frame:
    """The route frame of a chain (module docstring)."""
    by_segment = {index[:2]: (lane, offset) for index, lane, offset in chain}
    ego_lane, ego_offset = chain[0][1], chain[0][2]

    def place(vehicle: Any) -> tuple[float, float, float]:
        lane, offset = by_segment.get(tuple(vehicle.lane_index[:2]), (ego_lane, ego_offset))
        s, d = lane.local_coordinates(vehicle.position)
        return float(s) + offset, float(d), float(lane.heading_at(s))

    return place


def _curvature(lane: Any, s: float) -> float:
    """The lane's heading change per metre at ``s`` (1/m, > 0 turning towards +d)."""
    change = lane.heading_at(s + 0.5) - lane.heading_at(s - 0.5)
    return float((change + np.pi) % (2 * np.pi) - np.pi)


def curvature_profile(chain: list[tuple[tuple, Any, float]]) -> np.ndarray:
    """``(CURVE_SAMPLES,)``: the chain's curvature every ``CURVE_STEP`` m ahead of the ego
    (1/m), the last segment's beyond the chain's end."""
    ahead = sorted((offset, lane) for _, lane, offset in chain if offset + lane.length > 0)
    profile = np.empty(CURVE_SAMPLES)
    k = 0
    for i in range(CURVE_SAMPLES):
        distance = i * CURVE_STEP
        while k + 1 < len(ahead) and distance >= ahead[k][0] + ahead[k][1].length:
            k += 1
        offset, lane = ahead[k]
        profile[i] = _curvature(lane, distance - offset)
    return profile


def _lane_bands(env: gym.Env) -> list[tuple[float, float]]:
    """The ``(low, high)`` bands of ``d`` (m, the ego's lane's coordinates at the ego) that the
    lanes of the ego's road cover there, from the left."""
    ego = env.unwrapped.vehicle
    network = env.unwrapped.road.network
    own = network.get_lane(ego.lane_index)
    bands = []
    for lane in network.graph[ego.lane_index[0]][ego.lane_index[1]]:
        s = lane.local_coordinates(ego.position)[0]
        centre = float(own.local_coordinates(lane.position(s, 0.0))[1])
        half = 0.5 * float(lane.width_at(s))
        bands.append((centre - half, centre + half))
    return sorted(bands)


def _lane_geometry(lane: Any, points: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(s, d, lane heading, lane width)`` of world ``points`` ``(N, 2)`` in ``lane``'s
    coordinates, as highway-env computes them (vectorised for straight and circular lanes,
    whose width is constant)."""
    from highway_env.road.lane import CircularLane, StraightLane

    if type(lane) is StraightLane:
        delta = points - lane.start
        heading = np.full(len(points), lane.heading)
        return delta @ lane.direction, delta @ lane.direction_lateral, heading, lane.width
    if type(lane) is CircularLane:
        delta = points - lane.center
        phi = np.arctan2(delta[:, 1], delta[:, 0])
        phi = lane.start_phase + (phi - lane.start_phase + np.pi) % (2 * np.pi) - np.pi
        s = lane.direction * (phi - lane.start_phase) * lane.radius
        d = lane.direction * (lane.radius - np.hypot(delta[:, 0], delta[:, 1]))
        return s, d, phi + np.pi / 2 * lane.direction, lane.width
    s, d = np.array([lane.local_coordinates(p) for p in points]).reshape(-1, 2).T
    headings = np.array([lane.heading_at(x) for x in s])
    return s, d, headings, np.array([lane.width_at(x) for x in s])


def off_road(network: Any, points: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """``(N,)``: whether highway-env counts a vehicle centred at each of ``points`` (world m)
    heading ``headings`` (rad) as off the road: off the lane closest to it by highway-env's
    distance (``|d|``, the distance past the lane's ends and the heading difference)."""
    best = np.full(len(points), np.inf)
    on = np.zeros(len(points), dtype=bool)
    for ends in network.graph.values():
        for lanes in ends.values():
            for lane in lanes:
                s, d, lane_heading, width = _lane_geometry(lane, points)
                angle = np.abs((headings - lane_heading + np.pi) % (2 * np.pi) - np.pi)
                distance = np.abs(d) + np.maximum(s - lane.length, 0) + np.maximum(-s, 0) + angle
                inside = (np.abs(d) <= width / 2) & (s >= -_VEHICLE_LENGTH) & (
                    s < lane.length + _VEHICLE_LENGTH)  # fmt: skip
                closer = distance < best
                best = np.where(closer, distance, best)
                on = np.where(closer, inside, on)
    return ~on


def _sampled_cracks(
    env: gym.Env, chain: list[tuple[tuple, Any, float]], boundaries: list[float], reach: float
) -> list[tuple[float, float]]:
    """Where segments meet within ``reach`` m of the ego (their lanes' ends and headings need
    not line up), the bands of ``d`` near each boundary between lanes where highway-env's rule
    (:func:`off_road`) puts a centre off the road, sampled every :data:`CRACK_SAMPLE` m across,
    every metre along and at relative headings within :data:`CRACK_HEADING` rad of the ego's;
    each band widened by one sample either side."""
    ahead = sorted((offset, lane) for _, lane, offset in chain)
    ends = [offset + lane.length for offset, lane in ahead]
    if not boundaries or not any(
        -_VEHICLE_LENGTH <= end <= reach + _VEHICLE_LENGTH for end in ends
    ):
        return []
    ego = env.unwrapped.vehicle
    own = env.unwrapped.road.network.get_lane(ego.lane_index)
    relative = ego.heading - own.heading_at(own.local_coordinates(ego.position)[0])
    across = np.concatenate([b + np.arange(-CRACK_REACH, CRACK_REACH + 1e-9, CRACK_SAMPLE)
                             for b in boundaries])  # fmt: skip
    turns = relative + np.linspace(-CRACK_HEADING, CRACK_HEADING, 5)
    points, headings, laterals = [], [], []
    for distance in np.arange(0.0, reach + 1e-9, 1.0):
        offset, lane = next(((o, lane) for o, lane in reversed(ahead) if o <= distance), ahead[0])
        s = distance - offset
        for d in across:
            for turn in turns:
                points.append(lane.position(s, d))
                headings.append(lane.heading_at(s) + turn)
                laterals.append(d)
    off = off_road(env.unwrapped.road.network, np.array(points), np.array(headings))
    bands: list[tuple[float, float]] = []
    for d in sorted(set(np.round(np.array(laterals)[off], 6).tolist())):
        low, high = d - CRACK_SAMPLE, d + CRACK_SAMPLE
        if bands and low <= bands[-1][1] + 1e-9:
            bands[-1] = (bands[-1][0], high)
        else:
            bands.append((low, high))
    return bands


def lane_cracks(env: gym.Env, chain: list[tuple[tuple, Any, float]]) -> np.ndarray:
    """``(C, 2)``: the bands of ``d`` (m, the ego's lane's coordinates at the ego) off every
    lane: between neighbouring lanes of the ego's road that neither covers, and, where
    segments meet within the ego's reach over one policy period, where highway-env's
    closest-lane rule puts the ego's centre off the road (:func:`_sampled_cracks`)."""
    bands = _lane_bands(env)
    cracks = [
        (high, next_low)
        for (_, high), (next_low, _) in itertools.pairwise(bands)
        if next_low > high + 1e-6
    ]
    base = env.unwrapped
    reach = float(base.vehicle.speed) / base.config["policy_frequency"] + 1.0
    boundaries = [0.5 * (high + next_low) for (_, high), (next_low, _) in itertools.pairwise(bands)]
    cracks += _sampled_cracks(env, chain, boundaries, reach)
    return np.array(sorted(cracks), dtype=float).reshape(-1, 2)


def cruise_speed(env: gym.Env) -> float:
    """m/s, what the shield's cruise control holds for the ego: its lane's speed limit, or its
    speed where the lane has none."""
    ego = env.unwrapped.vehicle
    limit = getattr(ego.lane, "speed_limit", None)
    return float(limit) if limit else float(ego.speed)


def curved_road_state(env: gym.Env) -> np.ndarray:
    """The road state (:mod:`controllers.highway.road_ahead`) of the env's ego: its scene in the
    route frame, its cruise speed, the curvature ahead and the cracks between its road's
    lanes."""
    chain = route_chain(env)
    scene = read_scene(env, frame=route_frame(chain))
    road = RoadAhead(
        cruise_speed(env), CURVE_STEP, curvature_profile(chain), lane_cracks(env, chain)
    )
    return road_state(scene, road)


class RoadStateAdapter(HighwayAdapter):
    """The state adapter of ``highway-continuous``: the road state (:func:`curved_road_state`),
    the safety controller's pedal and the cruise control's (:class:`HighwayAdapter`)."""

    def _read(self, env: gym.Env) -> np.ndarray:
        """The scene in the route frame, the cruise speed and the curvature ahead."""
        return curved_road_state(env)
