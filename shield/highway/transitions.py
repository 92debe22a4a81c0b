"""One highway-env step as a transition record: SBF-DRL's 25-number state before and after, the
true scenes, the meta-action, and the labels (the collision, the RSS situation).

The state (:func:`sbf_state`) is read from the true scene (:mod:`~shield.highway.scene_reader`),
not from the normalised observation: five rows of ``presence, x, y, vx, vy``, flattened row by
row. Row 0 is the ego, ``(1, 0, 0, vx, vy)`` with its own velocity; rows 1 to 4 are the four
other vehicles nearest to it (centre to centre, nearest first, among those within
:data:`~controllers.highway.scene.RANGE` m along the road), with ``x, y, vx, vy`` **relative to
the ego** (the other's minus the ego's), as highway-env's Kinematics observation has them with
``absolute=False``; rows of absent vehicles are all zeros (presence 0). Units m and m/s; frame:
the ego's current lane, as in :mod:`controllers.highway.scene` (``x`` along the lane, > 0
ahead; ``y`` across it, **> 0 to the right**, towards higher lane ids, highway-env's own
convention; velocities likewise). Each state is in the frame of the ego's lane at its own time,
so after a lane change ``next_state`` is in the new lane's frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.highway.scene import Scene

from .situation import rss_danger

STATE_VEHICLES = 5  # the ego and its four nearest neighbours
STATE_FEATURES = ("presence", "x", "y", "vx", "vy")
STATE_SIZE = STATE_VEHICLES * len(STATE_FEATURES)


def sbf_state(scene: Scene) -> np.ndarray:
    """The ``(25,)`` state of ``scene`` (layout, units and signs: the module docstring); ties in
    distance keep the scene's order."""
    return sbf_states(scene.ego[None, :4], scene.others[:, :4])[0]


def sbf_states(egos: np.ndarray, others: np.ndarray) -> np.ndarray:
    """``(N, 25)``: the states of ``N`` egos among the same other vehicles, each ego's
    ``s, d, v_s, v_d`` a row of ``egos`` ``(N, 4)``, the others' a row of ``others`` ``(M, 4)``
    (lane coordinates, m and m/s): per ego the four others nearest to it, relative to it, as in
    :func:`sbf_state` (ties in distance keep the others' order)."""
    egos = np.asarray(egos, dtype=float).reshape(-1, 4)
    rows = np.zeros((len(egos), STATE_VEHICLES, len(STATE_FEATURES)))
    rows[:, 0, 0] = 1.0
    rows[:, 0, 3:] = egos[:, 2:]
    relative = np.asarray(others, dtype=float).reshape(1, -1, 4) - egos[:, None]  # (N, M, 4)
    distance = np.hypot(relative[:, :, 0], relative[:, :, 1])
    nearest = np.argsort(distance, axis=1, kind="stable")[:, : STATE_VEHICLES - 1]
    count = nearest.shape[1]
    rows[:, 1 : 1 + count, 0] = 1.0
    rows[:, 1 : 1 + count, 1:] = np.take_along_axis(relative, nearest[:, :, None], axis=1)
    return rows.reshape(len(egos), -1)


def transition_record(
    scene: np.ndarray,
    action: int,
    next_scene: np.ndarray,
    *,
    reward: float,
    terminated: bool,
    truncated: bool,
    info: Mapping[str, Any],
    safety_brake: float,
) -> dict[str, Any]:
    """The record of one step from the flat scenes before (``scene``) and after it
    (``next_scene``, :func:`~shield.highway.scene_reader.read_scene`), the meta-action index
    taken, and what ``env.step`` returned.

    Keys: ``state``, ``next_state`` (:func:`sbf_state`), ``scene``, ``next_scene`` (the flat
    scenes as given), ``action``, ``reward``, ``terminated``, ``truncated``, ``collision``
    (``info["crashed"]``: the ego crashed during the step), ``rss_dangerous`` and
    ``rss_margin`` (m, > 0 safe: :func:`~shield.highway.situation.rss_danger` of the scene
    *before* the step, with the safety controller braking at ``safety_brake`` m/s^2)."""
    before = Scene.from_state(scene)
    is_dangerous, margin = rss_danger(before, safety_brake)
    return {
        "state": sbf_state(before),
        "next_state": sbf_state(Scene.from_state(next_scene)),
        "scene": np.asarray(scene, dtype=float),
        "next_scene": np.asarray(next_scene, dtype=float),
        "action": int(action),
        "reward": float(reward),
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "collision": bool(info["crashed"]),
        "rss_dangerous": is_dangerous,
        "rss_margin": margin,
    }
