"""A nonlinear MPC safety controller for highway-env's ContinuousAction (casadi + IPOPT).

Over ``periods`` policy periods (the action is held for each, as the env holds it), the ego's
kinematic bicycle is integrated with highway-env's own Euler steps, in the lane's curvilinear
coordinates where the state is a road state (:mod:`~controllers.highway.road_ahead`: the
curvature taken at the ego's progress at its current speed). The controller brings the
ego back to its lane's centre, parallel to it, at a speed no higher than the leader's, subject
to: the acceleration and steering ranges; no reversing; at every step, the ego's box inside its
lane (it changes no lanes) and clear of the vehicles beside it, and behind every vehicle ahead
in lateral conflict braking at its worst (``others_brake``); at the horizon, a gap still larger
than the ego's braking distance at ``deceleration`` beyond the leader's (the RSS distance with
the ego responding at once); the heading within 0.1 rad of the lane's from the first period's
end on. The safety constraints are soft, at a high price, so that from a state where they
cannot all hold the controller still does the least unsafe thing; ``last_status`` then says by
how much they fall short. Only the first period's action is applied; the next call solves
again, warm-started.

When IPOPT does not converge, ``fallback`` acts (a
:class:`~controllers.highway.rule_based.LaneKeepingBrake` by default) and ``last_status`` says why.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import half_extents, in_lateral_conflict, worst_case_ahead
from .road_ahead import split_road
from .rule_based import LaneKeepingBrake
from .scene import Scene

FREE_ROAD = 1e3  # m ahead: no leader
SLACK_TOLERANCE = 1e-4  # m (rad for the heading): below this the constraints count as held
MAX_HEADING = 0.1  # rad off the lane from the first period's end: no swerving (which would
# also shed forward progress by zig-zagging, a cheat the optimiser finds when it must brake)


class HighwayNMPC:
    """The NMPC safety controller (see the module docstring).

    Args:
        acceleration_range, steering_range: the env's maps of ``[-1, 1]`` (m/s^2, rad).
        deceleration: m/s^2, the braking the terminal distance assumes (positive).
        periods: the horizon in policy periods.
        others_brake: m/s^2, the worst-case braking of vehicles ahead.
        fallback: ``state -> action`` when the solver fails.
    """

    def __init__(
        self,
        acceleration_range: tuple[float, float] = (-5.0, 5.0),
        steering_range: tuple[float, float] = (-math.pi / 4, math.pi / 4),
        deceleration: float = 5.0,
        periods: int = 3,
        others_brake: float = 6.0,
        fallback=None,
    ) -> None:
        if periods < 1:
            raise ValueError(f"periods must be >= 1, got {periods}")
        if not (deceleration > 0 and others_brake > 0):
            raise ValueError("deceleration and others_brake must be positive (m/s^2)")
        self.acceleration_range = tuple(float(v) for v in acceleration_range)
        self.steering_range = tuple(float(v) for v in steering_range)
        self.deceleration, self.others_brake = float(deceleration), float(others_brake)
        self.periods = int(periods)
        self.fallback = fallback or LaneKeepingBrake(
            self.acceleration_range, self.steering_range, min(deceleration, -acceleration_range[0])
        )
        self.last_status = ""
        self._problems: dict[tuple, tuple] = {}
        self._warm: np.ndarray | None = None

    def _problem(self, steps: int, dt: float, length: float, width: float) -> tuple:
        """The parametrised optimisation problem for this discretisation and ego size."""
        key = (steps, dt, length, width)
        if key in self._problems:
            return self._problems[key]
        import casadi as ca

        H, N = self.periods, self.periods * steps
        (a_low, a_high), (s_low, s_high) = self.acceleration_range, self.steering_range
        opti = ca.Opti()
        U = opti.variable(2, H)
        X = opti.variable(4, N + 1)  # s, d, heading, speed
        x0 = opti.parameter(4)
        kappa = opti.parameter(N)  # the lane's curvature under the ego per step (1/m)
        limit = opti.parameter(N + 1)  # the largest ego s per step (behind the leader)
        lead_end = opti.parameter()  # the leader's speed at the horizon
        edges = opti.parameter(2, N + 1)  # the free corridor per step: left, right (d, m)
        v_ref = opti.parameter()
        opti.subject_to(X[:, 0] == x0)
        cost = 0
        for k in range(N):
            u = U[:, k // steps]
            accel = a_low + (u[0] + 1) * (a_high - a_low) / 2
            steer = s_low + (u[1] + 1) * (s_high - s_low) / 2
            beta = ca.atan(0.5 * ca.tan(steer))
            s, d, psi, v = X[0, k], X[1, k], X[2, k], X[3, k]
            progress = v * ca.cos(psi + beta) / ca.fmax(1 - kappa[k] * d, 0.1) * dt
            opti.subject_to(X[:, k + 1] == ca.vertcat(
                s + progress,
                d + v * ca.sin(psi + beta) * dt,
                psi + v * ca.sin(beta) / (length / 2) * dt - kappa[k] * progress,
                v + accel * dt,
            ))  # fmt: skip
            cost += X[1, k + 1] ** 2 + 20 * X[2, k + 1] ** 2 + 0.05 * (X[3, k + 1] - v_ref) ** 2
        # the safety constraints are soft (slacks at a high price), so that from a state where
        # they cannot all hold the controller still does the least unsafe thing
        slack = opti.variable(5, N + 1)
        extent = width / 2 + length / 2 * ca.sqrt(X[2, :] ** 2 + 1e-6)  # >= the box's half span
        opti.subject_to(X[3, :] >= 0)
        opti.subject_to(X[1, :] - extent + slack[0, :] >= edges[0, :])
        opti.subject_to(X[1, :] + extent - slack[1, :] <= edges[1, :])
        opti.subject_to(X[2, steps:] - slack[4, steps:] <= MAX_HEADING)
        opti.subject_to(X[2, steps:] + slack[4, steps:] >= -MAX_HEADING)
        opti.subject_to(X[0, :] - slack[2, :] <= limit.T)
        brake_end = X[3, N] ** 2 / (2 * self.deceleration)
        opti.subject_to(
            X[0, N] + brake_end - slack[3, N] <= limit[N] + lead_end**2 / (2 * self.others_brake)
        )
        opti.subject_to(opti.bounded(-1, U, 1))
        opti.subject_to(ca.vec(slack) >= 0)
        cost += 0.5 * ca.sumsqr(U[1, :]) + 0.05 * ca.sumsqr(U[0, :]) + 1e4 * ca.sum1(ca.vec(slack))
        opti.minimize(cost)
        opti.solver(
            "ipopt",
            {"print_time": False, "error_on_fail": False},
            {"print_level": 0, "sb": "yes", "max_iter": 100, "tol": 1e-6},
        )
        problem = (opti, U, X, x0, kappa, limit, lead_end, edges, v_ref, slack)
        self._problems[key] = problem
        return problem

    def _corridor(self, scene: Scene, times: np.ndarray, speed: float) -> np.ndarray:
        """``(2, N+1)``: per step, the lateral interval (m) the ego's box must keep to: its own
        lane (the safety controller changes no lanes: the RSS proper response brakes in lane),
        narrowed by the vehicles beside the ego then (boxes within 2 m longitudinally at
        constant speeds, spans taken with their headings), with the RSS fluctuation margin of
        0.1 m."""
        left, right = scene.road_edges
        half_lane = 0.5 * scene.lane_width
        corridor = np.array([np.full(len(times), max(left, -half_lane)),
                             np.full(len(times), min(right, half_lane))])  # fmt: skip
        others, ego = scene.others, scene.ego
        if not len(others):
            return corridor
        along, across = half_extents(others[:, 5], others[:, 6], others[:, 4])
        ego_along = half_extents(ego[5], ego[6], ego[4])[0]
        for o, o_along, o_across in zip(others, along.tolist(), across.tolist(), strict=True):
            gap = o[0] + (o[2] - speed) * times
            near = np.abs(gap) < o_along + ego_along + 2.0
            lateral = o[1] + o[3] * times
            if o[1] < ego[1]:
                corridor[0] = np.where(near, np.maximum(corridor[0], lateral + o_across + 0.1),
                                       corridor[0])  # fmt: skip
            else:
                corridor[1] = np.where(near, np.minimum(corridor[1], lateral - o_across - 0.1),
                                       corridor[1])  # fmt: skip
        return corridor

    def reset(self) -> None:
        """Forget the warm start (a new episode)."""
        self._warm = None

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The normalised action ``(u_a, u_s)`` of the first period; the fallback's if the
        solver fails."""
        scene_state, road = split_road(state)
        scene = Scene.from_state(scene_state)
        steps = max(1, round(scene.policy_dt / scene.sim_dt))
        dt = scene.sim_dt
        ego = scene.ego
        opti, U, X, x0, kappa, limit, lead_end, edges, v_ref, slack = self._problem(
            steps, dt, float(ego[5]), float(ego[6])
        )
        N = self.periods * steps
        speed = float(np.hypot(ego[2], ego[3]))
        times = np.arange(N + 1) * dt
        others = scene.others
        bound, leader_speed = np.full(N + 1, FREE_ROAD), speed
        if len(others):
            ahead = (others[:, 0] > 0) & in_lateral_conflict(scene, N * dt, 0.1)
            if ahead.any():
                chosen = others[ahead]
                positions, speeds = worst_case_ahead(
                    chosen[:, 0], np.maximum(chosen[:, 2], 0.0), self.others_brake, times
                )
                behind = positions - 0.5 * (chosen[:, 5] + ego[5])  # (N+1, M)
                j = int(np.argmin(behind[-1]))
                bound, leader_speed = behind.min(axis=1), float(speeds[-1, j])
        opti.set_value(x0, [0.0, float(ego[1]), float(ego[4]), speed])
        opti.set_value(kappa, road.at(speed * times[:-1]))
        opti.set_value(limit, bound)
        opti.set_value(lead_end, leader_speed)
        opti.set_value(edges, self._corridor(scene, times, speed))
        opti.set_value(v_ref, min(speed, leader_speed))
        opti.set_initial(U, self._warm if self._warm is not None else np.zeros((2, self.periods)))
        opti.set_initial(X, np.vstack([speed * times, np.full(N + 1, ego[1]),
                                       np.zeros(N + 1), np.full(N + 1, speed)]))  # fmt: skip
        try:
            solution = opti.solve()
            success = bool(opti.stats().get("success", False))
        except RuntimeError as exc:  # casadi raises on evaluation errors
            self.last_status, success = f"solver error: {exc}", False
        if not success:
            self.last_status = self.last_status or str(opti.stats().get("return_status"))
            self._warm = None
            return np.asarray(self.fallback(state), dtype=float)
        excess = float(np.max(solution.value(slack)))
        self.last_status = (
            "solved" if excess <= SLACK_TOLERANCE
            else f"solved, the safety constraints short by up to {excess:.3g}"
        )  # fmt: skip
        controls = np.asarray(solution.value(U), dtype=float).reshape(2, self.periods)
        self._warm = np.hstack([controls[:, 1:], controls[:, -1:]])
        return np.clip(controls[:, 0], -1.0, 1.0)
