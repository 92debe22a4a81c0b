"""The highway's safety state: the ego and its neighbours in lane coordinates, as one flat array.

The highway adapter reads it from the simulator itself (:mod:`shield.highway.scene_reader`),
since the observation hides vehicles behind the ego and saturates at long range. Coordinates are
those of the ego's current lane: ``s`` along it (m, forwards), ``d`` across it (m, **> 0 to the
right**, towards higher lane ids, the side the ego's ``LANE_RIGHT`` moves to), the ego's centre
at ``s = 0``. Headings are relative to the lane, in ``[-pi, pi)``.

Layout (:class:`Scene` reads it back): a header of :data:`HEADER` values, then one row of
:data:`ROW` values for the ego and one per other vehicle within :data:`RANGE` m:

    header: sim_dt, policy_dt, lane_width, lanes_left, lanes_right, target_speed,
            target_lane_offset, speed_grid_low, speed_grid_high, speed_grid_count,
            known_intents
    row:    s, d, v_s, v_d, heading, length, width, crashed

``lanes_left``/``lanes_right`` count the lanes beside the ego's on its road, on a side only up to
its current target lane where highway-env would refuse a lane change there (the lane it would
target not reachable yet: :func:`shield.highway.scene_reader.read_scene`); the speed grid is
the ego's DiscreteMetaAction target speeds (uniform, as highway-env assumes).
``known_intents`` counts the first other rows whose motion over the step is known, not guessed
(other AVs already decided this step, :mod:`shield.highway.multi_agent`): 0 when read.
"""

from __future__ import annotations

from dataclasses import dataclass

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
