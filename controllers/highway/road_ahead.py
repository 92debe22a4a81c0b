"""The road ahead of the ego: its lane's curvature along its route and its cruise speed.

On a curved road (racetrack-v0, any road built of highway-env's ``CircularLane`` or
``SineLane``) the lane coordinates of :mod:`controllers.highway.scene` are the ego's route's
curvilinear ones: ``s`` the arc length along the ego's lane (m, forwards), ``d`` the offset across
it (m, > 0 to the right), headings relative to the lane's. What a straight-road rollout misses is
how the lane turns under the ego, its **curvature** ``kappa = d(lane heading)/ds`` (1/m, **> 0
when the lane turns towards +d**, the right; a centre of curvature at ``d = 1/kappa``). In these
coordinates highway-env's kinematic bicycle (slip angle ``beta``, relative heading ``psi``) moves
as::

    ds/dt   = v cos(psi + beta) / (1 - kappa d)
    dd/dt   = v sin(psi + beta)
    dpsi/dt = v sin(beta) / (L / 2) - kappa ds/dt

The road state is the scene followed by this profile, in the one-vehicle joint layout of the
highway presets: ``[1, len(scene), scene..., cruise, step, K, kappa_0, ..., kappa_{K-1},
crack_low_0, crack_high_0, ...]``, where ``kappa_k`` is the curvature ``k * step`` m ahead of the
ego along its route, ``cruise`` is the speed (m/s) the shield's cruise control holds where the
policy has no pedal (steering-only ContinuousAction), and the **cracks** are the bands of ``d``
(m) where highway-env counts a vehicle whose centre is there as off the road although it is
between two lanes of the ego's road: where neither lane covers it (racetrack-v0's lanes are 5 m
wide but up to 5.09 m apart), or where segments meet and highway-env's closest lane is one that
does not hold it. A plain scene reads as a straight road with no cruise speed and no cracks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .scene import HEADER, ROW


@dataclass(frozen=True)
class RoadAhead:
    """The curvature profile ahead of the ego, its cruise speed and the cracks across the
    road (module docstring).

    Attributes:
        cruise: m/s, the speed the shield's cruise control holds (0: none given).
        step: m, the spacing of the curvature samples.
        curvature: 1/m, ``(K,)`` samples from the ego's position forwards (> 0: turning right).
        cracks: m, ``(C, 2)``: the ``(low, high)`` bands of ``d`` off every lane.
    """

    cruise: float
    step: float
    curvature: np.ndarray
    cracks: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def at(self, distance: np.ndarray | float) -> np.ndarray:
        """The curvature (1/m) ``distance`` m ahead along the route, held beyond the last
        sample and before the first."""
        if not len(self.curvature):
            return np.zeros_like(np.asarray(distance, dtype=float))
        grid = np.arange(len(self.curvature)) * self.step
        return np.interp(distance, grid, self.curvature)


STRAIGHT = RoadAhead(0.0, 1.0, np.zeros(0))
"""A straight road with no cruise speed: what a plain scene reads as."""


def road_state(scene: np.ndarray, road: RoadAhead) -> np.ndarray:
    """The road state of ``scene`` (module docstring)."""
    curvature = np.asarray(road.curvature, dtype=float).reshape(-1)
    tail = [road.cruise, road.step, len(curvature), *curvature]
    cracks = np.asarray(road.cracks, dtype=float).reshape(-1)
    return np.concatenate([[1.0, float(len(scene))], scene, tail, cracks])


def split_road(state: np.ndarray) -> tuple[np.ndarray, RoadAhead]:
    """``(scene, road ahead)`` of a road state, or of a plain scene (a straight road).

    A plain scene never reads as a road state: its second value is the policy period (s, at most
    a few seconds), never a scene's length. ``ValueError`` on a road state whose lengths do not
    fit."""
    state = np.asarray(state, dtype=float)
    if state.size < 2 or state[0] != 1.0 or state[1] < HEADER + ROW:
        return state, STRAIGHT
    length = int(state[1])
    if length != state[1] or (length - HEADER) % ROW or state.size < 5 + length:
        raise ValueError(
            f"a road state is [1, L, scene (L values), cruise, step, K, curvature (K values), "
            f"cracks (pairs)]; got {state.size} values with L = {state[1]}"
        )
    scene, tail = state[2 : 2 + length], state[2 + length :]
    count = int(tail[2]) if np.isfinite(tail[2]) else -1
    if not (
        np.isfinite(tail).all() and tail[1] > 0 and count == tail[2] and 0 <= count <= tail.size - 3
    ):
        raise ValueError(
            "the road state's cruise speed, step, count and curvature must be finite, with "
            "step > 0 and a whole count"
        )
    cracks = tail[3 + count :]
    if cracks.size % 2:
        raise ValueError("the road state's cracks are (low, high) pairs")
    return scene, RoadAhead(
        float(tail[0]), float(tail[1]), tail[3 : 3 + count], cracks.reshape(-1, 2)
    )
