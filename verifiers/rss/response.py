"""Dangerous situations and the RSS proper response: the danger-threshold rule kept per other
vehicle over time, and the ego's acceleration bounds it implies (conventions:
:mod:`verifiers.rss`)."""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from .distances import ArrayLike
from .parameters import RSSParameters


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
