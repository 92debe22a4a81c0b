"""The RSS monitor of highway-env's meta-actions: each candidate's outcome, predicted and judged.

For every meta-action the ego's own controller law (highway-env's ``MDPVehicle``: target speed
by FASTER/SLOWER on its speed grid, target lane by LANE_LEFT/RIGHT, the proportional speed
controller and the lateral-heading-steering cascade on a kinematic bicycle) is rolled out over
one policy period at the simulation step, vectorised over the candidates, in the ego lane's
frame (lanes taken as straight over the period). The other vehicles move in their worst case:
those ahead brake at ``others.brake_max``, those behind accelerate at ``others.accel_max``, and
laterally each may be anywhere between its position and where its lateral speed takes it (a
lane change may end at any moment); when the ego changes lanes, a vehicle on the far side of
its target lane (within 1.5 lanes of its centre) may also be anywhere between its position and
that centre, reached at the step's end (it may be merging into the same lane: highway-env's
vehicles start a lane change within a step), unless its motion is known (the scene's
``known_intents``: AVs already decided this step).

Constraints (metres, > 0 safe, capped at :data:`~controllers.highway.scene.RANGE`):

- ``rss_ahead``: for every vehicle ahead, the RSS situation margin ``max(lon, lat)`` at the end
  of the period, with the ego responding then (response time one simulation step, braking at
  ``ego.brake_min``: the safety controller's guaranteed deceleration), and no overlap of the two
  boxes at any step of the period (each box's spans along and across the lane taken with its
  heading);
- ``rss_behind``: the same for the vehicles behind, counted only for candidates that move the
  ego towards another lane (a vehicle behind in the ego's lane is responsible for its own
  distance; cutting in front of one is the ego's doing);
- ``road``: the smallest distance from the ego's sides to the road's edges over the period.

A vehicle heading more than 30 degrees off the ego's lane (crossing traffic at intersections
and roundabouts) is taken to be in lateral conflict with the ego, conservatively, as
ad-rss-lib does at intersections: only the longitudinal distance can make that pair safe. A
vehicle within 30 degrees of the opposite heading is oncoming traffic (two-way roads): it keeps
its lateral margin, comes on over the period speeding up at ``others.accel_max`` while ahead,
and at the period's end needs RSS's opposite-direction distance (the ego braking at its
``brake_min``, the other, in its correct lane, at ``others.brake_min_correct``); once behind it
draws away and needs none. A crashed vehicle (a wreck, which highway-env brings to a stop) is
neither crossing nor oncoming, whatever way it points: it is an obstacle, judged by its box and
RSS's distance to a vehicle ahead.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping

import numpy as np

from controllers.highway.geometry import CROSSING_HEADING, crossing, half_extents, oncoming
from controllers.highway.scene import RANGE, Scene
from verifiers.rss import RSSParameters, lateral_reach, situation_margin, stated_braking_distance

from .actuator import ACCELERATION_CAP
from .kernel_call import KernelCall, compiled_margins
from .kernel_call import kernel_fits as kernel_fits  # the monitors' test of the kernel's reach

ACTION_KINDS = {"IDLE": 0, "FASTER": 1, "SLOWER": 2, "LANE_LEFT": 3, "LANE_RIGHT": 4, "BRAKE": 5}
BRAKE_CANDIDATE = -1  # the candidate number of the safety controller's braking override
PEDALS = (-5.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
"""m/s^2, the accelerations the safety controller's pedal may hold for a period, besides its
braking (:class:`~controllers.highway.rule_based.RSSFollower` takes the largest that is safe)."""
PEDAL_CANDIDATES = np.arange(-2, -2 - len(PEDALS), -1)
"""The candidate numbers of the pedal at :data:`PEDALS`, in that order."""
PEDAL_ZERO = 100.0  # a pedal's kernel kind is PEDAL_ZERO + its acceleration (_rss_margins.c)


def steering_command(
    offset: float,
    heading: float,
    speed: float,
    half_length: float,
    kp_lateral: float,
    kp_heading: float,
    max_steering: float,
) -> float:
    """highway-env's lane-tracking steering (rad, > 0 turns right): the lateral offset from the
    target (m, > 0 right of it) -> heading reference -> yaw rate -> slip -> front-wheel angle
    (``ControlledVehicle.steering_control`` in the lane's frame, lanes taken as straight)."""
    safe = speed if abs(speed) > 1e-2 else (1e-2 if speed >= 0 else -1e-2)
    command = math.asin(min(1.0, max(-1.0, -kp_lateral * offset / safe)))
    reference = min(math.pi / 4, max(-math.pi / 4, command))
    rate = kp_heading * (((reference - heading) + math.pi) % (2 * math.pi) - math.pi)
    slip = math.asin(min(1.0, max(-1.0, half_length / safe * rate)))
    return min(max_steering, max(-max_steering, math.atan(2 * math.tan(slip))))


class CandidateMonitor:
    """What a meta-action monitor derives from its ``candidate_margins(state, candidates)``:
    the margins of fixed candidates as a function of the state, one action's margins, the
    braking override's, and no rows (discrete monitors give none)."""

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, k)``: the margins of N candidates (the monitor's own)."""
        raise NotImplementedError

    def candidates_function(self, candidates: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """``state -> (N, k)``: the margins of these candidates at any state (what a shield whose
        candidates never change calls every step); here :meth:`candidate_margins` with them."""
        candidates = np.array(candidates).reshape(-1)
        return lambda state: self.candidate_margins(state, candidates)

    def braking_margins(self, state: np.ndarray) -> np.ndarray:
        """The margins of the safety controller's braking override (to a stop, in the target
        lane), which is what drives while the SC acts."""
        return self.candidate_margins(state, np.array([BRAKE_CANDIDATE]))[0]

    def pedal_margins(self, state: np.ndarray) -> np.ndarray:
        """``(len(PEDALS), k)``: the margins of the safety controller's pedal held at each of
        :data:`PEDALS` for the period (in the target lane), in that order."""
        return self.candidate_margins(state, PEDAL_CANDIDATES)

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The margins of one meta-action."""
        return self.candidate_margins(state, np.asarray(action).reshape(1))[0]

    def rows(self, state: np.ndarray) -> None:
        """Discrete monitors give no rows."""
        return None


class CompiledCandidateMonitor(CandidateMonitor):
    """A candidate monitor whose margins come from the compiled kernel where it serves (one
    :class:`~shield.highway.kernel_call.KernelCall` per candidate set) and from the subclass's
    numpy path ``_numpy_margins(state, candidates)`` otherwise.

    Args:
        kinds: ``candidates -> kinds``, the candidates' :data:`ACTION_KINDS` numbers.
        kernel_parameters: ``sim_dt -> vector``, the kernel's parameters (those of
            :class:`~shield.highway.kernel_call.KernelCall`), or None: the numpy path serves
            every call.

    Attributes:
        compiled: whether the compiled kernel serves the calls it holds (it was built and
            asked for).
    """

    names: tuple[str, ...]

    def __init__(
        self,
        kinds: Callable[[np.ndarray], np.ndarray],
        kernel_parameters: Callable[[float], np.ndarray] | None,
    ) -> None:
        self.compiled = kernel_parameters is not None and compiled_margins is not None
        self._kinds_of, self._kernel_parameters = kinds, kernel_parameters
        self._functions: dict[tuple[str, bytes], Callable[[np.ndarray], np.ndarray]] = {}

    def _numpy_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, k)``: the margins in numpy (a contiguous float64 ``state``)."""
        raise NotImplementedError

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, k)``: each candidate's margins, in :attr:`names` order."""
        candidates = np.asarray(candidates).reshape(-1)
        key = (candidates.dtype.str, candidates.tobytes())
        function = self._functions.get(key)
        if function is None:
            function = self._functions[key] = self.candidates_function(candidates)
        return function(state)

    def candidates_function(self, candidates: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """``state -> (N, k)``: the margins of these candidates at any state, by one compiled
        call where the kernel serves."""
        candidates = np.array(candidates).reshape(-1)

        def fallback(state: np.ndarray) -> np.ndarray:
            return self._numpy_margins(np.ascontiguousarray(state, dtype=float), candidates)

        if not self.compiled:
            return fallback
        kinds = self._kinds_of(candidates)
        return KernelCall(self.names, kinds, self._kernel_parameters, fallback)


@functools.lru_cache(maxsize=64)
def highway_rss_parameters(
    sim_dt: float, safety_brake: float
) -> tuple[RSSParameters, RSSParameters, RSSParameters]:
    """``(ego, ego_as_front, others)`` RSS dynamics calibrated to highway-env's vehicles.

    The ego responds at the next simulation step (``sim_dt`` s) and then the safety controller
    brakes at ``safety_brake`` m/s^2. Others are highway-env's IDM vehicles, whose acceleration
    is clipped to +-6 m/s^2 and whose free-road acceleration is at most 3 m/s^2; they react
    within half a second and brake at least 4 m/s^2 when they must. A vehicle behind must
    expect the ego to brake as hard as the meta-actions can (8 m/s^2).
    """
    ego = RSSParameters(
        response_time=sim_dt, accel_max=3.5, brake_min=safety_brake,
        brake_max=max(8.0, safety_brake), brake_min_correct=min(3.0, safety_brake),
    )  # fmt: skip
    ego_as_front = RSSParameters(response_time=sim_dt, brake_min=4.0, brake_max=8.0)
    others = RSSParameters(response_time=0.5, accel_max=3.0, brake_min=4.0, brake_max=6.0)
    return ego, ego_as_front, others


class HighwayRSSMonitor(CompiledCandidateMonitor):
    """Margins of every DiscreteMetaAction candidate (see the module docstring).

    Args:
        action_names: index -> meta-action name (``env.unwrapped.action_type.actions``).
        safety_brake: m/s^2, the deceleration the safety controller applies.
        compiled: use the compiled kernel (``_rss_margins``, built at install where a C
            compiler exists; the same computation as the numpy path, which serves otherwise).
        acceleration_cap: m/s^2, the most the ego's actuators accelerate
            (:data:`~shield.highway.actuator.ACCELERATION_CAP`, which the adapter enforces).
        crossing_by_zones: crossing and oncoming traffic (every vehicle heading more than the
            crossing angle off the ego's lane) is judged by conflict zones elsewhere
            (:mod:`~shield.highway.junction`), so here only by the boxes' overlap over the
            period (its lateral margin ``+RANGE``), not taken to be in lateral conflict.
    """

    names = ("rss_ahead", "rss_behind", "road")

    def __init__(
        self,
        action_names: Mapping[int, str],
        safety_brake: float = 6.0,
        compiled: bool = True,
        acceleration_cap: float = ACCELERATION_CAP,
        crossing_by_zones: bool = False,
    ) -> None:
        from highway_env.vehicle.controller import ControlledVehicle

        self.action_names = dict(action_names)
        self.safety_brake = float(safety_brake)
        self.acceleration_cap = float(acceleration_cap)
        self.crossing_margin = RANGE if crossing_by_zones else -RANGE  # their lateral margin
        self._law = ControlledVehicle  # gains and limits of highway-env's controller
        self._parameters: dict[float, tuple] = {}
        self._kind_cache: dict[bytes, np.ndarray] = {}
        super().__init__(self._kinds, (lambda sim_dt: self._rss(sim_dt)[3]) if compiled else None)

    def _name(self, action: int) -> str:
        """The meta-action's name; ``BRAKE`` for :data:`BRAKE_CANDIDATE`, ``PEDAL`` for the
        :data:`PEDAL_CANDIDATES`; unknown ones idle."""
        if action < 0:
            return "BRAKE" if action == BRAKE_CANDIDATE else "PEDAL"
        return self.action_names.get(action, "IDLE")

    def pedal(self, action: int) -> float | None:
        """The override's acceleration (m/s^2) of a candidate, or None: its meta-action's speed
        controller drives."""
        if action == BRAKE_CANDIDATE:
            return -self.safety_brake
        if action < 0:
            return PEDALS[-2 - action]
        return None

    def targets(self, scene: Scene, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each candidate's target speed (m/s) and target lane offset (lanes, > 0 right)."""
        ego = scene.ego.tolist()
        index = scene.grid_index(ego[2] * math.cos(ego[4]) + ego[3] * math.sin(ego[4]))
        count = scene.speed_grid[2]
        speeds, lanes = [], []
        for action in actions.tolist():
            name = self._name(action)
            target_speed, lane = scene.target_speed, scene.target_lane_offset
            if name == "FASTER":
                target_speed = scene.grid_speed(min(index + 1, count - 1))
            elif name == "SLOWER":
                target_speed = scene.grid_speed(max(index - 1, 0))
            elif name == "LANE_LEFT":
                lane = max(lane - 1, -scene.lanes_left)
            elif name == "LANE_RIGHT":
                lane = min(lane + 1, scene.lanes_right)
            speeds.append(target_speed)
            lanes.append(lane)
        return np.array(speeds, dtype=float), np.array(lanes, dtype=float)

    def rollout(
        self,
        scene: Scene,
        actions: np.ndarray,
        targets: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """``(steps + 1, 4, N)``: the ego's ``s, d, speed, heading`` under each of the N
        candidate actions, at every simulation step of one policy period (step 0: now).

        Plain floats and ``math``: for a handful of candidates and steps this is several times
        faster than numpy; candidates with the same targets share one rollout."""
        target_speed, lane = targets if targets is not None else self.targets(scene, actions)
        steps = max(1, round(scene.policy_dt / scene.sim_dt))
        ego = scene.ego
        start = (
            0.0,
            float(ego[1]),
            float(ego[2] * math.cos(ego[4]) + ego[3] * math.sin(ego[4])),
            float(ego[4]),
        )
        out = np.empty((steps + 1, 4, len(actions)))
        done: dict[tuple[float, float, float | None], np.ndarray] = {}
        pedals = [self.pedal(a) for a in np.asarray(actions).tolist()]
        for i, key in enumerate(
            zip(target_speed.tolist(), (lane * scene.lane_width).tolist(), pedals, strict=True)
        ):
            if key not in done:
                done[key] = self._rollout_one(
                    start, key[0], key[1], steps, scene.sim_dt, 0.5 * float(ego[5]), key[2]
                )
            out[:, :, i] = done[key]
        return out

    def _rollout_one(
        self,
        start: tuple,
        target_speed: float,
        target_d: float,
        steps: int,
        dt: float,
        half: float,
        pedal: float | None = None,
    ) -> np.ndarray:
        """One candidate's ``(steps + 1, 4)`` path (highway-env's MDPVehicle law, Euler steps);
        with a ``pedal`` (m/s^2), the safety controller's override holds that acceleration
        instead of the speed controller (braking to a stop, not into reverse). Either way the
        acceleration is capped at :attr:`acceleration_cap`."""
        law = self._law
        kp_lat, kp_heading, kp_a = law.KP_LATERAL, law.KP_HEADING, law.KP_A
        max_steer, max_speed = law.MAX_STEERING_ANGLE, law.MAX_SPEED
        cap = self.acceleration_cap
        s, d, speed, heading = start
        path = [start]
        for _ in range(steps):
            if d == target_d and heading == 0.0 and speed <= max_speed and pedal is None:
                # centred in the target lane along it: the steering cascade gives zero
                s += speed * dt
                speed += min(kp_a * (target_speed - speed), cap) * dt
                path.append((s, d, speed, heading))
                continue
            steering = steering_command(
                d - target_d, heading, speed, half, kp_lat, kp_heading, max_steer
            )
            accel = kp_a * (target_speed - speed)
            if pedal is not None:  # the override, braking to a stop and not into reverse
                accel = max(pedal, -max(speed, 0.0) / dt) if pedal < 0 else pedal
            accel = min(accel, cap)
            if speed > max_speed:
                accel = min(accel, max_speed - speed)
            beta = math.atan(0.5 * math.tan(steering))
            s += speed * math.cos(heading + beta) * dt
            d += speed * math.sin(heading + beta) * dt
            heading += speed * math.sin(beta) / half * dt
            speed += accel * dt
            path.append((s, d, speed, heading))
        return np.array(path)

    def _rss(self, sim_dt: float) -> tuple:
        """``(ego, ego_as_front, others, kernel parameter vector)`` for this simulation step."""
        if sim_dt not in self._parameters:
            ego, front, others = highway_rss_parameters(sim_dt, self.safety_brake)
            law = self._law
            vector = np.array([
                law.KP_LATERAL, law.KP_HEADING, law.KP_A, law.MAX_STEERING_ANGLE, law.MAX_SPEED,
                ego.response_time, ego.accel_max, ego.max_speed_on_acceleration, ego.brake_min,
                ego.lateral_accel_max, ego.lateral_brake_min, front.brake_max,
                others.response_time, others.accel_max, others.max_speed_on_acceleration,
                others.brake_min, others.brake_max, others.lateral_accel_max,
                others.lateral_brake_min,
                0.5 * (ego.lateral_fluctuation_margin + others.lateral_fluctuation_margin),
                RANGE, CROSSING_HEADING, self.safety_brake, self.acceleration_cap,
                others.brake_min_correct, self.crossing_margin,
            ], dtype=float)  # fmt: skip
            self._parameters[sim_dt] = (ego, front, others, vector)
        return self._parameters[sim_dt]

    def _kinds(self, candidates: np.ndarray) -> np.ndarray:
        """The candidates' :data:`ACTION_KINDS` numbers, as the compiled kernel takes them."""
        key = candidates.tobytes()
        if key not in self._kind_cache:
            kinds = [
                PEDAL_ZERO + self.pedal(a) if self._name(a) == "PEDAL"
                else ACTION_KINDS.get(self._name(a), 0)
                for a in candidates.tolist()
            ]  # fmt: skip
            self._kind_cache[key] = np.array(kinds, float)
        return self._kind_cache[key]

    def _numpy_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 3)``: each candidate's ``rss_ahead``, ``rss_behind`` and ``road`` margins."""
        scene = Scene.from_state(state)
        return self._margins_python(scene, candidates, self.targets(scene, candidates))[:, :3]

    def _margins_python(
        self, scene: Scene, candidates: np.ndarray, targets: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """``(N, 4)``: ``rss_ahead``, ``rss_behind``, ``road`` and ``boxes_ahead`` (m, the least
        distance between the ego's box and those of the vehicles ahead over the period: the
        overlap check of ``rss_ahead`` alone) in numpy: the reference the compiled kernel is
        tested against, and the fallback where it was not built."""
        ego_p, ego_front_p, others_p, _ = self._rss(scene.sim_dt)
        path = self.rollout(scene, candidates, targets)  # (K+1, 4, N)
        ego_len, ego_width = scene.ego[5], scene.ego[6]
        left_edge, right_edge = scene.road_edges
        e_d = path[:, 1]
        road = np.minimum(e_d - left_edge, right_edge - e_d).min(axis=0) - 0.5 * ego_width
        margins = np.full((len(candidates), 4), RANGE)
        margins[:, 2] = np.minimum(road, RANGE)
        others = scene.others
        if len(others) == 0:
            return margins
        t = np.arange(path.shape[0])[:, None] * scene.sim_dt  # (K+1, 1)
        o_s, o_vs = others[:, 0], others[:, 2]
        ahead_now = o_s > 0
        # the others' worst case over the period, (K+1, M): those ahead brake, those behind speed up
        # (oncoming vehicles ahead come on, speeding up; o_speed is then their closing speed)
        b, a = others_p.brake_max, others_p.accel_max
        coming = oncoming(others[:, 4]) & (others[:, 7] < 0.5)  # wrecks come on at no one
        stop = o_vs / b
        braking = o_s + np.where(t < stop, o_vs * t - 0.5 * b * t**2, 0.5 * o_vs * stop)
        braking = np.where(coming, o_s + o_vs * t - 0.5 * a * t**2, braking)
        o_pos = np.where(ahead_now, braking, o_s + o_vs * t + 0.5 * a * t**2)
        slowed = np.where(coming, np.maximum(a * t[-1] - o_vs, 0.0), o_vs - b * t[-1])
        o_speed = np.where(ahead_now, np.maximum(slowed, 0.0), o_vs + a * t[-1])
        o_lat_low, o_lat_high = self._lateral_bounds(scene, targets, t)  # (K+1, N, M)
        # overlap of the boxes at any step, (N, M): > 0 never; each box's spans along and
        # across the lane are taken with its heading (the ego's at every step)
        o_along, o_across = half_extents(others[:, 5], others[:, 6], others[:, 4])
        e_along, e_across = half_extents(ego_len, ego_width, path[:, 3])  # (K+1, N)
        half_len = e_along[:, :, None] + o_along  # (K+1, N, M)
        half_width = e_across[:, :, None] + o_across
        lon_gaps = np.abs(o_pos[:, None, :] - path[:, 0, :, None]) - half_len
        e_lat = e_d[:, :, None]
        lat_gaps = np.maximum(np.maximum(o_lat_low - e_lat, e_lat - o_lat_high), 0.0) - half_width
        overlap = np.maximum(lon_gaps, lat_gaps).min(axis=0)
        # RSS at the end of the period, (N, M)
        e_vs = np.maximum(path[-1, 2] * np.cos(path[-1, 3]), 0.0)[:, None]
        ahead = o_pos[-1] > path[-1, 0][:, None]
        safe_ahead = stated_braking_distance(e_vs, ego_p, ego_p.brake_min) - o_speed**2 / (2 * b)
        safe_behind = stated_braking_distance(o_speed, others_p, others_p.brake_min) - e_vs**2 / (
            2 * ego_front_p.brake_max
        )
        # an oncoming vehicle still ahead: RSS's opposite-direction distance, the ego (in the
        # lane of the other's direction, overtaking) braking at its brake_min, the other, in its
        # correct lane, at brake_min_correct; one behind draws away and needs none
        safe_oncoming = np.where(
            ahead,
            stated_braking_distance(e_vs, ego_p, ego_p.brake_min)
            + stated_braking_distance(o_speed, others_p, others_p.brake_min_correct),
            0.0,
        )
        safe_lon = np.where(ahead, safe_ahead, safe_behind)
        safe_lon = np.where(coming & ahead_now, safe_oncoming, np.where(coming, 0.0, safe_lon))
        lon = lon_gaps[-1] - np.maximum(safe_lon, 0.0)
        lat = self._lateral_margins(scene, path, o_lat_low[-1], o_lat_high[-1])
        pair = np.minimum(np.minimum(situation_margin(lon, lat), overlap), RANGE)
        # constraints by where the vehicles are now: one ahead cannot be passed in its lane
        # without the overlap check seeing it (the RSS formula above is chosen by the end order)
        margins[:, 0] = np.where(ahead_now, pair, RANGE).min(axis=1)
        changing = np.abs(targets[1] * scene.lane_width - scene.ego[1]) > 0.5 * scene.lane_width
        margins[:, 1] = np.where(changing, np.where(ahead_now, RANGE, pair).min(axis=1), RANGE)
        margins[:, 3] = np.minimum(np.where(ahead_now, overlap, RANGE).min(axis=1), RANGE)
        return margins

    def lateral_margins(
        self, scene: Scene, path: np.ndarray, targets: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """``(N, M)``: RSS's lateral situation margin (m, ``>= 0`` laterally safe) between the
        ego at the end of each candidate's ``path`` (:meth:`rollout`, its ``targets``) and each
        other vehicle of the scene, as ``rss_ahead`` and ``rss_behind`` judge it: the lateral
        gap between the boxes at the period's end (the other anywhere its lateral worst case
        takes it, its lateral speed away from the ego uncredited) less RSS's lateral safe
        distance (both respond, after their response times, by braking their lateral speeds)
        and the fluctuation margin; for crossing traffic ``-RANGE`` (in lateral conflict), or
        ``+RANGE`` with ``crossing_by_zones``."""
        t = np.arange(path.shape[0])[-1:, None] * scene.sim_dt  # the period's end, (1, 1)
        low, high = self._lateral_bounds(scene, targets, t)
        return self._lateral_margins(scene, path, low[0], high[0])

    def _lateral_bounds(
        self, scene: Scene, targets: tuple[np.ndarray, np.ndarray], t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(len(t), N, M)`` each: where each other vehicle may be across the lane (m) at the
        times ``t`` (s, ``(len(t), 1)``, the last the period's end) under each candidate."""
        others = scene.others
        o_d, o_vd = others[:, 1], others[:, 3]
        # laterally a vehicle may be anywhere between where it is and where its lateral speed
        # takes it (it may end its lane change at any moment): an interval per step
        moved = o_d + o_vd * t
        shape = (len(t), len(targets[1]), len(others))
        low = np.broadcast_to(np.minimum(o_d, moved)[:, None, :], shape)
        high = np.broadcast_to(np.maximum(o_d, moved)[:, None, :], shape)
        # a lane change by the ego: a vehicle on the far side of the target lane (within 1.5
        # lanes) may move into it in the same step, reaching its centre at the step's end
        target_d = targets[1] * scene.lane_width  # (N,)
        towards = np.sign(target_d - scene.ego[1])
        changing = np.abs(target_d - scene.ego[1]) > 0.5 * scene.lane_width
        beyond = o_d[None, :] - target_d[:, None]  # (N, M)
        far = (
            changing[:, None]
            & (np.sign(beyond) == towards[:, None])
            & (np.abs(beyond) < 1.5 * scene.lane_width)
            & (np.arange(len(others)) >= scene.known_intents)  # known motion: no guessing
        )
        merging = o_d - beyond[None] * (t[:, :, None] / t[-1])  # (len(t), N, M)
        return np.where(far, np.minimum(low, merging), low), np.where(
            far, np.maximum(high, merging), high
        )

    def _lateral_margins(
        self, scene: Scene, path: np.ndarray, low: np.ndarray, high: np.ndarray
    ) -> np.ndarray:
        """``(N, M)``: :meth:`lateral_margins`, the others between ``low`` and ``high`` (m,
        ``(N, M)``) across the lane at the period's end."""
        ego_p, _, others_p, _ = self._rss(scene.sim_dt)
        others = scene.others
        o_across = half_extents(others[:, 5], others[:, 6], others[:, 4])[1]
        e_across = half_extents(scene.ego[5], scene.ego[6], path[-1, 3])[1][:, None]  # (N, 1)
        e_d = path[-1, 1][:, None]
        gap = np.maximum(np.maximum(low - e_d, e_d - high), 0.0) - (e_across + o_across)
        e_vd = (path[-1, 2] * np.sin(path[-1, 3]))[:, None]
        other_left = 0.5 * (low + high) < e_d  # (N, M)
        mu = 0.5 * (ego_p.lateral_fluctuation_margin + others_p.lateral_fluctuation_margin)
        # the other is placed at the near end of its interval, which may be where it is now
        # (its lane change ended at once): there its lateral speed may be 0, so a speed away
        # from the ego earns no credit (the reach grows with the speed towards the ego)
        o_vd = others[:, 3]
        lat_safe = np.where(
            other_left,
            lateral_reach(np.maximum(o_vd, 0.0), others_p, +1.0) - lateral_reach(e_vd, ego_p, -1.0),
            lateral_reach(e_vd, ego_p, +1.0) - lateral_reach(np.minimum(o_vd, 0.0), others_p, -1.0),
        )
        lat = gap - np.maximum(lat_safe + mu, 0.0)
        # crossing traffic (intersections, roundabouts): a lateral conflict is assumed, as
        # ad-rss-lib does, so only the longitudinal distance can make the pair safe; oncoming
        # traffic (within the crossing angle of the opposite heading) keeps its lane's margin;
        # with crossing_by_zones both are the conflict zones' to judge
        heading = others[:, 4]
        traffic = others[:, 7] < 0.5  # a wreck is an obstacle wherever it points, not traffic
        by_zones = crossing(heading) | (oncoming(heading) & (self.crossing_margin > 0))
        return np.where(by_zones & traffic, self.crossing_margin, lat)
