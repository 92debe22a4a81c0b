"""The geometry the highway's safety rules share, in the lane coordinates of
:mod:`controllers.highway.scene`: the boxes' spans, lateral conflict, and the worst case of a
vehicle ahead (braking to a stop)."""

from __future__ import annotations

import numpy as np

from .scene import Scene

CROSSING_HEADING = np.pi / 6  # rad: a vehicle heading further off the ego's lane is crossing it


def oncoming(heading: np.ndarray) -> np.ndarray:
    """Whether vehicles heading ``heading`` (rad, off the ego's lane, in ``[-pi, pi)``) come the
    other way: within :data:`CROSSING_HEADING` of the opposite heading (two-way roads)."""
    return np.abs(heading) > np.pi - CROSSING_HEADING


def crossing(heading: np.ndarray) -> np.ndarray:
    """Whether vehicles heading ``heading`` (rad) cross the ego's lane: further than
    :data:`CROSSING_HEADING` off it either way (intersections, roundabouts)."""
    off = np.abs(heading)
    return (off > CROSSING_HEADING) & (off <= np.pi - CROSSING_HEADING)


def half_extents(length: np.ndarray, width: np.ndarray, heading: np.ndarray) -> tuple:
    """``(along, across)``: half the span (m) of boxes of ``length`` x ``width`` turned by
    ``heading`` (rad) off the lane, along and across it."""
    cos, sin = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    return 0.5 * (length * cos + width * sin), 0.5 * (width * cos + length * sin)


def in_lateral_conflict(scene: Scene, horizon: float, mu: float) -> np.ndarray:
    """``(M,)`` bools: the other vehicles whose lateral interval over ``horizon`` s comes within
    ``mu`` m of the ego's box where it is now (each box's span across the lane, turned by its
    heading), and crossing traffic (conservatively)."""
    ego, others = scene.ego, scene.others
    low = np.minimum(others[:, 1], others[:, 1] + others[:, 3] * horizon)
    high = np.maximum(others[:, 1], others[:, 1] + others[:, 3] * horizon)
    half = (
        half_extents(others[:, 5], others[:, 6], others[:, 4])[1]
        + half_extents(ego[5], ego[6], ego[4])[1]
        + mu
    )
    apart = np.maximum(low - ego[1], ego[1] - high) > half
    return ~apart | (np.abs(others[:, 4]) > CROSSING_HEADING)


def worst_case_ahead(
    s: np.ndarray, v: np.ndarray, brake: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(len(t), M)`` and speeds of vehicles at ``s`` (m) and ``v >= 0`` (m/s)
    braking at ``brake`` (m/s^2) to a stop, at the times ``t`` (s)."""
    t = np.asarray(t, dtype=float)[:, None]
    stop = v / brake
    travelled = np.where(t < stop, v * t - 0.5 * brake * t**2, 0.5 * v * stop)
    return s + travelled, np.maximum(v - brake * t, 0.0)
