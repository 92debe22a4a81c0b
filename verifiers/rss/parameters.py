"""RSS dynamics of one vehicle (:class:`RSSParameters`) and of the ego with the others
(:class:`RSSConfig`); braking as positive magnitudes (see :mod:`verifiers.rss`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields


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
