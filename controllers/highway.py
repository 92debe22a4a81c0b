"""Safety controllers for highway-env's ego vehicle, usable alone as baselines or as a shield's SC.

They read the flat scene of :mod:`shield.highway.scene` and give two things: a meta-action
for the env's DiscreteMetaAction space, and a commanded longitudinal acceleration (m/s^2,
signed) that the highway adapter applies to the ego's actuators while the safety controller
drives. The override is needed because the meta-actions cannot brake below the lowest target
speed (20 m/s by default): SLOWER there has no authority. Both keep the ego's target lane
(they never change lanes; the ego's own steering controller keeps it in lane).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def _index(action_names: Mapping[int, str], name: str, fallback: str = "IDLE") -> int:
    by_name = {v: k for k, v in action_names.items()}
    if name in by_name:
        return int(by_name[name])
    if fallback in by_name:
        return int(by_name[fallback])
    raise ValueError(f"the action space has neither {name} nor {fallback}: {dict(action_names)}")


def _scene(state: np.ndarray):
    from shield.highway.scene import Scene

    return Scene.from_state(state)


class RSSBrake:
    """The RSS proper response, longitudinally: brake at ``deceleration`` m/s^2 (between the
    RSS ``brake_min`` and ``brake_max``) to a stop, in lane."""

    def __init__(self, action_names: Mapping[int, str], deceleration: float = 6.0) -> None:
        if not deceleration > 0:
            raise ValueError(
                f"deceleration must be a positive magnitude (m/s^2), got {deceleration}"
            )
        self.deceleration = float(deceleration)
        self.action = _index(action_names, "SLOWER")

    def __call__(self, state: np.ndarray) -> int:
        """The meta-action (SLOWER)."""
        return self.action

    def acceleration(self, state: np.ndarray) -> float:
        """``-deceleration`` while moving, 0 at a stop."""
        speed = _scene(state).ego[2]
        return -self.deceleration if speed > 0 else 0.0


class IDMFollower:
    """Car following by the Intelligent Driver Model behind the nearest vehicle in the ego's
    lane (gap bumper to bumper), bounded to ``[-max_brake, comfort_accel]`` m/s^2."""

    def __init__(
        self,
        action_names: Mapping[int, str],
        desired_speed: float = 25.0,
        time_gap: float = 1.5,
        jam_gap: float = 5.0,
        comfort_accel: float = 3.0,
        comfort_brake: float = 5.0,
        max_brake: float = 8.0,
        delta: float = 4.0,
    ) -> None:
        self.desired_speed, self.time_gap, self.jam_gap = desired_speed, time_gap, jam_gap
        self.comfort_accel, self.comfort_brake = comfort_accel, comfort_brake
        self.max_brake, self.delta = max_brake, delta
        self.actions = {name: _index(action_names, name) for name in ("FASTER", "IDLE", "SLOWER")}

    def acceleration(self, state: np.ndarray) -> float:
        """The IDM acceleration (m/s^2)."""
        scene = _scene(state)
        v = max(float(scene.ego[2]), 0.0)
        a = self.comfort_accel * (1 - (v / self.desired_speed) ** self.delta)
        others = scene.others
        if len(others):
            same_lane = np.abs(others[:, 1] - scene.ego[1]) < 0.5 * scene.lane_width
            ahead = same_lane & (others[:, 0] > 0)
            if ahead.any():
                j = int(np.argmin(np.where(ahead, others[:, 0], np.inf)))
                gap = max(others[j, 0] - 0.5 * (others[j, 5] + scene.ego[5]), 0.1)
                closing = v - others[j, 2]
                wanted = (
                    self.jam_gap
                    + v * self.time_gap
                    + v * closing / (2 * np.sqrt(self.comfort_accel * self.comfort_brake))
                )
                a -= self.comfort_accel * (max(wanted, 0.0) / gap) ** 2
        return float(np.clip(a, -self.max_brake, self.comfort_accel))

    def __call__(self, state: np.ndarray) -> int:
        """The meta-action closest in sign to the IDM acceleration."""
        a = self.acceleration(state)
        return self.actions["FASTER" if a > 0.5 else "SLOWER" if a < -0.5 else "IDLE"]


def aggressive_driver(observation: object) -> int:
    """A baseline policy for highway-env's meta-actions: FASTER 70 % of the time, else a random
    lane change (``numpy.random``, which the evaluation seeds per episode)."""
    if np.random.random() < 0.7:
        return 3  # FASTER
    return int(np.random.choice([0, 2]))  # LANE_LEFT or LANE_RIGHT
