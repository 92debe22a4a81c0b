"""Responsibility-Sensitive Safety (Shalev-Shwartz, Shammah, Shashua 2017): minimal safe
distances, dangerous situations and the proper response, vectorised over vehicle pairs.

Conventions (SI units): accelerations and braking decelerations are **positive magnitudes**
(ad-rss-lib 4+ stores braking as negative numbers; convert when comparing). Longitudinal speeds
are ``>= 0`` along each vehicle's own driving direction. The lateral axis points **to the
right**: a lateral speed ``> 0`` moves right, and the "left" vehicle of a pair is the one with
the smaller lateral coordinate. Distances are bumper to bumper (longitudinal) and side to side
(lateral), in lane coordinates. A distance is safe when it is strictly greater than the
minimal safe distance; every ``*_margin`` is ``distance - safe distance`` (> 0 safe).

The formulas follow the reference implementation ad-rss-lib (v5), which the tests check to
1e-6 on generated inputs: each vehicle has its own response time; during it a vehicle
accelerates at ``accel_max`` but not above ``max_speed_on_acceleration`` (nor below zero); the
lateral fluctuation margin is ``(mu_left + mu_right) / 2`` inside the clip at zero, and the
lateral braking term counts only for a vehicle still moving towards the other after its response
time (the paper adds mu outside the clip, and the braking terms always).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable
from dataclasses import dataclass, field, fields

import numpy as np

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class RSSParameters:
    """One vehicle's RSS dynamics (ad-rss-lib's defaults; braking as positive magnitudes).

    Attributes:
        response_time: s, in (0, 10]; ad-rss-lib uses 1 s for the ego and 2 s for others.
        accel_max: m/s^2, the worst-case longitudinal acceleration during the response time.
        brake_min: m/s^2, the braking a vehicle is guaranteed to apply after it (same
            direction, and a vehicle in the wrong lane).
        brake_max: m/s^2, the hardest braking a leading vehicle may apply.
        brake_min_correct: m/s^2, the guaranteed braking of a vehicle in its correct lane
            facing oncoming traffic.
        lateral_accel_max, lateral_brake_min: m/s^2, the lateral counterparts.
        lateral_fluctuation_margin: mu, m, in [0, 1].
        max_speed_on_acceleration: m/s, no acceleration above this during the response time.
        min_longitudinal_distance: m, added to the follower's safe distance.
    """

    response_time: float = 1.0
    accel_max: float = 3.5
    brake_min: float = 4.0
    brake_max: float = 8.0
    brake_min_correct: float = 3.0
    lateral_accel_max: float = 0.2
    lateral_brake_min: float = 0.8
    lateral_fluctuation_margin: float = 0.1
    max_speed_on_acceleration: float = 100.0
    min_longitudinal_distance: float = 0.0

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(
                    f"RSSParameters.{item.name} must be a finite number, got {value!r}"
                )
        if not 0 < self.response_time <= 10:
            raise ValueError(f"response_time must be in (0, 10] s, got {self.response_time}")
        if not 0 < self.brake_min_correct <= self.brake_min <= self.brake_max:
            raise ValueError(
                "braking magnitudes must satisfy 0 < brake_min_correct <= brake_min <= brake_max"
                f" (m/s^2, positive), got {self.brake_min_correct}, {self.brake_min}, "
                f"{self.brake_max}"
            )
        if self.accel_max < 0 or self.lateral_accel_max < 0:
            raise ValueError("accel_max and lateral_accel_max must be >= 0 (m/s^2)")
        if self.lateral_brake_min <= 0:
            raise ValueError("lateral_brake_min must be > 0 (a positive magnitude, m/s^2)")
        if not 0 <= self.lateral_fluctuation_margin <= 1:
            raise ValueError("lateral_fluctuation_margin must be in [0, 1] m")
        if self.max_speed_on_acceleration <= 0 or self.min_longitudinal_distance < 0:
            raise ValueError(
                "max_speed_on_acceleration must be > 0, min_longitudinal_distance >= 0"
            )


@dataclass(frozen=True)
class RSSConfig:
    """The ego's and the other vehicles' dynamics (response times 1 s and 2 s by default)."""

    ego: RSSParameters = field(default_factory=RSSParameters)
    others: RSSParameters = field(default_factory=lambda: RSSParameters(response_time=2.0))


def accelerated_limited_movement(
    v0: ArrayLike, v_cap: ArrayLike, accel: ArrayLike, duration: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Speed and distance after ``duration`` s at ``accel`` from ``v0 >= 0``: the speed stays
    in ``[0, max(v_cap, v0)]`` (a vehicle already above the cap does not accelerate)."""
    v0 = np.asarray(v0, dtype=float)
    v1 = np.minimum(np.maximum(v_cap, v0), np.maximum(0.0, v0 + accel * duration))
    if np.ndim(accel) == 0:  # one vehicle's parameters: the common, cheap case
        t_accel = (v1 - v0) / accel if accel != 0 else np.zeros_like(v1)
    else:
        accel = np.asarray(accel, dtype=float)
        t_accel = np.divide(v1 - v0, accel, out=np.zeros_like(v1 + accel), where=accel != 0)
    distance = v0 * duration + 0.5 * accel * t_accel**2 + (v1 - v0) * (duration - t_accel)
    return v1, distance


