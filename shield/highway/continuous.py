"""The RSS monitor of highway-env's ContinuousAction: linear rows on acceleration and steering.

The action ``u = (u_a, u_s)`` in ``[-1, 1]^2`` maps affinely to the acceleration (m/s^2) and the
front-wheel angle (rad, > 0 turns right) of highway-env's kinematic bicycle, and is held for one
policy period ``T`` (``K`` simulation steps). The others move in their worst case as in
:mod:`shield.highway.monitor` (ahead: brake at ``others.brake_max``; behind: accelerate at
``others.accel_max``; laterally anywhere their lateral speed takes them). Each other vehicle is
handled by the RSS danger-threshold rule, by the direction in which the pair is safe now:

- **in lateral conflict** (its lateral interval over the period overlaps the ego's band, or it is
  crossing traffic) and ahead: a **longitudinal** row. At the end of the period the gap must
  exceed the RSS safe distance with the ego responding then (one simulation step) and braking
  at ``safety_brake``; the gap is concave in time over the period, so it also stays positive.
  The ego's progress along its lane is at most its straight-line progress, so the bound, the
  larger root of a quadratic in the acceleration, is exact for straight driving and safe
  otherwise. Behind and in conflict: the follower's responsibility, no row.
- **laterally apart now** (each box's span across the lane taken with its heading) and either
  alongside over the period or longitudinally unsafe for some allowed acceleration: a
  **lateral** hazard on its side, which bounds the steering (one in lateral conflict ahead
  gets both).

Steering bounds are the sampled-data form of a high-order barrier on the lateral distance (to
the road's edge and to each lateral hazard): ``h = gap - mu`` must stay >= 0 at every simulation
step of the period, and at its end ``gap - mu - D(heading)`` too, where ``D`` is the lateral
distance the ego covers while the next period's held steering turns its heading back parallel to
the lane (heading falling linearly to zero over one period: ``D = v T (1 - cos psi) / psi``).
``D`` is the barrier's first-order term: heading is what closes the lateral distance, and with
actions held for a whole period it cannot be undone faster. The held steering is rolled out on a
grid of steering values (cubically spaced: fine near zero, where speed makes small angles
matter) at both ends of the allowed acceleration range; each side's bound is the last grid
value, moving towards that side, at which every hazard on it keeps the barrier >= 0.

**Curved roads.** The state may be a road state (:mod:`controllers.highway.road_ahead`): the
scene in the route's curvilinear coordinates and the lane's curvature ahead. The rollout then
integrates the bicycle in those coordinates (the lane turning under the ego turns its relative
heading back by ``kappa ds``), and the box's span across the lane grows by how far its corners
bulge out of the curve (``(L/2)^2 |kappa| / 2``). Arc lengths along the ego's lane are longer
than the ego's own path where it runs inside the curve: the RSS rows scale the others'
positions by ``1 - kappa d`` there (:func:`inner_squeeze`). A plain scene is a straight road.

**Steering only** (``longitudinal=False``, highway-env's ContinuousAction with
``longitudinal: False``, as racetrack-v0): the policy steers, and the pedal is the shield's
cruise control (:meth:`HighwayContinuousMonitor.pedal`), commanded to the ego's actuators every
step: towards the road state's cruise speed (at most :data:`CRUISE_ACCELERATION`), never above
the RSS bound. The steering is rolled out at that pedal; the two acceleration rows become its
constant margins, so when even the hardest braking breaks the RSS bound no steering is safe and
the safety controller acts.

Rows ``A u <= b`` (margins ``b - A u``), in this order:

- ``rss_longitudinal``: acceleration <= the RSS bound (m/s^2);
- ``standstill``: acceleration >= ``-speed / T``, no reversing within the period (m/s^2);
- ``lateral_left`` / ``lateral_right``: steering within the left / right bound (rad).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.highway.geometry import (
    half_extents,
    in_lateral_conflict,
    worst_case_ahead,
)
from controllers.highway.road_ahead import RoadAhead, split_road
from controllers.highway.scene import RANGE, Scene
from verifiers.rss import stated_braking_distance

from .monitor import highway_rss_parameters

GRID = 81  # steering values rolled out per acceleration
MAX_SPEED = 40.0  # m/s, highway-env's Vehicle.MAX_SPEED: no acceleration above it
CRUISE_ACCELERATION = 2.0  # m/s^2, the most the cruise control accelerates by towards cruise


def inner_squeeze(road: RoadAhead, gap: float, lateral: float) -> float:
    """The factor (<= 1) that turns an arc length ``gap`` (m, along the ego's lane) into the
    distance along the ego's own path at ``lateral`` (m) from its lane's centre: ``1 - kappa d``
    at its largest over the gap where the ego runs inside the curve, 1 elsewhere. Positions
    along the lane are scaled by it before RSS judges them; speeds are physical already."""
    ahead = np.linspace(0.0, max(gap, 0.0), 8)
    return float(min(1.0, max(np.min(1.0 - road.at(ahead) * lateral), 0.5)))


def affine_map(low: float, high: float) -> tuple[float, float]:
    """``(centre, half range)`` of highway-env's map of ``[-1, 1]`` onto ``[low, high]``."""
    return 0.5 * (low + high), 0.5 * (high - low)


def turn_back(speed: np.ndarray, heading: np.ndarray, period: float) -> np.ndarray:
    """Lateral distance (m) covered while the heading (rad, >= 0 towards the side) falls
    linearly to zero over one ``period`` (s) at ``speed`` (m/s): ``v T (1 - cos psi) / psi``."""
    safe = np.where(heading > 1e-9, heading, 1.0)
    return np.where(heading > 1e-9, speed * period * (1 - np.cos(heading)) / safe, 0.0)


class HighwayContinuousMonitor:
    """Rows and margins of ContinuousAction candidates (see the module docstring).

    Args:
        acceleration_range: m/s^2, the env's map of ``u_a = -1, 1``.
        steering_range: rad, the env's map of ``u_s = -1, 1``.
        safety_brake: m/s^2, the deceleration the safety controller is guaranteed to apply
            (at most ``-acceleration_range[0]``).
    """

    names = ("rss_longitudinal", "standstill", "lateral_left", "lateral_right")

    def __init__(
        self,
        acceleration_range: tuple[float, float] = (-5.0, 5.0),
        steering_range: tuple[float, float] = (-math.pi / 4, math.pi / 4),
        safety_brake: float = 5.0,
        longitudinal: bool = True,
    ) -> None:
        a_low, a_high = (float(v) for v in acceleration_range)
        s_low, s_high = (float(v) for v in steering_range)
        if not (a_low < 0 < a_high and s_low < 0 < s_high):
            raise ValueError(
                "acceleration_range and steering_range must each hold 0 strictly inside, got "
                f"{acceleration_range} and {steering_range}"
            )
        if not 0 < safety_brake <= -a_low:
            raise ValueError(
                f"safety_brake must be in (0, {-a_low}] m/s^2 (what the actions can brake), "
                f"got {safety_brake}"
            )
        self.acceleration_range, self.steering_range = (a_low, a_high), (s_low, s_high)
        self.safety_brake = float(safety_brake)
        self.longitudinal = bool(longitudinal)
        self._last_plan: tuple[bytes, tuple] | None = None
        self._accel_map = affine_map(a_low, a_high)
        self._steer_map = affine_map(s_low, s_high)
        cubic = np.linspace(-1.0, 1.0, GRID) ** 3
        self._grid = np.where(cubic < 0, -s_low * cubic, s_high * cubic)

    def _rss(self, sim_dt: float) -> tuple:
        """``(ego, ego_as_front, others)`` RSS dynamics for this simulation step (cached)."""
        return highway_rss_parameters(sim_dt, self.safety_brake)

    def bounds(self, state: np.ndarray) -> tuple[float, float, float, float]:
        """``(accel_high, accel_low, steer_low, steer_high)``: the physical bounds of the rows
        (m/s^2, rad); a high below a low means no action is safe on that axis."""
        return self._plan(state)[:4]

    def pedal(self, state: np.ndarray) -> float:
        """The cruise control's acceleration (m/s^2) where the policy has no pedal
        (``longitudinal=False``): towards the cruise speed (at most :data:`CRUISE_ACCELERATION`),
        never above the RSS bound, never below the standstill bound."""
        return self._plan(state)[4]

    def _plan(self, state: np.ndarray) -> tuple[float, float, float, float, float]:
        """The bounds of :meth:`bounds` and the cruise pedal (NaN with a pedal of the
        policy's), kept for the last state (the shield's rows and the adapter's pedal read the
        same state each step)."""
        key = np.asarray(state, dtype=float).tobytes()
        if self._last_plan is None or self._last_plan[0] != key:
            self._last_plan = (key, self._plan_for(state))
        return self._last_plan[1]

    def _plan_for(self, state: np.ndarray) -> tuple[float, float, float, float, float]:
        """:meth:`_plan`, computed."""
        scene_state, road = split_road(state)
        scene = Scene.from_state(scene_state)
        ego_p, _, others_p = self._rss(scene.sim_dt)
        steps = max(1, round(scene.policy_dt / scene.sim_dt))
        T = steps * scene.sim_dt
        ego = scene.ego
        speed = max(math.hypot(ego[2], ego[3]), 0.0)
        standstill = max(self.acceleration_range[0], -speed / T)
        others = scene.others
        accel_high = RANGE
        lateral: list[int] = []
        bounds: dict[int, float] = {}  # the longitudinal bound per vehicle ahead, computed once
        if len(others):
            conflict = in_lateral_conflict(scene, T, ego_p.lateral_fluctuation_margin)
            ahead = others[:, 0] > 0
            for j in np.flatnonzero(conflict & ahead).tolist():
                bounds[j] = self._longitudinal_bound(scene, road, j, T, ego_p, others_p)
                accel_high = min(accel_high, bounds[j])
        top = min(self.acceleration_range[1], accel_high)
        pedal = math.nan
        accels = [standstill] if top <= standstill else [standstill, top]
        if not self.longitudinal:  # the cruise control's pedal, and only it, is rolled out
            towards = min((road.cruise - speed) / T, CRUISE_ACCELERATION)
            pedal = max(min(towards, top), standstill)
            accels = [pedal]
        if len(others):
            # apart across the lane now, and alongside over the period or not safe along it
            # whatever the acceleration: a lateral hazard (steering must keep it apart)
            along, across = half_extents(others[:, 5], others[:, 6], others[:, 4])
            ego_along, ego_across = half_extents(ego[5], ego[6], ego[4])
            mu = ego_p.lateral_fluctuation_margin
            apart = np.abs(others[:, 1] - ego[1]) > across + ego_across + mu
            reach = along + ego_along + np.abs(others[:, 2] - speed) * T + 1.0
            alongside = np.abs(others[:, 0]) < reach
            for j in np.flatnonzero(apart).tolist():
                if alongside[j] or not self._longitudinally_safe(
                    scene, road, j, T, min(accels), max(accels), bounds
                ):
                    lateral.append(j)
        steer_low, steer_high = self._steering_bounds(scene, road, steps, accels, lateral)
        return accel_high, standstill, steer_low, steer_high, pedal

    @staticmethod
    def _along(scene: Scene, j: int) -> float:
        """Half the two boxes' spans along the lane (m), each turned by its heading."""
        other, ego = scene.others[j], scene.ego
        return float(
            half_extents(other[5], other[6], other[4])[0] + half_extents(ego[5], ego[6], ego[4])[0]
        )

    def _longitudinal_bound(
        self, scene: Scene, road: RoadAhead, j: int, T: float, ego_p, others_p
    ) -> float:
        """The largest acceleration (m/s^2) that keeps the RSS distance to vehicle ``j`` ahead
        at the period's end; ``-RANGE`` when even stopping within the period does not."""
        ego = scene.ego
        v = max(math.hypot(ego[2], ego[3]), 0.0)
        squeeze = inner_squeeze(road, float(scene.others[j, 0]), float(ego[1]))
        position, speed = worst_case_ahead(
            scene.others[j : j + 1, 0] * squeeze, np.maximum(scene.others[j : j + 1, 2], 0.0),
            others_p.brake_max, [T],
        )  # fmt: skip
        o_s, o_v = float(position[0, 0]), float(speed[0, 0])
        half_len = self._along(scene, j)
        rho, alpha, brake = ego_p.response_time, ego_p.accel_max, ego_p.brake_min
        front = o_v**2 / (2 * others_p.brake_max)
        # gap(x) - max(safe(x), 0) with x the acceleration, v_T = v + x T >= 0
        base = o_s - half_len - v * T  # the end gap at x = 0

        def slack(x: float) -> float:
            v_end = v + x * T
            safe = float(stated_braking_distance(v_end, ego_p, brake)) - front
            return base - 0.5 * T**2 * x - max(safe, 0.0)

        lowest = -v / T
        if slack(lowest) < 0:
            return -RANGE
        # the gap alone: base - T^2 x / 2 >= 0
        by_gap = 2 * base / T**2
        # the RSS distance: base - T^2 x/2 - (v_T rho + alpha rho^2/2 + (v_T + alpha rho)^2/(2B))
        #   + front >= 0, a concave quadratic in x, decreasing for v_T >= 0: its larger root
        w = v + alpha * rho
        qa = T**2 / (2 * brake)
        qb = 0.5 * T**2 + T * rho + w * T / brake
        qc = w**2 / (2 * brake) + v * rho + 0.5 * alpha * rho**2 - front - base
        disc = qb**2 - 4 * qa * qc  # >= 0: the slack at the lowest acceleration is >= 0
        by_rss = (-qb + math.sqrt(max(disc, 0.0))) / (2 * qa)
        # gap - max(safe, 0) = min(gap, gap - safe): both must hold
        return max(min(by_gap, by_rss, RANGE), lowest)

    def _longitudinally_safe(
        self,
        scene: Scene,
        road: RoadAhead,
        j: int,
        T: float,
        a_low: float,
        a_high: float,
        known: dict[int, float],
    ) -> bool:
        """Whether vehicle ``j`` stays RSS-safe longitudinally at the period's end for every
        allowed acceleration (the worst is ``a_high`` for one ahead, ``a_low`` behind);
        ``known`` holds the longitudinal bounds already computed, by vehicle."""
        ego, other = scene.ego, scene.others[j]
        v = max(math.hypot(ego[2], ego[3]), 0.0)
        ego_p, ego_front_p, others_p = self._rss(scene.sim_dt)
        half_len = self._along(scene, j)
        if other[0] > 0:
            if j not in known:
                known[j] = self._longitudinal_bound(scene, road, j, T, ego_p, others_p)
            return known[j] >= a_high
        squeeze = inner_squeeze(road, float(other[0]), float(ego[1]))
        o_v = max(float(other[2]), 0.0)
        o_end = other[0] * squeeze + o_v * T + 0.5 * others_p.accel_max * T**2
        e_v = max(v + a_low * T, 0.0)
        e_end = v * T + 0.5 * a_low * T**2 if v + a_low * T >= 0 else 0.5 * v * v / -a_low
        gap = e_end - o_end - half_len
        rear = float(stated_braking_distance(o_v + others_p.accel_max * T, others_p,
                                             others_p.brake_min))  # fmt: skip
        safe = rear - e_v**2 / (2 * ego_front_p.brake_max)
        return gap > max(safe, 0.0)

    def _steering_bounds(
        self, scene: Scene, road: RoadAhead, steps: int, accels: list[float], lateral: list[int]
    ) -> tuple[float, float]:
        """The steering interval (rad) that keeps every lateral barrier >= 0 (see the module
        docstring), rolled out in the lane's curvilinear coordinates; ``(low, high)`` with
        ``high < low`` when there is none."""
        ego = scene.ego
        dt = scene.sim_dt
        half_len, half_width = 0.5 * ego[5], 0.5 * ego[6]
        grid = self._grid
        beta = np.arctan(0.5 * np.tan(grid))[None, :]  # (1, G)
        period = steps * dt
        v = np.full((len(accels), GRID), math.hypot(ego[2], ego[3]))
        accel = np.asarray(accels, dtype=float)[:, None]
        d = np.full_like(v, ego[1])
        heading = np.full_like(v, ego[4])
        travel = np.zeros_like(v)  # arc length along the lane (m)
        left_edge, right_edge = scene.road_edges
        mu = self._rss(scene.sim_dt)[0].lateral_fluctuation_margin
        others = scene.others[lateral] if lateral else np.empty((0, 8))
        sides = np.where(others[:, 1] > ego[1], 1.0, -1.0) if len(others) else np.empty(0)
        o_half = half_extents(others[:, 5], others[:, 6], others[:, 4])[1]
        right_slack = np.full_like(v, np.inf)
        left_slack = np.full_like(v, np.inf)
        cracked, cut = np.zeros(GRID, dtype=bool), np.zeros(GRID - 1, dtype=bool)
        for k in range(1, steps + 1):
            a = np.where(v > MAX_SPEED, np.minimum(accel, MAX_SPEED - v), accel)
            kappa = road.at(travel)
            progress = v * np.cos(heading + beta) / np.maximum(1.0 - kappa * d, 0.1) * dt
            d = d + v * np.sin(heading + beta) * dt
            heading = heading + v * np.sin(beta) / half_len * dt - kappa * progress
            travel = travel + progress
            v = np.maximum(v + a * dt, 0.0)
            # the box's span across the lane, and how far its corners bulge out of the curve
            bulge = 0.5 * half_len**2 * np.abs(road.at(travel))
            extent = half_width * np.abs(np.cos(heading)) + half_len * np.abs(np.sin(heading))
            extent = extent + bulge
            turn_right = turn_left = 0.0
            if k == steps:  # the distance to turn the heading back, at the period's end
                turn_right = turn_back(v, np.maximum(heading, 0.0), period)
                turn_left = turn_back(v, -np.minimum(heading, 0.0), period)
                # the centre ending off every lane, at a grid steering or between two
                ends_low = np.minimum(d[:, :-1], d[:, 1:])
                ends_high = np.maximum(d[:, :-1], d[:, 1:])
                for low, high in road.cracks.tolist():
                    cracked |= ((d > low) & (d < high)).any(axis=0)
                    cut |= ((ends_low < high) & (ends_high > low)).any(axis=0)
            right = right_edge - (d + extent) - turn_right
            left = (d - extent) - left_edge - turn_left
            t = k * dt
            for o, side, oh in zip(others, sides.tolist(), o_half.tolist(), strict=True):
                o_low = min(o[1], o[1] + o[3] * t)
                o_high = max(o[1], o[1] + o[3] * t)
                if side > 0:
                    right = np.minimum(right, (o_low - oh) - (d + extent) - mu - turn_right)
                else:
                    left = np.minimum(left, (d - extent) - (o_high + oh) - mu - turn_left)
            right_slack = np.minimum(right_slack, right)
            left_slack = np.minimum(left_slack, left)
        right_ok = (right_slack >= 0).all(axis=0)  # (G,), over both accelerations
        left_ok = (left_slack >= 0).all(axis=0)
        low, high = self._side_bound(grid, left_ok, -1), self._side_bound(grid, right_ok, +1)
        if not cut.any():
            return low, high
        beta = math.asin(min(max(float(road.at(0.0)) * half_len, -1.0), 1.0))
        holding = math.atan(2 * math.tan(beta))  # the steering that holds the relative heading
        return self._skip_cracks(low, high, cracked, cut, holding, float(ego[4]))

    def _skip_cracks(
        self,
        low: float,
        high: float,
        cracked: np.ndarray,
        cut: np.ndarray,
        holding: float,
        heading: float,
    ) -> tuple[float, float]:
        """The part of ``[low, high]`` (rad) between the steerings that end the period in a
        crack (``cracked``, per grid value; ``cut``, between neighbouring grid values): the
        part holding ``holding`` (the steering that keeps the heading relative to the lane);
        when that one ends in a crack, the next part the way the ego is heading (``heading``
        rad, > 0 right), so that a lane change crosses the crack within a period. ``(low,
        high)`` with ``high < low`` when no part is left."""
        grid = self._grid
        good = (grid >= low) & (grid <= high) & ~cracked
        if not good.any():
            return high, low
        start = int(np.argmin(np.abs(grid - holding)))
        if not good[start]:
            order = np.arange(start, GRID) if heading >= 0 else np.arange(start, -1, -1)
            ahead = order[good[order]]
            start = int(ahead[0]) if len(ahead) else int(np.flatnonzero(good)[0])
        first, last = start, start
        while first > 0 and good[first - 1] and not cut[first - 1]:
            first -= 1
        while last < GRID - 1 and good[last + 1] and not cut[last]:
            last += 1
        return float(grid[first]), float(grid[last])

    def _side_bound(self, grid: np.ndarray, ok: np.ndarray, side: int) -> float:
        """The furthest grid steering towards ``side`` reached through safe values from the
        safest end (the other side's extreme); beyond the range's other end when none is safe."""
        order = grid if side > 0 else grid[::-1]
        ok = ok if side > 0 else ok[::-1]
        first = int(np.argmax(ok))
        if not ok[first]:  # none: a bound past the other end of the range, so the row fails
            return float(order[0] - side * (grid[-1] - grid[0]))
        run = int(np.argmin(ok[first:])) if not ok[first:].all() else len(ok) - first
        return float(order[first + run - 1])

    def rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (4, 2), b (4,))`` in the action's normalised coordinates (see the module
        docstring); margins in m/s^2 and rad. Steering only (``longitudinal=False``): ``A`` is
        ``(4, 1)``, and the two acceleration rows are the cruise pedal's constant margins."""
        accel_high, accel_low, steer_low, steer_high, pedal = self._plan(state)
        (ca, ka), (cs, ks) = self._accel_map, self._steer_map
        if self.longitudinal:
            A = np.array([[ka, 0.0], [-ka, 0.0], [0.0, -ks], [0.0, ks]])
            b = np.array([accel_high - ca, ca - accel_low, cs - steer_low, steer_high - cs])
        else:
            A = np.array([[0.0], [0.0], [-ks], [ks]])
            b = np.array([accel_high - pedal, pedal - accel_low, cs - steer_low, steer_high - cs])
        return A, np.clip(b, -RANGE, RANGE)

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``b - A u`` for the action u."""
        A, b = self.rows(state)
        return b - A @ np.asarray(action, dtype=float).reshape(A.shape[1])
