"""Conflict zones of highway-env's road network, and the ones the ego's route meets each step.

A conflict zone is a stretch of one lane where a vehicle may touch a vehicle on another lane
(crossing or merging lanes at intersections and roundabouts). :func:`lane_conflicts` finds them
once per road network, from the lanes' geometry: lane ``A`` is walked every
:data:`LANE_STEP` m; a point belongs to a zone with lane ``B`` when ``B``'s centreline passes
within the reach of two vehicle bodies there (:data:`BODY_WIDTH` plus half a
:data:`BODY_LENGTH` times the sine of the angle between the lanes) and within ``B``'s length.
Two lanes that end at the same node and go on into the same lane there (a merge: a
roundabout's entry and its ring; not merge-v0's ramp, which goes on into a lane of its own) also
meet where they end: a zone from :data:`MERGE_REACH` m before their ends to as far into the lane
they go on to (where an entering vehicle steers into the ring, which their centrelines alone do
not show). Lanes of the same road (parallel lanes, which RSS's lateral rule covers), lanes that
leave the same node (where they part, the vehicles on them follow one another, which RSS's
longitudinal rule covers) and lanes that follow one another are not compared.

:func:`conflict_rows` lists, each step, every zone the ego's lanes ahead (its route, or every
branch of the lane graph without one) share with the lanes some other vehicle may take within
two lanes (every branch: its route is its intent, not a promise): one row per (zone, vehicle),
in metres along each vehicle's own lanes from where it is now, bumpers included
(:data:`ROW` values: ego's distance to enter and to leave, the other's, the other's speed (m/s),
the priority sign: ``+1`` the ego's lane has priority over the other's at the zone, ``-1`` the
other's, ``0`` equal, by highway-env's ``lane.priority``; and the speed limit of the other's lane
there, m/s, 0 where it has none).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterator
from typing import Any

import numpy as np

LANE_STEP = 0.5  # m, how finely lanes are walked for their conflict zones
BODY_WIDTH, BODY_LENGTH = 2.0, 5.0  # m, the vehicle body the zones are drawn for
REACH = 80.0  # m, how far from the ego other vehicles are listed
MERGE_REACH = 5.0  # m, how far before and after the end of merging lanes their zone reaches
DEPTH = 3  # lanes ahead (the current one included) that a route is followed for
ROW = 7
LaneIndex = tuple[str, str, int]

_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # by network object
_BY_GEOMETRY: dict[tuple, dict] = {}  # by the lanes' geometry, the 16 latest


def lane_conflicts(network: Any) -> dict[tuple[LaneIndex, LaneIndex], list[tuple]]:
    """``{(A, B): [(a_in, a_out, b_in, b_out), ...]}``: each zone of lane A with lane B, as
    the stretch of A (m along it) and the stretch of B it meets (see the module docstring);
    computed once per network, and once per geometry (highway-env builds the same road anew at
    every reset)."""
    table = _TABLES.get(network)
    if table is None:
        key = _geometry(network)
        table = _BY_GEOMETRY.get(key)
        if table is None:
            table = _BY_GEOMETRY[key] = _compute(network)
            while len(_BY_GEOMETRY) > 16:
                _BY_GEOMETRY.pop(next(iter(_BY_GEOMETRY)))
        _TABLES[network] = table
    return table


def _geometry(network: Any) -> tuple:
    """What the zones depend on: every lane's index, kind, length, width, ends and middle."""
    signature = []
    for index, lane in network.lanes_dict().items():
        points = [lane.position(s, 0.0) for s in (0.0, 0.5 * lane.length, lane.length)]
        signature.append((index, type(lane).__name__, round(lane.length, 6),
                          round(float(lane.width_at(0.0)), 6),
                          *(round(float(v), 6) for p in points for v in p)))  # fmt: skip
    return tuple(signature)


def _compute(network: Any) -> dict[tuple[LaneIndex, LaneIndex], list[tuple]]:
    lanes = network.lanes_dict()
    table: dict[tuple[LaneIndex, LaneIndex], list[tuple]] = {}
    for a, lane_a in lanes.items():
        walk = np.arange(0.0, lane_a.length + LANE_STEP / 2, LANE_STEP)
        points = [lane_a.position(s, 0.0) for s in walk]
        headings = [lane_a.heading_at(s) for s in walk]
        for b, lane_b in lanes.items():
            if a[:2] == b[:2] or a[0] == b[0] or a[1] == b[0] or b[1] == a[0]:
                continue
            zones = _zones(walk, points, headings, lane_b)
            if _merge(network, a, b):  # they meet where they end, on the lane both go on to
                ends = (lane_a.length, lane_b.length)
                zones.append((ends[0] - MERGE_REACH, ends[0] + MERGE_REACH,
                              ends[1] - MERGE_REACH, ends[1] + MERGE_REACH))  # fmt: skip
            if zones:
                table[(a, b)] = zones
    return table


