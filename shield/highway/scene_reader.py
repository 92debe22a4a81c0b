"""The highway adapter's eyes: the true traffic scene from ``env.unwrapped``, in the flat layout
of :mod:`controllers.highway.scene`.

The observation hides vehicles behind the ego and saturates at long range, so the scene is read
from the simulator itself: every vehicle within :data:`~controllers.highway.scene.RANGE` m, in
the ego's current lane's coordinates, and every solid road object there (an obstacle is a
row at rest).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.highway.scene import RANGE

Frame = Callable[[Any], tuple[float, float, float]]
"""``vehicle -> (s, d, lane heading)``: a vehicle's place in the ego's coordinates (m, m, rad)."""


def lane_frame(lane: Any, ego_s: float) -> Frame:
    """The frame of the ego's current ``lane``, the ego at ``s = ego_s`` on it (m)."""

    def place(vehicle: Any) -> tuple[float, float, float]:
        s, d = lane.local_coordinates(vehicle.position)
        return float(s) - ego_s, float(d), float(lane.heading_at(s))

    return place


def _vehicle_row(frame: Frame, vehicle: Any) -> list[float]:
    s, d, lane_heading = frame(vehicle)
    heading = float((vehicle.heading - lane_heading + np.pi) % (2 * np.pi) - np.pi)
    speed = float(vehicle.speed)
    return [
        s, d, speed * np.cos(heading), speed * np.sin(heading), heading,
        float(vehicle.LENGTH), float(vehicle.WIDTH), float(getattr(vehicle, "crashed", False)),
    ]  # fmt: skip


def _lane_change_room(network: Any, ego: Any, lanes: int) -> tuple[int, int, int]:
    """``(target lane offset, lanes left, lanes right)`` for the scene's header.

    The target lane is counted from the ego's lane on its road, or on the next road where that
    has as many lanes (the ids run on), else taken as the ego's own. A side counts its lanes
    only while highway-env would accept a lane change there: ``LANE_LEFT``/``LANE_RIGHT`` move
    the target to the neighbouring lane of the target's road only if that lane is reachable
    from the ego's position (not forbidden, within two lane widths, its start passed); where
    it is not (a road's end, a roundabout's entry), the side counts only up to the current
    target, so that the monitors predict the refused change as keeping the target."""
    index = tuple(ego.lane_index)
    lane_id = int(index[2])
    left, right = lane_id, lanes - 1 - lane_id
    target = tuple(getattr(ego, "target_lane_index", index))
    if target[:2] == index[:2] or (
        target[0] == index[1] and len(network.graph[target[0]][target[1]]) == lanes
    ):
        offset = int(target[2]) - lane_id
    else:
        offset = 0
    if not hasattr(ego, "target_lane_index"):
        return offset, left, right
    count = len(network.graph[target[0]][target[1]])
    for step in (-1, 1):
        changed = int(np.clip(int(target[2]) + step, 0, count - 1))
        accepted = changed != int(target[2]) and network.get_lane(
            (target[0], target[1], changed)
        ).is_reachable_from(ego.position)
        if not accepted and step < 0:
            left = min(left, max(0, -offset))
        elif not accepted:
            right = min(right, max(0, offset))
    return offset, left, right


def read_scene(
    env: gym.Env, vehicle: Any = None, first: Sequence[Any] = (), frame: Frame | None = None
) -> np.ndarray:
    """The flat scene around ``vehicle`` (default: the env's first controlled vehicle).

    The vehicles in ``first`` (other than ``vehicle``) take the rows right after the ego's, in
    their order, whatever their distance; the rest follow within :data:`RANGE`. ``frame``
    places them (default: the ego's current lane's coordinates, :func:`lane_frame`; a curved
    road's route frame is :func:`shield.highway.curved_road.route_frame`)."""
    base = env.unwrapped
    ego = vehicle if vehicle is not None else base.vehicle
    road = base.road
    lane = road.network.get_lane(ego.lane_index)
    ego_s = float(lane.local_coordinates(ego.position)[0])
    frame = frame or lane_frame(lane, ego_s)
    side = road.network.all_side_lanes(ego.lane_index)
    offset, left, right = _lane_change_room(road.network, ego, len(side))
    grid = np.asarray(getattr(ego, "target_speeds", [ego.speed]), dtype=float)
    config = base.config
    header = [
        1.0 / config["simulation_frequency"],
        1.0 / config["policy_frequency"],
        float(lane.width_at(ego_s)),
        left,
        right,
        float(getattr(ego, "target_speed", ego.speed)),
        offset,
        float(grid[0]),
        float(grid[-1]),
        len(grid),
        0,
    ]
    rows = [_vehicle_row(frame, ego)]
    placed = [v for v in first if v is not ego]
    rows.extend(_vehicle_row(frame, v) for v in placed)
    # the vehicles, then the solid objects one can collide with (merge-v0's obstacle at the end of
    # the ramp's lane, stopped: a row at speed 0)
    solid = [o for o in road.objects if o.collidable and o.solid]
    for other in [*road.vehicles, *solid]:
        if other is ego or any(other is v for v in placed):
            continue
        row = _vehicle_row(frame, other)
        if abs(row[0]) <= RANGE:
            rows.append(row)
    return np.array(header + [value for row in rows for value in row], dtype=float)
