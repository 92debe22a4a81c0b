"""The scene barrier's validation: its conditions checked on held-out simulator data (episodes
of other seeds than the training's), then an adversarial search near the boundary; evidence,
never a proof (sound methods do not reach 25 dimensions), so the verdict is ``validated`` or
``not validated``.

Conditions, each a margin that must be ``>= 0`` (barrier units), over the sets of
:mod:`~shield.highway.scene_data`:

- ``safe``: ``B(x)`` on the safe states;
- ``unsafe``: ``-B(x)`` on the collision states;
- ``decrease``: ``max(B(x+) - (1 - gamma) B(x), -B(x))`` on the allowed transitions: negative
  exactly where ``B(x) > 0`` and the discrete-time condition fails (so that ``{B >= 0}`` is
  invariant along the transitions the shield allows).

The bound. With no violation among ``N`` independent samples of a condition's distribution,
the probability that a sample violates it is below ``ln(1/delta)/N`` with confidence
``1 - delta`` (:func:`verifiers.certify.sampling.violation_bound`). With ``k > 0`` violations
there is no such bound: the record gives ``k`` and the empirical rate ``k/N``. The held-out
states come from whole episodes, and the steps of one episode are not independent, which the
bound assumes; it speaks of states drawn as those episodes draw them.

The adversarial search (random-perturbation hill climbing, from the samples of least margin)
climbs the barrier's uncapped value (:meth:`~shield.highway.scene_barrier.SceneBarrier.uncapped`,
of ``B``'s sign: the capped ``B`` is flat deep inside the safe set, where a climb would not
move; :func:`decrease_guide` for the decrease condition), so its ``worst_margin`` is in those
units. It perturbs safe *scenes* (the others' positions and speeds, the ego's speed) and keeps
only those that stay safe (:func:`~shield.highway.scene_data.safe_states_of`) without an
overlap, lowering ``B``; and perturbs collision states within the overlap box (and the other
vehicles) raising ``B``. For the decrease condition it searches the simulator itself: the
transitions of least margin are rebuilt in highway-env (:mod:`~shield.highway.scene_replay`),
the vehicles of a copy of the simulator moved and the copy stepped by the transition's
meta-action, kept when the RSS monitor still allows that action and no vehicle overlaps the
ego; the successor is the simulator's. A point it finds with a negative margin is a violation
too (the record keeps up to five of them, as states; a transition's two side by side), and any
makes the verdict ``not validated``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from controllers.highway.scene import Scene
from verifiers.certify.sampling import violation_bound

from .monitor import HighwayRSSMonitor
from .scene_barrier import SceneBarrier
from .scene_data import OVERLAP, SceneSets, is_overlap, perturbed_scenes, safe_states_of
from .scene_replay import perturbed_copy, rebuild, step_copy
from .transitions import STATE_FEATURES, STATE_SIZE, STATE_VEHICLES, sbf_state

CONDITIONS = ("safe", "unsafe", "decrease")
_STATE_STEP = np.array([1.0, 0.2, 0.5, 0.1])  # m, m, m/s, m/s: x, y, vx, vy of a state's rows


@dataclass(frozen=True)
class ValidationSettings:
    """``delta`` (one minus the confidence, in (0, 1)); the adversarial search's ``starts``
    per condition, ``steps`` of hill climbing from each and ``proposals`` per step."""

    delta: float = 1e-3
    starts: int = 20
    steps: int = 30
    proposals: int = 8

    def __post_init__(self) -> None:
        if not 0 < self.delta < 1:
            raise ValueError(f"delta must be in (0, 1), got {self.delta}")
        if min(self.starts, self.steps, self.proposals) < 0:
            raise ValueError("starts, steps and proposals must be >= 0")


def condition_margins(barrier: SceneBarrier, sets: SceneSets, gamma: float) -> dict[str, Any]:
    """Each condition's margins ``(n,)`` over ``sets`` (module docstring)."""
    return {
        "safe": barrier(sets.safe),
        "unsafe": -barrier(sets.unsafe),
        "decrease": decrease_margins(barrier, sets.before, sets.after, gamma),
    }


def condition_record(margins: np.ndarray, delta: float) -> dict[str, Any]:
    """One condition's sampling verdict: ``samples``, ``violations``, ``rate`` (``k/N``),
    ``bound`` (``ln(1/delta)/N`` with no violation, else None) and ``worst_margin``."""
    samples, violations = len(margins), int((margins < 0).sum())
    return {
        "samples": samples,
        "violations": violations,
        "rate": violations / samples if samples else None,
        "bound": violation_bound(samples, delta) if samples and not violations else None,
        "worst_margin": float(margins.min()) if samples else None,
    }