def _merge(network: Any, a: LaneIndex, b: LaneIndex) -> bool:
    """Whether lanes ``a`` and ``b`` end at the same node and go on into the same lane there
    (highway-env's vehicles take the next road's lane nearest to where they are)."""
    if a[1] != b[1]:
        return False
    ends = [network.get_lane(i).position(network.get_lane(i).length, 0.0) for i in (a, b)]
    for lanes in network.graph.get(a[1], {}).values():
        nearest = [min(range(len(lanes)), key=lambda k: lanes[k].distance(e)) for e in ends]
        if nearest[0] == nearest[1]:
            return True
    return False


def _zones(walk: np.ndarray, points: list, headings: list, lane_b: Any) -> list[tuple]:
    """The runs of lane A's walk that meet lane B, each with the stretch of B it meets."""
    zones, run = [], None
    for s, point, heading in zip(walk.tolist(), points, headings, strict=True):
        s_b, d_b = lane_b.local_coordinates(point)
        inside = 0.0 <= s_b <= lane_b.length
        if inside:
            angle = abs(math.sin(heading - lane_b.heading_at(s_b)))
            inside = abs(d_b) <= BODY_WIDTH + 0.5 * BODY_LENGTH * angle
        if inside:
            run = (
                [s, s, s_b, s_b] if run is None else [run[0], s, min(run[2], s_b), max(run[3], s_b)]
            )
        elif run is not None:
            zones.append(tuple(run))
            run = None
    if run is not None:
        zones.append(tuple(run))
    return zones


def _successors(network: Any, index: LaneIndex) -> list[LaneIndex]:
    """The lanes a vehicle may take at the end of lane ``index``: the same lane id on each next
    road where it has as many lanes, else every lane there."""
    following = network.graph.get(index[1], {})
    count = len(network.graph[index[0]][index[1]])
    out = []
    for to, lanes in following.items():
        ids = [index[2]] if len(lanes) == count else range(len(lanes))
        out.extend((index[1], to, i) for i in ids)
    return out


def lane_paths(
    network: Any, index: LaneIndex, route: list | None, depth: int = DEPTH
) -> Iterator[list[LaneIndex]]:
    """Every sequence of ``depth`` lanes from lane ``index`` on: along ``route`` (lane indices,
    ids may be None) where it says, over every branch of the lane graph where it does not."""
    if depth <= 1:
        yield [index]
        return
    nexts = _successors(network, index)
    planned = [r for r in route or [] if r[0] == index[1]]
    if planned:
        road = planned[0][:2]
        nexts = [n for n in nexts if n[:2] == road] or nexts
    if not nexts:
        yield [index]
        return
    for following in nexts:
        for rest in lane_paths(network, following, route, depth - 1):
            yield [index, *rest]


def _offsets(network: Any, path: list[LaneIndex], s_now: float) -> list[tuple[LaneIndex, float]]:
    """Each lane of ``path`` with the distance (m) from the vehicle to its start."""
    out, offset = [], -s_now
    for index in path:
        out.append((index, offset))
        offset += network.get_lane(index).length
    return out


def conflict_rows(env: Any) -> np.ndarray:
    """``(K, ROW)``: the conflict zones ahead of the ego with the vehicles that may reach them
    (see the module docstring)."""
    base = env.unwrapped
    ego, network = base.vehicle, base.road.network
    table = lane_conflicts(network)
    if not table:
        return np.zeros((0, ROW))
    # the lane the ego follows: its target lane where that is on its road or the next (the lane
    # index is the nearest lane, which flips between branches where they part)
    index = ego.lane_index
    target = getattr(ego, "target_lane_index", None)
    if target is not None and (target[:2] == index[:2] or target[0] == index[0]):
        index = target
    ego_s = network.get_lane(index).local_coordinates(ego.position)[0]
    ego_lanes = {
        entry
        for path in lane_paths(network, index, getattr(ego, "route", None))
        for entry in _offsets(network, path, ego_s)
    }
    rows = []
    for other in base.road.vehicles:
        if other is ego or np.linalg.norm(other.position - ego.position) > REACH:
            continue
        lane = network.get_lane(other.lane_index)
        other_s = lane.local_coordinates(other.position)[0]
        other_lanes = {
            entry
            for path in lane_paths(network, other.lane_index, None)
            for entry in _offsets(network, path, other_s)
        }
        for ego_lane, ego_offset in ego_lanes:
            for other_lane, other_offset in other_lanes:
                for a_in, a_out, b_in, b_out in table.get((ego_lane, other_lane), ()):
                    ego_in = ego_offset + a_in - 0.5 * ego.LENGTH
                    ego_out = ego_offset + a_out + 0.5 * ego.LENGTH
                    other_in = other_offset + b_in - 0.5 * other.LENGTH
                    other_out = other_offset + b_out + 0.5 * other.LENGTH
                    if ego_out <= 0.0 or other_out <= 0.0:
                        continue  # one of them has left the zone
                    zone_lane = network.get_lane(other_lane)
                    priority = network.get_lane(ego_lane).priority - zone_lane.priority
                    rows.append(
                        [ego_in, ego_out, other_in, other_out, float(other.speed),
                         float(np.sign(priority)), float(zone_lane.speed_limit or 0.0)]
                    )  # fmt: skip
    return np.array(rows, dtype=float).reshape(-1, ROW)
