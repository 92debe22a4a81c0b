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
    ego, others = scene.ego, scene.others
    rows = np.zeros((STATE_VEHICLES, len(STATE_FEATURES)))
    rows[0] = (1.0, 0.0, 0.0, ego[2], ego[3])
    relative = others[:, :4] - ego[:4]  # s, d, v_s, v_d
    distance = np.hypot(relative[:, 0], relative[:, 1])
    nearest = np.argsort(distance, kind="stable")[: STATE_VEHICLES - 1]
    rows[1 : 1 + len(nearest), 0] = 1.0
    rows[1 : 1 + len(nearest), 1:] = relative[nearest]
    return rows.reshape(-1)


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
