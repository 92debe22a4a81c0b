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

Modules: :mod:`~verifiers.rss.parameters` (one vehicle's RSS dynamics),
:mod:`~verifiers.rss.distances` (the minimal safe distances), :mod:`~verifiers.rss.response`
(dangerous situations and the proper response). Imports nothing of ours outside this package.
"""

from .distances import (
    ArrayLike,
    accelerated_limited_movement,
    lateral_reach,
    safe_distance_opposite_direction,
    safe_distance_same_direction,
    safe_lateral_distance,
    stated_braking_distance,
)
from .parameters import RSSConfig, RSSParameters
from .response import AccelerationBounds, PairState, ProperResponse, dangerous, situation_margin

__all__ = [
    "AccelerationBounds",
    "ArrayLike",
    "PairState",
    "ProperResponse",
    "RSSConfig",
    "RSSParameters",
    "accelerated_limited_movement",
    "dangerous",
    "lateral_reach",
    "safe_distance_opposite_direction",
    "safe_distance_same_direction",
    "safe_lateral_distance",
    "situation_margin",
    "stated_braking_distance",
]