def stated_braking_distance(v: ArrayLike, p: RSSParameters, brake: float) -> np.ndarray:
    """Distance covered by a vehicle at ``v`` (m/s) that accelerates for its response time
    (capped) and then brakes at ``brake`` (m/s^2, positive) to a stop."""
    v1, during = accelerated_limited_movement(
        v, p.max_speed_on_acceleration, p.accel_max, p.response_time
    )
    return during + v1**2 / (2.0 * brake)


def safe_distance_same_direction(
    v_front: ArrayLike, v_rear: ArrayLike, front: RSSParameters, rear: RSSParameters
) -> np.ndarray:
    """Minimal safe gap (m) from the rear vehicle's front bumper to the front one's rear bumper:
    the rear vehicle responds (accelerating), then brakes at ``brake_min``; the front one brakes
    at ``brake_max`` at once."""
    rear_travel = stated_braking_distance(v_rear, rear, rear.brake_min)
    front_travel = np.asarray(v_front, float) ** 2 / (2.0 * front.brake_max)
    return np.maximum(rear_travel - front_travel, 0.0) + rear.min_longitudinal_distance


def safe_distance_opposite_direction(
    v_correct: ArrayLike, v_opposite: ArrayLike, correct: RSSParameters, opposite: RSSParameters
) -> np.ndarray:
    """Minimal safe gap (m) between oncoming vehicles: the one in its correct lane brakes at
    ``brake_min_correct`` after responding, the one in the wrong lane at ``brake_min``."""
    return (
        stated_braking_distance(v_correct, correct, correct.brake_min_correct)
        + stated_braking_distance(v_opposite, opposite, opposite.brake_min)
        + max(correct.min_longitudinal_distance, opposite.min_longitudinal_distance)
    )


def lateral_reach(v: ArrayLike, p: RSSParameters, towards: float) -> np.ndarray:
    """Signed lateral travel (m) of a vehicle at lateral speed ``v`` that accelerates
    ``towards`` (+1 right, -1 left) for its response time, plus its braking to lateral rest if it
    still moves that way then."""
    v = np.asarray(v, dtype=float)
    accel = towards * p.lateral_accel_max
    v1 = v + accel * p.response_time
    travel = v * p.response_time + 0.5 * accel * p.response_time**2
    still_towards = towards * v1 >= 0
    return travel + np.where(still_towards, towards * v1**2 / (2.0 * p.lateral_brake_min), 0.0)


def safe_lateral_distance(
    v_lat_left: ArrayLike, v_lat_right: ArrayLike, left: RSSParameters, right: RSSParameters
) -> np.ndarray:
    """Minimal safe lateral gap (m) between the left and the right vehicle of a pair (lateral
    speeds in m/s, > 0 to the right): each moves towards the other during its response time and
    then brakes laterally; plus the fluctuation margin."""
    left_travel = lateral_reach(v_lat_left, left, +1.0)
    right_travel = lateral_reach(v_lat_right, right, -1.0)
    margin = 0.5 * (left.lateral_fluctuation_margin + right.lateral_fluctuation_margin)
    return np.maximum(left_travel - right_travel + margin, 0.0)


def dangerous(longitudinal_margin: ArrayLike, lateral_margin: ArrayLike) -> np.ndarray:
    """A situation is dangerous when it is unsafe both longitudinally and laterally
    (a margin ``<= 0`` is unsafe: safety needs the distance strictly above the safe one)."""
    return (np.asarray(longitudinal_margin) <= 0) & (np.asarray(lateral_margin) <= 0)


