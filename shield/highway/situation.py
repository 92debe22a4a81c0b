"""The RSS situation of a highway scene as it stands: for every other vehicle, the longitudinal
and the lateral margin (distance minus RSS's minimal safe distance, m, > 0 safe), and whether
the ego is in a dangerous situation with some vehicle (both margins ``<= 0``).

These are the rules the meta-action monitor (:mod:`~shield.highway.monitor`) applies at the end
of its predicted period, applied to the scene now, with no prediction and no action: the same
RSS dynamics (:func:`~shield.highway.monitor.highway_rss_parameters`: the ego responds at the
next simulation step and then brakes at ``safety_brake``; the others are highway-env's IDM
vehicles), the same box spans (:func:`~controllers.highway.geometry.half_extents`), crossing
traffic taken to be in lateral conflict, and oncoming traffic judged by RSS's opposite-direction
rule. Distances are bumper to bumper along the ego's lane and side to side across it (the
scene's lane coordinates, ``d > 0`` to the right); longitudinal speeds below zero count as zero,
as RSS's same-direction formulas take them.
"""

from __future__ import annotations

import numpy as np

from controllers.highway.geometry import crossing, half_extents, oncoming
from controllers.highway.scene import RANGE, Scene
from verifiers.rss import (
    dangerous,
    safe_distance_opposite_direction,
    safe_distance_same_direction,
    safe_lateral_distance,
    situation_margin,
)

from .monitor import highway_rss_parameters

SAFETY_BRAKE = 6.0  # m/s^2, the safety controller's deceleration (the presets' RSS brake)


def situation_margins(scene: Scene, safety_brake: float) -> tuple[np.ndarray, np.ndarray]:
    """``(longitudinal, lateral)``: two ``(M,)`` arrays of margins (m, > 0 safe), one entry per
    other vehicle of ``scene``.

    Longitudinal: the gap minus RSS's same-direction safe distance, the vehicle behind owing
    the braking (the ego, at ``safety_brake`` m/s^2, behind a vehicle ahead of it; the other,
    at 4 m/s^2 after 0.5 s, behind the ego, which may brake at 8 m/s^2). Lateral: the gap minus
    RSS's lateral safe distance (both vehicles moving towards each other for their response
    times, plus the fluctuation margin); ``-RANGE`` for crossing traffic
    (:func:`~controllers.highway.geometry.crossing`, wrecks aside). Oncoming traffic
    (:func:`~controllers.highway.geometry.oncoming`) ahead needs RSS's opposite-direction
    distance (the ego braking at ``safety_brake``, the other in its correct lane at its
    ``brake_min_correct``), none once behind."""
    ego_p, ego_as_front, others_p = highway_rss_parameters(scene.sim_dt, safety_brake)
    ego, others = scene.ego, scene.others
    ego_along, ego_across = half_extents(ego[5], ego[6], ego[4])
    along, across = half_extents(others[:, 5], others[:, 6], others[:, 4])
    lon_gap = np.abs(others[:, 0] - ego[0]) - (ego_along + along)
    lat_gap = np.abs(others[:, 1] - ego[1]) - (ego_across + across)
    ego_speed, speeds = max(float(ego[2]), 0.0), np.maximum(others[:, 2], 0.0)
    ahead = others[:, 0] > ego[0]
    lon_safe = np.where(
        ahead,
        safe_distance_same_direction(speeds, ego_speed, others_p, ego_p),
        safe_distance_same_direction(ego_speed, speeds, ego_as_front, others_p),
    )
    # oncoming traffic: RSS's opposite-direction distance while it is ahead, none once behind
    traffic = others[:, 7] < 0.5  # a wreck is an obstacle, neither oncoming nor crossing
    coming = oncoming(others[:, 4]) & traffic
    closing = np.maximum(-others[:, 2], 0.0)
    opposite = safe_distance_opposite_direction(closing, ego_speed, others_p, ego_p)
    lon_safe = np.where(coming, np.where(ahead, opposite, 0.0), lon_safe)
    lat_safe = np.where(
        others[:, 1] < ego[1],  # the other is on the ego's left
        safe_lateral_distance(others[:, 3], ego[3], others_p, ego_p),
        safe_lateral_distance(ego[3], others[:, 3], ego_p, others_p),
    )
    return lon_gap - lon_safe, np.where(
        crossing(others[:, 4]) & traffic, -RANGE, lat_gap - lat_safe
    )


def rss_danger(scene: Scene, safety_brake: float) -> tuple[bool, float]:
    """``(dangerous, margin)``: whether some vehicle is in a dangerous situation with the ego
    (:func:`verifiers.rss.dangerous`: both margins of :func:`situation_margins` ``<= 0``), and
    the least situation margin ``max(longitudinal, lateral)`` over the vehicles (m, capped at
    :data:`~controllers.highway.scene.RANGE`, which it is with no other vehicle); dangerous
    exactly when the margin is ``<= 0``."""
    lon, lat = situation_margins(scene, safety_brake)
    margin = float(np.min(situation_margin(lon, lat), initial=RANGE))
    return bool(dangerous(lon, lat).any()), margin
