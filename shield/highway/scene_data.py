"""The labelled sets the scene barrier is learned and validated on, from transitions files
(:mod:`~shield.highway.dataset`): safe states, collision states and shield-allowed transitions,
all SBF-DRL 25-number states (:func:`~shield.highway.transitions.sbf_state`).

- ``safe``: the states before a step whose RSS situation margin is at least
  :data:`SAFE_MARGIN` (1 m: not RSS-dangerous, so the RSS proper response, the safety
  controller's braking, keeps them collision-free under RSS's assumptions, with a metre to
  spare) and from which the step did not crash. The spare metre separates them from the
  collision states, as a barrier's initial set lies inside its safe set: without it, RSS calls a
  vehicle 0.3 m beside the ego safe, and ``B`` would have to fall from ``epsilon`` to
  ``-epsilon`` within half a metre;
- ``unsafe``: collision states, by geometry: a present vehicle's box overlaps the ego's
  (:func:`is_overlap`). They are the overlap states of :func:`overlap_states` (a safe state with
  a vehicle moved onto the ego's box) and the recorded states after a crash that overlap.
  highway-env flags a crash when the boxes *will* meet within the simulation step (it moves
  them by their velocities before the test), so most recorded post-crash states show no overlap
  (1 of 39 in the default training data): those are left out, since vehicles beside or behind
  the ego at that distance are everyday safe states;
- ``before``/``after``: the transitions whose meta-action the RSS monitor allows in the scene
  before the step (every margin ``>= 0``), the states before and after; ``replays`` says how to
  rebuild each in the simulator (:mod:`~shield.highway.scene_replay`), for the adversarial
  search of the decrease condition.

``safe_scenes`` keeps the flat scenes of the safe states, for the adversarial search of
:mod:`~shield.highway.scene_validation` (it perturbs scenes and relabels them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from controllers.highway.scene import HEADER, RANGE, ROW, Scene

from .dataset import scene_of
from .monitor import HighwayRSSMonitor
from .scene_barrier import OVERLAP
from .scene_replay import Replay, replays_of
from .situation import rss_danger
from .transitions import STATE_FEATURES, STATE_SIZE, STATE_VEHICLES, sbf_state

_INSIDE = 0.9  # overlap states lie within 90 % of the overlap box (clearly colliding)
SAFE_MARGIN = 1.0  # m, the least RSS situation margin of a safe state
EDGE_DRAWS = 8  # contracted copies drawn per edge state kept (edge_states)
SCENE_STEP = np.array([1.0, 0.3, 0.5, 0.1])  # m, m, m/s, m/s: s, d, v_s, v_d of the others


@dataclass(frozen=True)
class SceneSets:
    """The labelled states (module docstring); every state array is ``(n, 25)``; ``replays`` is
    empty or one per transition (``before``; None for one found by a search)."""

    safe: np.ndarray
    unsafe: np.ndarray
    before: np.ndarray
    after: np.ndarray
    safe_scenes: tuple[np.ndarray, ...]
    replays: tuple[Replay | None, ...] = ()

    def counts(self) -> dict[str, int]:
        """How many states each set holds (``transitions`` for before/after)."""
        return {"safe": len(self.safe), "unsafe": len(self.unsafe), "transitions": len(self.before)}


def overlap_states(states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One collision state per state of ``states`` ``(n, 25)``: the nearest vehicle (row 1)
    moved onto the ego, its centre uniform within 90 % of the two boxes' overlap
    (``|x| < 4.5``, ``|y| < 1.8`` m), its relative velocity kept (uniform in ``[-10, 10]`` m/s
    along the lane where there was no vehicle). The other rows stay as they were, so that the
    overlap is all that tells the collision states from the safe ones."""
    rows = np.array(states, dtype=float).reshape(-1, STATE_VEHICLES, len(STATE_FEATURES))
    placed = rows[:, 1].copy()
    count = len(rows)
    absent = placed[:, 0] < 0.5
    placed[absent, 3] = rng.uniform(-10.0, 10.0, size=int(absent.sum()))
    placed[absent, 4] = 0.0
    placed[:, 0] = 1.0
    placed[:, 1] = rng.uniform(-1.0, 1.0, count) * _INSIDE * OVERLAP[0]
    placed[:, 2] = rng.uniform(-1.0, 1.0, count) * _INSIDE * OVERLAP[1]
    rows[:, 1] = placed
    return rows.reshape(-1, STATE_SIZE)


