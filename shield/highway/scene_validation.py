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
perturbs safe *scenes* (the others' positions and speeds, the ego's speed) and keeps only those
that stay safe (:func:`~shield.highway.scene_data.safe_states_of`) without an overlap, lowering
``B``; and perturbs collision states within the overlap box (and the other vehicles) raising
``B``. A point it finds with a negative margin is a violation too (the record keeps up to five
of them, as states), and any makes the verdict ``not validated``. Transitions are only
sampled: a perturbed state has no simulated successor.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from controllers.highway.scene import Scene
from verifiers.certify.sampling import violation_bound

from .scene_barrier import SceneBarrier
from .scene_data import OVERLAP, SceneSets, is_overlap, perturbed_scenes, safe_states_of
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
    before = barrier(sets.before)
    return {
        "safe": barrier(sets.safe),
        "unsafe": -barrier(sets.unsafe),
        "decrease": np.maximum(barrier(sets.after) - (1 - gamma) * before, -before),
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


def hill_climb(
    starts: Sequence[Any],
    start_states: np.ndarray,
    propose: Proposer,
    margin: Callable[[np.ndarray], np.ndarray],
    settings: ValidationSettings,
) -> tuple[dict[str, Any], np.ndarray]:
    """Random-perturbation hill climbing down a condition's margin from the ``settings.starts``
    points of least margin (``starts``, with their 25-number states ``start_states``).
    ``propose(point)`` gives ``(points, states, keep)``: perturbed points, their states and
    whether each is still in the condition's set; a step moves to the kept one of least margin
    when it is lower. Returns the summary (``starts``, ``evaluated``, ``violations``: starts
    that ended below 0, ``worst_margin``) and the states they ended at ``(k, 25)``."""
    values = margin(start_states)
    ends, worst, evaluated = [], float(values.min(initial=np.inf)), 0
    for start in np.argsort(values)[: settings.starts]:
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
        if value < 0:
            ends.append(state)
        worst = min(worst, value)
    summary = {"starts": min(settings.starts, len(starts)), "evaluated": evaluated,
               "violations": len(ends), "worst_margin": worst}  # fmt: skip
    return summary, np.array(ends).reshape(-1, STATE_SIZE)


def search_safe(
    barrier: SceneBarrier,
    scenes: Sequence[np.ndarray],
    settings: ValidationSettings,
    rng: np.random.Generator,
    safety_brake: float,
) -> tuple[dict[str, Any], np.ndarray]:
    """:func:`hill_climb` down ``B`` over perturbed safe scenes that stay safe
    (:func:`~shield.highway.scene_data.safe_states_of`)."""

    def propose(scene: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        proposals = perturbed_scenes(scene, rng, settings.proposals)
        return (proposals, *safe_states_of(proposals, safety_brake))

    states = np.array([sbf_state(Scene.from_state(s)) for s in scenes]).reshape(-1, STATE_SIZE)
    return hill_climb(scenes, states, propose, barrier, settings)


def search_unsafe(
    barrier: SceneBarrier,
    states: np.ndarray,
    settings: ValidationSettings,
    rng: np.random.Generator,
) -> tuple[dict[str, Any], np.ndarray]:
    """:func:`hill_climb` up ``B`` over collision states, perturbing the other vehicles' rows
    and keeping the proposals that still overlap the ego."""
    rows = (STATE_VEHICLES, len(STATE_FEATURES))

    def propose(state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        moved = np.repeat(state.reshape(1, *rows), settings.proposals, axis=0)
        moved[:, 1:, 1:] += rng.normal(size=(settings.proposals, rows[0] - 1, 4)) * _STATE_STEP
        moved = moved.reshape(settings.proposals, -1)
        return moved, moved, is_overlap(moved)

    return hill_climb(states, states, propose, lambda x: -barrier(x), settings)


def validate_scene_barrier(
    barrier: SceneBarrier,
    sets: SceneSets,
    gamma: float,
    settings: ValidationSettings,
    seed: int,
    safety_brake: float,
) -> dict[str, Any]:
    """The validation record's ``status``, ``delta``, ``conditions`` (per condition the
    sampling verdict of :func:`condition_record` and its ``adversarial`` search, None for
    ``decrease``) and ``statement``, from held-out ``sets``; ``seed`` seeds the search."""
    rng = np.random.default_rng(seed)
    conditions = {
        name: condition_record(margins, settings.delta)
        for name, margins in condition_margins(barrier, sets, gamma).items()
    }
    collisions = sets.unsafe[is_overlap(sets.unsafe)]
    searches = {
        "safe": search_safe(barrier, sets.safe_scenes, settings, rng, safety_brake),
        "unsafe": search_unsafe(barrier, collisions, settings, rng),
    }
    for name, (summary, found) in searches.items():
        conditions[name]["adversarial"] = {**summary, "counterexamples": found[:5].tolist()}
    conditions["decrease"]["adversarial"] = None
    clean = all(
        c["samples"] and not c["violations"] and not (c["adversarial"] or {}).get("violations")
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
