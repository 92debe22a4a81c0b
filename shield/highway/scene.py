"""The highway adapter: the true traffic scene from ``env.unwrapped``, as one flat array.

The observation hides vehicles behind the ego and saturates at long range, so the scene is read
from the simulator itself. Coordinates are those of the ego's current lane: ``s`` along it (m,
forwards), ``d`` across it (m, **> 0 to the right**, towards higher lane ids, the side the
ego's ``LANE_RIGHT`` moves to), the ego's centre at ``s = 0``. Headings are relative to the lane,
in ``[-pi, pi)``.

Layout (:class:`Scene` reads it back): a header of :data:`HEADER` values, then one row of
:data:`ROW` values for the ego and one per other vehicle within :data:`RANGE` m:

    header: sim_dt, policy_dt, lane_width, lanes_left, lanes_right, target_speed,
            target_lane_offset, speed_grid_low, speed_grid_high, speed_grid_count,
            known_intents
    row:    s, d, v_s, v_d, heading, length, width, crashed

``lanes_left``/``lanes_right`` count the lanes beside the ego's on its road; the speed grid is
the ego's DiscreteMetaAction target speeds (uniform, as highway-env assumes).
``known_intents`` counts the first other rows whose motion over the step is known, not guessed
(other AVs already decided this step, :mod:`shield.highway.multi_agent`): 0 when read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

HEADER = 11
ROW = 8
RANGE = 200.0  # m, longitudinal reach of the scene


@dataclass(frozen=True)
class Scene:
    """A decoded scene (see the module docstring); arrays are views of the flat state."""

    sim_dt: float
    policy_dt: float
    lane_width: float
    lanes_left: int
    lanes_right: int
    target_speed: float
    target_lane_offset: int
    speed_grid: tuple[float, float, int]
    known_intents: int
    ego: np.ndarray
    others: np.ndarray

    @classmethod
    def from_state(cls, state: np.ndarray) -> Scene:
        """Decode a flat scene; ``ValueError`` when its length does not fit the layout or it
        holds NaN or inf."""
        state = np.asarray(state, dtype=float)
        if state.size < HEADER + ROW or (state.size - HEADER) % ROW:
            raise ValueError(
                f"a highway scene has {HEADER} + {ROW} * (1 + N) values, got {state.size}"
            )
        if not np.isfinite(state).all():
            raise ValueError("the highway scene holds NaN or inf")
        h = state[:HEADER].tolist()
        rows = state[HEADER:].reshape(-1, ROW)
        return cls(
            h[0], h[1], h[2], int(h[3]), int(h[4]), h[5], round(h[6]), (h[7], h[8], round(h[9])),
            round(h[10]), rows[0], rows[1:],
        )  # fmt: skip

    def grid_speed(self, index: int) -> float:
        """Target speed number ``index`` of the ego's uniform speed grid (m/s)."""
        low, high, count = self.speed_grid
        return low if count <= 1 else low + (high - low) * index / (count - 1)

    def grid_index(self, speed: float) -> int:
        """highway-env's ``speed_to_index``: the nearest grid speed's index (ties to even)."""
        low, high, count = self.speed_grid
        if count <= 1 or high == low:
            return 0
        return int(min(max(round((speed - low) / (high - low) * (count - 1)), 0), count - 1))

    @property
    def road_edges(self) -> tuple[float, float]:
        """``(left, right)``: the road's edges in ``d`` (m)."""
        half = 0.5 * self.lane_width
        return -(
            self.lanes_left * self.lane_width + half
        ), self.lanes_right * self.lane_width + half


def half_extents(length: np.ndarray, width: np.ndarray, heading: np.ndarray) -> tuple:
    """``(along, across)``: half the span (m) of boxes of ``length`` x ``width`` turned by
    ``heading`` (rad) off the lane, along and across it."""
    cos, sin = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    return 0.5 * (length * cos + width * sin), 0.5 * (width * cos + length * sin)


