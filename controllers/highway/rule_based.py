"""Safety controllers for highway-env's ego vehicle, usable alone as baselines or as a shield's SC.

They read the flat scene of :mod:`controllers.highway.scene`. For the DiscreteMetaAction space,
:class:`RSSBrake`, :class:`RSSFollower` and :class:`IDMFollower` give two things: a meta-action,
and a commanded longitudinal acceleration (m/s^2, signed) that the highway adapter applies to
the ego's actuators while the safety controller drives. The override is needed because the
meta-actions cannot brake below the lowest target speed (20 m/s by default): SLOWER there has no
authority. All three keep the ego's target lane (they never change lanes; the ego's own steering
controller keeps it in lane). For ContinuousAction, :class:`LaneKeepingBrake` gives the
normalised action itself (the NMPC of :mod:`controllers.highway.nmpc` is the optimising
alternative). Each also drives alone, as a baseline:
:func:`shield.highway.actuator.controller_action`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .road_ahead import split_road
from .scene import Scene


def _index(action_names: Mapping[int, str], name: str, fallback: str = "IDLE") -> int:
    by_name = {v: k for k, v in action_names.items()}
    if name in by_name:
        return int(by_name[name])
    if fallback in by_name:
        return int(by_name[fallback])
    raise ValueError(f"the action space has neither {name} nor {fallback}: {dict(action_names)}")


class RSSBrake:
    """The RSS proper response, longitudinally: brake at ``deceleration`` m/s^2 (between the
    RSS ``brake_min`` and ``brake_max``) to a stop, in lane.

    ``maneuver_margins`` (``state -> margins``, e.g. the highway monitor's
    ``braking_margins``) tells the shield the margins of the braking itself, which the SLOWER
    meta-action it sends does not have (SLOWER alone cannot brake below the lowest target
    speed)."""

    def __init__(
        self,
        action_names: Mapping[int, str],
        deceleration: float = 6.0,
        maneuver_margins: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        if not deceleration > 0:
            raise ValueError(
                f"deceleration must be a positive magnitude (m/s^2), got {deceleration}"
            )
        self.deceleration = float(deceleration)
        self.action = _index(action_names, "SLOWER")
        if maneuver_margins is not None:
            self.maneuver_margins = maneuver_margins

    def __call__(self, state: np.ndarray) -> int:
        """The meta-action (SLOWER)."""
        return self.action

    def acceleration(self, state: np.ndarray) -> float:
        """``-deceleration`` while moving, 0 at a stop."""
        speed = Scene.from_state(state).ego[2]
        return -self.deceleration if speed > 0 else 0.0


class RSSFollower(RSSBrake):
    """The RSS proper response that brakes no harder than the scene requires: each period, the
    largest of ``pedals`` (m/s^2, held for the period) whose margins all hold; when none does,
    braking at ``deceleration``, unless a pedal keeps more of the margins (inside a junction,
    clearing it keeps the conflict zones' margin where stopping in the way would not): then of
    those the one whose smallest margin is largest.

    Braking at a fixed rate until some meta-action is safe again over-brakes: highway-env's
    speed controller commands 10-20 m/s^2 from well below its target speeds, so no meta-action
    passes while the ego is slow, and the ego was braked to a crawl behind a lead that was
    pulling away. The follower keeps the ego as fast as the vehicle ahead and those that can
    cut in allow.

    Args:
        action_names, deceleration: as :class:`RSSBrake`.
        braking_margins: ``state -> margins`` of the braking (the monitors' ``braking_margins``).
        pedals: the accelerations the pedal may hold (m/s^2, any order).
        pedal_margins: ``state -> (len(pedals), k)``, each pedal's margins in ``pedals`` order
            (the monitors' ``pedal_margins``), ``>= 0`` safe.
    """

    def __init__(
        self,
        action_names: Mapping[int, str],
        deceleration: float,
        braking_margins: Callable[[np.ndarray], np.ndarray],
        pedals: Sequence[float],
        pedal_margins: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        super().__init__(action_names, deceleration)
        self.pedals = np.asarray(pedals, dtype=float).reshape(-1)
        if self.pedals.size == 0 or not np.isfinite(self.pedals).all():
            raise ValueError(f"pedals must be finite accelerations (m/s^2), got {pedals}")
        self._braking, self._pedal_margins = braking_margins, pedal_margins
        self._last: tuple[bytes, float, np.ndarray] | None = None

    def _choice(self, state: np.ndarray) -> tuple[float, np.ndarray]:
        """``(acceleration, its margins)`` at ``state``, computed once per state."""
        state = np.asarray(state, dtype=float)
        key = state.tobytes()
        if self._last is None or self._last[0] != key:
            margins = np.asarray(self._pedal_margins(state), dtype=float)
            safe = np.flatnonzero((margins >= 0).all(axis=1))
            if safe.size:
                best = int(safe[np.argmax(self.pedals[safe])])
                self._last = (key, float(self.pedals[best]), margins[best])
            else:  # the one that keeps the most margins, the braking first among them
                braking = np.asarray(self._braking(state), dtype=float)
                options = np.vstack([braking, margins])
                kept = (options >= 0).sum(axis=1)
                tied = np.flatnonzero(kept == kept.max())
                least = np.nan_to_num(options[tied].min(axis=1), nan=-np.inf)
                best = 0 if tied[0] == 0 else int(tied[np.argmax(least)])
                acceleration = -self.deceleration if best == 0 else float(self.pedals[best - 1])
                self._last = (key, acceleration, options[best])
        return self._last[1], self._last[2]

    def acceleration(self, state: np.ndarray) -> float:
        """The largest safe pedal; when none is safe, the braking or a pedal that keeps more
        margins (class docstring), m/s^2 (the actuator stops braking at standstill)."""
        return self._choice(state)[0]

    def maneuver_margins(self, state: np.ndarray) -> np.ndarray:
        """The margins of what :meth:`acceleration` commands."""
        return self._choice(state)[1]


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
        scene = Scene.from_state(state)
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


class LaneKeepingBrake:
    """The safety controller for ContinuousAction: brake at ``deceleration`` m/s^2 to a stop
    (no further than the speed allows within the policy period, so never into reverse) and steer
    so that the heading turns back towards the centre of the ego's lane over the period.

    The action is held for the whole policy period ``T``, so the steering is chosen for the
    period, not for an instant: the heading reference is the one that closes the lateral offset
    in ``2 T`` (at most 0.2 rad), and the wheel angle is the one whose yaw rate reaches it at
    the end of the period.

    Args:
        acceleration_range, steering_range: the env's maps of ``[-1, 1]`` (m/s^2, rad).
        deceleration: m/s^2, positive, at most ``-acceleration_range[0]``.
    """

    def __init__(
        self,
        acceleration_range: tuple[float, float] = (-5.0, 5.0),
        steering_range: tuple[float, float] = (-np.pi / 4, np.pi / 4),
        deceleration: float = 5.0,
    ) -> None:
        if not 0 < deceleration <= -acceleration_range[0]:
            raise ValueError(
                f"deceleration must be in (0, {-acceleration_range[0]}] m/s^2, got {deceleration}"
            )
        self.acceleration_range = tuple(float(v) for v in acceleration_range)
        self.steering_range = tuple(float(v) for v in steering_range)
        self.deceleration = float(deceleration)
        #: the constant last resort (braking at ``deceleration``, wheels straight), normalised
        self.emergency_action = np.array([
            _normalise(-self.deceleration, self.acceleration_range),
            _normalise(0.0, self.steering_range),
        ])  # fmt: skip

    def physical(self, state: np.ndarray) -> tuple[float, float]:
        """``(acceleration m/s^2, steering rad)`` of the action; on a curved road (a road state,
        :mod:`~controllers.highway.road_ahead`) the yaw rate also follows the lane's curvature."""
        scene_state, road = split_road(state)
        scene = Scene.from_state(scene_state)
        ego = scene.ego
        speed = float(np.hypot(ego[2], ego[3]))
        period = max(1, round(scene.policy_dt / scene.sim_dt)) * scene.sim_dt
        acceleration = -min(self.deceleration, speed / period)
        if speed < 0.1:
            return acceleration, 0.0
        reference = float(np.clip(np.arctan(-ego[1] / (2 * period * speed)), -0.2, 0.2))
        half_length = 0.5 * ego[5]
        mean_speed = max(speed + 0.5 * acceleration * period, 0.1)
        curvature = float(road.at(0.5 * mean_speed * period))
        turn = (reference - ego[4]) / period + curvature * mean_speed  # the yaw rate (rad/s)
        slip = np.arcsin(np.clip(turn * half_length / mean_speed, -1, 1))
        steering = float(np.arctan(2 * np.tan(slip)))
        return acceleration, float(np.clip(steering, *self.steering_range))

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The normalised action ``(u_a, u_s)`` in ``[-1, 1]^2``."""
        acceleration, steering = self.physical(state)
        return np.array([_normalise(acceleration, self.acceleration_range),
                         _normalise(steering, self.steering_range)])  # fmt: skip


def _normalise(value: float, bounds: tuple[float, float]) -> float:
    """The inverse of highway-env's map of ``[-1, 1]`` onto ``bounds``, clipped."""
    low, high = bounds
    return float(np.clip(2 * (value - low) / (high - low) - 1, -1.0, 1.0))