Proposer = Callable[[Any], tuple[Sequence[Any], np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class SearchResult:
    """One adversarial search: its ``summary`` (``starts``, ``evaluated``, ``violations``:
    starts that ended below 0, ``worst_margin``), the ``found`` states it ended at below 0
    ``(k, width)`` and every point it moved to on the way, ``path`` ``(m, width)`` (the
    counterexamples a refinement round trains on; :mod:`~shield.highway.scene_refinement`)."""

    summary: dict[str, Any]
    found: np.ndarray
    path: np.ndarray


def hill_climb(
    starts: Sequence[Any],
    start_states: np.ndarray,
    propose: Proposer,
    margin: Callable[[np.ndarray], np.ndarray],
    settings: ValidationSettings,
) -> SearchResult:
    """Random-perturbation hill climbing down a condition's margin from the ``settings.starts``
    points of least margin (``starts``, with their states ``start_states`` ``(n, width)``:
    25-number states, or a transition's two side by side). ``propose(point)`` gives ``(points,
    states, keep)``: perturbed points, their states and whether each is still in the
    condition's set; a step moves to the kept one of least margin when it is lower."""
    width = start_states.shape[1]
    values = margin(start_states)
    ends, path, worst, evaluated = [], [], float(values.min(initial=np.inf)), 0
    for start in np.argsort(values, kind="stable")[: settings.starts]:
        point, state, value = starts[start], start_states[start], values[start]
        for _ in range(settings.steps):
            points, states, keep = propose(point)
            evaluated += int(keep.sum())
            if not keep.any():
                continue
            scores = margin(states[keep])
            best = int(np.argmin(scores))
            if scores[best] < value:
                chosen = np.flatnonzero(keep)[best]
                point, state, value = points[chosen], states[chosen], float(scores[best])
                path.append(state)
        if value < 0:
            ends.append(state)
        worst = min(worst, value)
    summary = {"starts": min(settings.starts, len(starts)), "evaluated": evaluated,
               "violations": len(ends), "worst_margin": worst}  # fmt: skip
    return SearchResult(summary, np.array(ends).reshape(-1, width),
                        np.array(path).reshape(-1, width))  # fmt: skip


def search_safe(
    barrier: SceneBarrier,
    scenes: Sequence[np.ndarray],
    settings: ValidationSettings,
    rng: np.random.Generator,
    safety_brake: float,
) -> SearchResult:
    """:func:`hill_climb` down ``B`` over perturbed safe scenes that stay safe
    (:func:`~shield.highway.scene_data.safe_states_of`); it climbs the uncapped value, which has
    ``B``'s sign and no plateau."""

    def propose(scene: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        proposals = perturbed_scenes(scene, rng, settings.proposals)
        return (proposals, *safe_states_of(proposals, safety_brake))

    states = np.array([sbf_state(Scene.from_state(s)) for s in scenes]).reshape(-1, STATE_SIZE)
    return hill_climb(scenes, states, propose, barrier.uncapped, settings)


def search_unsafe(
    barrier: SceneBarrier,
    states: np.ndarray,
    settings: ValidationSettings,
    rng: np.random.Generator,
) -> SearchResult:
    """:func:`hill_climb` up ``B`` (its uncapped value, of the same sign) over collision
    states, perturbing the other vehicles' rows and keeping the proposals that still overlap
    the ego."""
    rows = (STATE_VEHICLES, len(STATE_FEATURES))

    def propose(state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        moved = np.repeat(state.reshape(1, *rows), settings.proposals, axis=0)
        moved[:, 1:, 1:] += rng.normal(size=(settings.proposals, rows[0] - 1, 4)) * _STATE_STEP
        moved = moved.reshape(settings.proposals, -1)
        return moved, moved, is_overlap(moved)

    return hill_climb(states, states, propose, lambda x: -barrier.uncapped(x), settings)


def decrease_margins(
    barrier: SceneBarrier, before: np.ndarray, after: np.ndarray, gamma: float
) -> np.ndarray:
    """``(n,)``: the decrease condition's margins of transitions (module docstring)."""
    value = barrier(before)
    return np.maximum(barrier(after) - (1 - gamma) * value, -value)


def decrease_guide(
    barrier: SceneBarrier, before: np.ndarray, after: np.ndarray, gamma: float
) -> np.ndarray:
    """``(n,)``: what the decrease search climbs down, ``max(U(x+) - (1 - gamma) B(x), -U(x))``
    with ``U`` the uncapped value: equal to :func:`decrease_margins` where neither state's ``U``
    exceeds the cap, negative exactly where it is, and not flat where it is (both states deep
    inside the safe set)."""
    uncapped = barrier.uncapped(before)  # the network once: B is its minimum with the cap
    value = np.minimum(uncapped, barrier.cap)
    return np.maximum(barrier.uncapped(after) - (1 - gamma) * value, -uncapped)


def search_decrease(
    barrier: SceneBarrier,
    sets: SceneSets,
    gamma: float,
    settings: ValidationSettings,
    rng: np.random.Generator,
    safety_brake: float,
) -> SearchResult:
    """:func:`hill_climb` down the decrease margin in the simulator: from the transitions of
    least margin, rebuilt (:func:`~shield.highway.scene_replay.rebuild`), perturbed copies of
    the simulator's state before the step (:func:`~shield.highway.scene_replay.perturbed_copy`)
    stepped by the transition's meta-action; a copy is kept when the RSS monitor allows that
    action in it and no vehicle overlaps the ego. States are ``(before, after)`` side by side
    ``(n, 50)``; it climbs :func:`decrease_guide`. Transitions without a replay (found by a
    search) are not starts; ``ValueError`` when ``sets`` has no replays."""
    if len(sets.replays) != len(sets.before):
        raise ValueError(
            f"the decrease search needs one replay per transition, got {len(sets.replays)} for "
            f"{len(sets.before)}: build the sets with scene_data.scene_sets"
        )

    def margin(pairs: np.ndarray) -> np.ndarray:
        return decrease_guide(barrier, pairs[:, :STATE_SIZE], pairs[:, STATE_SIZE:], gamma)

    recorded = np.array([r is not None for r in sets.replays], dtype=bool)
    pairs = np.hstack([sets.before, sets.after])[recorded]
    replays = [r for r in sets.replays if r is not None]
    chosen = np.argsort(margin(pairs), kind="stable")[: settings.starts]
    starts = []
    for index in chosen.tolist():
        replay = replays[index]
        env = rebuild(replay)
        monitor = HighwayRSSMonitor(env.action_type.actions, safety_brake)
        starts.append((env, replay.action, monitor))

    def propose(point: tuple) -> tuple[list[tuple], np.ndarray, np.ndarray]:
        env, action, monitor = point
        points, states, keep = [], [], []
        for _ in range(settings.proposals):
            moved = perturbed_copy(env, rng)
            scene, next_scene, _ = step_copy(moved, action)
            state = sbf_state(Scene.from_state(scene))
            allowed = bool((monitor.margins(scene, np.array([action])) >= 0).all())
            points.append((moved, action, monitor))
            states.append(np.concatenate([state, sbf_state(Scene.from_state(next_scene))]))
            keep.append(allowed and not is_overlap(state[None])[0])
        return points, np.array(states), np.array(keep)

    return hill_climb(starts, pairs[chosen], propose, margin, settings)


def searches_of(
    barrier: SceneBarrier,
    sets: SceneSets,
    gamma: float,
    settings: ValidationSettings,
    rng: np.random.Generator,
    safety_brake: float,
) -> dict[str, SearchResult]:
    """The three conditions' adversarial searches over ``sets``, in the order of
    :data:`CONDITIONS` (the collision search from the overlapping collision states)."""
    collisions = sets.unsafe[is_overlap(sets.unsafe)]
    return {
        "safe": search_safe(barrier, sets.safe_scenes, settings, rng, safety_brake),
        "unsafe": search_unsafe(barrier, collisions, settings, rng),
        "decrease": search_decrease(barrier, sets, gamma, settings, rng, safety_brake),
    }


def validate_scene_barrier(
    barrier: SceneBarrier,
    sets: SceneSets,
    gamma: float,
    settings: ValidationSettings,
    seed: int,
    safety_brake: float,
) -> dict[str, Any]:
    """The validation record's ``status``, ``delta``, ``conditions`` (per condition the
    sampling verdict of :func:`condition_record` and its ``adversarial`` search) and
    ``statement``, from held-out ``sets``; ``seed`` seeds the search."""
    rng = np.random.default_rng(seed)
    conditions = {
        name: condition_record(margins, settings.delta)
        for name, margins in condition_margins(barrier, sets, gamma).items()
    }
    searches = searches_of(barrier, sets, gamma, settings, rng, safety_brake)
    for name, search in searches.items():
        found = search.found[:5].tolist()
        conditions[name]["adversarial"] = {**search.summary, "counterexamples": found}
    clean = all(
        c["samples"] and not c["violations"] and not c["adversarial"]["violations"]
        for c in conditions.values()
    )
    return {
        "status": "validated" if clean else "not validated",
        "delta": settings.delta,
        "conditions": conditions,
        "search": asdict(settings),
        "statement": (
            "Evidence by sampling, not a proof. For a condition with 0 violations in N held-out "
            "samples: with confidence 1 - delta, a state drawn as the held-out episodes draw "
            "them violates it with probability below ln(1/delta)/N (steps of one episode are "
            "not independent, which the bound assumes)."
        ),
        "overlap_box_m": list(OVERLAP),
    }