def is_overlap(states: np.ndarray) -> np.ndarray:
    """``(n,)``: whether some present vehicle's centre lies within the overlap box of the ego's
    (``|x| < 5``, ``|y| < 2`` m relative: the boxes intersect, both along the lane)."""
    rows = np.asarray(states, dtype=float).reshape(-1, STATE_VEHICLES, len(STATE_FEATURES))[:, 1:]
    inside = (np.abs(rows[:, :, 1]) < OVERLAP[0]) & (np.abs(rows[:, :, 2]) < OVERLAP[1])
    return (inside & (rows[:, :, 0] > 0.5)).any(axis=1)


def perturbed_scenes(
    scene: np.ndarray, rng: np.random.Generator, count: int, scale: float = 1.0
) -> np.ndarray:
    """``(count, W)``: copies of the flat ``scene`` with the others' ``s, d, v_s, v_d`` moved by
    normal steps of ``scale`` times :data:`SCENE_STEP` (``s`` kept within ``RANGE``, ``v_s`` in
    [0, 40] m/s) and the ego's ``v_s`` by ``scale`` times 0.5 m/s (in [0, 40])."""
    proposals = np.repeat(np.asarray(scene, dtype=float)[None], count, axis=0)
    others = proposals[:, HEADER + ROW :].reshape(count, -1, ROW)
    others[:, :, :4] += rng.normal(size=(*others.shape[:2], 4)) * (scale * SCENE_STEP)
    others[:, :, 0] = np.clip(others[:, :, 0], -RANGE, RANGE)
    others[:, :, 2] = np.clip(others[:, :, 2], 0.0, 40.0)
    ego_speed = proposals[:, HEADER + 2] + rng.normal(size=count) * (0.5 * scale)
    proposals[:, HEADER + 2] = np.clip(ego_speed, 0.0, 40.0)
    return proposals


def contracted_scenes(scene: np.ndarray, rng: np.random.Generator, count: int) -> np.ndarray:
    """``(count, W)``: copies of the flat ``scene``, in each one of the four vehicles nearest to
    the ego (drawn uniformly) moved towards it: its offsets from the ego's centre along and
    across the lane scaled by two independent factors uniform in ``[0, 1]``, its speeds kept.
    Relabelled, the copies that stay safe come nearer the safe set's edge (a vehicle close ahead
    that pulls away, one close beside that moves off) than scenes as driven do."""
    proposals = np.repeat(np.asarray(scene, dtype=float)[None], count, axis=0)
    if not count or len(scene) == HEADER + ROW:  # no other vehicle to move
        return proposals
    others = proposals[:, HEADER + ROW :].reshape(count, -1, ROW)
    ego = proposals[:, HEADER : HEADER + 2]
    distance = np.hypot(*(others[0, :, :2] - ego[0]).T)
    nearest = np.argsort(distance, kind="stable")[: STATE_VEHICLES - 1]
    chosen = nearest[rng.integers(0, len(nearest), count)]
    rows = np.arange(count)
    offsets = others[rows, chosen, :2] - ego
    others[rows, chosen, :2] = ego + offsets * rng.uniform(0.0, 1.0, (count, 2))
    return proposals