def situation_margin(longitudinal_margin: ArrayLike, lateral_margin: ArrayLike) -> np.ndarray:
    """``max(lon, lat)``: > 0 when the pair is safe in at least one direction (not dangerous)."""
    return np.maximum(longitudinal_margin, lateral_margin)


@dataclass(frozen=True)
class AccelerationBounds:
    """The ego's allowed accelerations (m/s^2, signed: > 0 speeds up / moves that way).

    ``longitudinal`` is ``(low, high)``, starting at ``(-brake_max, accel_max)`` and narrowed to
    ``high <= -brake_min`` (or ``-brake_min_correct``) by a dangerous vehicle ahead.
    ``lateral_left`` / ``lateral_right`` cap the lateral acceleration towards that side:
    ``lateral_accel_max``, or ``-lateral_brake_min`` (brake the motion towards it).
    """

    longitudinal: tuple[float, float]
    lateral_left: float
    lateral_right: float
    dangerous_ids: tuple[Hashable, ...] = ()

    @property
    def is_safe(self) -> bool:
        """No vehicle is in a dangerous situation with the ego."""
        return not self.dangerous_ids


@dataclass(frozen=True)
class PairState:
    """One other vehicle's situation with the ego at one time.

    Attributes:
        id: the other vehicle's identity (kept across steps for the danger-threshold rule).
        longitudinal_margin, lateral_margin: m (> 0 safe).
        ego_behind: the ego is behind the other (same direction); it owes the braking.
        other_on_left: the other vehicle is to the ego's left.
        same_lane_overlap: the two overlap laterally (the same lane) when first seen.
        opposite: oncoming traffic; ego_in_correct_lane says which braking the ego owes.
    """

    id: Hashable
    longitudinal_margin: float
    lateral_margin: float
    ego_behind: bool = True
    other_on_left: bool = False
    same_lane_overlap: bool = False
    opposite: bool = False
    ego_in_correct_lane: bool = True


class ProperResponse:
    """The danger-threshold rule, kept per other vehicle over time, and the resulting bounds.

    For each vehicle the last (longitudinally safe, laterally safe) pair before the situation
    became dangerous is remembered; while it is dangerous the ego responds only in the direction
    that was still safe just before (both if both became unsafe at once, or without history; a
    vehicle first seen already dangerous in the ego's lane counts as a longitudinal conflict).
    Longitudinal response: brake at least ``brake_min`` behind a vehicle (``brake_min_correct``
    facing oncoming traffic in the correct lane); a vehicle behind the ego asks nothing of it
    longitudinally. Lateral response: brake the motion towards the unsafe side.
    """

    def __init__(self, ego: RSSParameters | None = None) -> None:
        self.ego = ego or RSSParameters()
        self._before_danger: dict[Hashable, tuple[bool, bool]] = {}

    def reset(self) -> None:
        """Forget every vehicle's history (a new episode)."""
        self._before_danger.clear()

    def update(self, situations: Iterable[PairState]) -> AccelerationBounds:
        """Take this step's situations (vehicles not listed are forgotten) and return the
        ego's acceleration bounds."""
        ego = self.ego
        low, high = -ego.brake_max, ego.accel_max
        left = right = ego.lateral_accel_max
        dangerous_ids, memory = [], {}
        for s in situations:
            lon_safe, lat_safe = s.longitudinal_margin > 0, s.lateral_margin > 0
            if lon_safe or lat_safe:
                memory[s.id] = (lon_safe, lat_safe)
                continue
            before = self._before_danger.get(s.id)
            if before is None and s.same_lane_overlap and not s.opposite:
                before = (True, False)
            memory[s.id] = before if before is not None else (False, False)
            was_lon_safe, was_lat_safe = memory[s.id]
            respond_lon = not (was_lat_safe and not was_lon_safe)
            respond_lat = not (was_lon_safe and not was_lat_safe)
            dangerous_ids.append(s.id)
            if respond_lon and (s.opposite or s.ego_behind):
                brake = (
                    ego.brake_min_correct if s.opposite and s.ego_in_correct_lane else ego.brake_min
                )
                high = min(high, -brake)
            if respond_lat:
                if s.other_on_left:
                    left = min(left, -ego.lateral_brake_min)
                else:
                    right = min(right, -ego.lateral_brake_min)
        self._before_danger = memory
        return AccelerationBounds((low, high), left, right, tuple(dangerous_ids))