def _vehicle_row(lane: Any, vehicle: Any, ego_s: float) -> list[float]:
    s, d = lane.local_coordinates(vehicle.position)
    heading = float((vehicle.heading - lane.heading_at(s) + np.pi) % (2 * np.pi) - np.pi)
    speed = float(vehicle.speed)
    return [
        float(s) - ego_s, float(d), speed * np.cos(heading), speed * np.sin(heading), heading,
        float(vehicle.LENGTH), float(vehicle.WIDTH), float(vehicle.crashed),
    ]  # fmt: skip


def read_scene(env: gym.Env, vehicle: Any = None, first: Sequence[Any] = ()) -> np.ndarray:
    """The flat scene around ``vehicle`` (default: the env's first controlled vehicle).

    The vehicles in ``first`` (other than ``vehicle``) take the rows right after the ego's, in
    their order, whatever their distance; the rest follow within :data:`RANGE`."""
    base = env.unwrapped
    ego = vehicle if vehicle is not None else base.vehicle
    road = base.road
    lane = road.network.get_lane(ego.lane_index)
    ego_s = float(lane.local_coordinates(ego.position)[0])
    side = road.network.all_side_lanes(ego.lane_index)
    lane_id = int(ego.lane_index[2])
    target = getattr(ego, "target_lane_index", ego.lane_index)
    same_road = target[:2] == ego.lane_index[:2]
    grid = np.asarray(getattr(ego, "target_speeds", [ego.speed]), dtype=float)
    config = base.config
    header = [
        1.0 / config["simulation_frequency"],
        1.0 / config["policy_frequency"],
        float(lane.width_at(ego_s)),
        lane_id,
        len(side) - 1 - lane_id,
        float(getattr(ego, "target_speed", ego.speed)),
        (int(target[2]) - lane_id) if same_road else 0,
        float(grid[0]),
        float(grid[-1]),
        len(grid),
        0,
    ]
    rows = [_vehicle_row(lane, ego, ego_s)]
    placed = [v for v in first if v is not ego]
    rows.extend(_vehicle_row(lane, v, ego_s) for v in placed)
    for other in road.vehicles:
        if other is ego or any(other is v for v in placed):
            continue
        row = _vehicle_row(lane, other, ego_s)
        if abs(row[0]) <= RANGE:
            rows.append(row)
    return np.array(header + [value for row in rows for value in row], dtype=float)


class HighwayAdapter:
    """The state adapter for highway-env: the scene of the first controlled vehicle.

    With a safety ``controller`` that has ``acceleration(state)`` (see
    :mod:`controllers.highway`), :meth:`before_step` commands that acceleration to the ego's
    actuators on the steps where the safety controller drives
    (:func:`~shield.highway.actuator.command_acceleration`), and releases them otherwise.
    """

    def __init__(self, controller: Any = None) -> None:
        self.controller = controller
        self._state: np.ndarray | None = None
        self._before: dict[int, np.ndarray] | None = None

    def state(self, env: gym.Env, observation: Any, info: Any) -> np.ndarray:
        """The flat scene (see the module docstring)."""
        from .outcomes import positions

        self._state = self._read(env)
        self._before = positions(env)
        return self._state

    def _read(self, env: gym.Env) -> np.ndarray:
        """The state this adapter gives: the first controlled vehicle's scene."""
        return read_scene(env)

    def record(self, env: gym.Env, info: Any) -> dict[str, Any]:
        """Per-step values for the report: lane, time to collision, collision fault (judged by
        the motion since the scene was last read, the step's start)."""
        from .outcomes import step_record

        return step_record(env, bool(info.get("crashed", False)), self._before)

    def before_step(self, env: gym.Env, decision: Any) -> None:
        """Hand the pedal to the safety controller when it drives this step, else release."""
        from .actuator import command_acceleration

        base = env.unwrapped
        sim_dt = 1.0 / base.config["simulation_frequency"]
        commanded = None
        if self.controller is not None and decision.mode.value == "SC" and self._state is not None:
            commanded = self.controller.acceleration(self._state)
        command_acceleration(base.vehicle, commanded, sim_dt)
