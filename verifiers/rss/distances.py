"""RSS minimal safe distances, longitudinal (same and opposite direction) and lateral,
vectorised over vehicle pairs (conventions: :mod:`verifiers.rss`)."""

from __future__ import annotations

import numpy as np

from .parameters import RSSParameters

ArrayLike = float | np.ndarray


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