def safe_states_of(
    scenes: Sequence[np.ndarray], safety_brake: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(states, safe)``: the 25-number states of ``n`` flat scenes (of any widths) and whether
    each is safe (RSS situation margin at least :data:`SAFE_MARGIN` with ``safety_brake``
    m/s^2, and no overlap)."""
    states, margins = labelled_states_of(scenes, safety_brake)
    return states, margins >= SAFE_MARGIN


def labelled_states_of(
    scenes: Sequence[np.ndarray], safety_brake: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(states, margins)``: the 25-number states of ``n`` flat scenes and their RSS situation
    margins (m, with ``safety_brake`` m/s^2; ``-inf`` where a vehicle overlaps the ego)."""
    decoded = [Scene.from_state(s) for s in scenes]
    states = np.array([sbf_state(s) for s in decoded]).reshape(-1, STATE_SIZE)
    margins = np.array([rss_danger(s, safety_brake)[1] for s in decoded], dtype=float)
    return states, np.where(is_overlap(states), -np.inf, margins)


def edge_states(
    scenes: Sequence[np.ndarray],
    rng: np.random.Generator,
    count: int,
    draws: int,
    safety_brake: float,
) -> np.ndarray:
    """Safe states near the safe set's edge, up to ``count`` per scene: of every ``draws``
    contracted copies of a scene (:func:`contracted_scenes`), the safe one of least RSS margin
    (none where no copy is safe)."""
    proposals = [row for scene in scenes for row in contracted_scenes(scene, rng, count * draws)]
    states, margins = labelled_states_of(proposals, safety_brake)
    margins = np.where(margins >= SAFE_MARGIN, margins, np.inf).reshape(-1, draws)
    best = np.argmin(margins, axis=1)
    kept = np.isfinite(margins[np.arange(len(margins)), best])
    return states.reshape(-1, draws, STATE_SIZE)[np.arange(len(margins)), best][kept]


def allowed(arrays: Mapping[str, np.ndarray], monitor: HighwayRSSMonitor) -> np.ndarray:
    """``(n,)``: whether the RSS monitor allows each transition's meta-action in its scene."""
    return np.array([
        bool((monitor.margins(scene_of(scene), np.array([action])) >= 0).all())
        for scene, action in zip(arrays["scene"], arrays["action"].tolist(), strict=True)
    ], dtype=bool)  # fmt: skip


def scene_sets(
    arrays: Mapping[str, np.ndarray],
    monitor: HighwayRSSMonitor,
    rng: np.random.Generator,
    perturbed: int = 0,
    scale: float = 10.0,
    contracted: int = 0,
) -> SceneSets:
    """The labelled sets of a transitions file's arrays (module docstring); ``rng`` places the
    overlap states (one per safe state) and, with ``perturbed``, adds that many perturbed copies
    of every safe scene (:func:`perturbed_scenes` with ``scale``) that stay safe to the safe
    states, and with ``contracted`` that many states near the edge of the safe set per safe
    scene (:func:`edge_states`, of :data:`EDGE_DRAWS` draws each)."""
    safe_rows = (arrays["rss_margin"] >= SAFE_MARGIN) & ~arrays["collision"]
    safe = arrays["state"][safe_rows]
    scenes = tuple(scene_of(scene) for scene in arrays["scene"][safe_rows])
    if perturbed:
        copies = [row for s in scenes for row in perturbed_scenes(s, rng, perturbed, scale)]
        extra, stays = safe_states_of(copies, monitor.safety_brake)
        safe = np.vstack([safe, extra[stays]])
    if contracted:
        edge = edge_states(scenes, rng, contracted, EDGE_DRAWS, monitor.safety_brake)
        safe = np.vstack([safe, edge])
    crashed = arrays["next_state"][arrays["collision"]]
    unsafe = np.vstack([crashed[is_overlap(crashed)], overlap_states(safe, rng)])
    kept = allowed(arrays, monitor)
    return SceneSets(
        safe, unsafe.reshape(-1, STATE_SIZE), arrays["state"][kept], arrays["next_state"][kept],
        scenes, replays_of(arrays, kept),
    )  # fmt: skip


def merge_sets(parts: list[SceneSets]) -> SceneSets:
    """The sets of several files, stacked in order."""
    return SceneSets(
        *(np.vstack([getattr(p, key) for p in parts]).reshape(-1, STATE_SIZE)
          for key in ("safe", "unsafe", "before", "after")),
        tuple(scene for part in parts for scene in part.safe_scenes),
        tuple(replay for part in parts for replay in part.replays),
    )  # fmt: skip
