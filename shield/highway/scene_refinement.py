"""Counterexample-guided refinement of the scene barrier: the learner-verifier loop of the
certified barriers, with the adversarial searches of :mod:`~shield.highway.scene_validation`
as the verifier, run on the *training* sets (the held-out ones stay unseen until validation).

Round ``r`` (of :attr:`RefinementSettings.rounds`): every condition's search runs against the
current barrier, every point each search moved to on its way down the margin (its ``path``:
safe states the barrier scores low, collision states it scores high, simulated transitions
that come near breaking the decrease) joins the training sets :data:`WEIGHT` times over (so
that a few hundred points weigh against tens of thousands; the trials below also tried once),
and training goes on from the current weights for :attr:`RefinementSettings.epochs`.
Transitions found by the search have no replay: later decrease searches start from the
recorded ones. Deterministic for a seed.

No rounds by default: in trials on 384 training episodes (``examples/train_scene_barrier.py
--episodes 48``), with the earlier barrier (one MLP over the 25 numbers, before the pair
structure and the edge states of :mod:`~shield.highway.scene_data`, with which the searches find
nothing), they did not make the barrier harder to break. With every counterexample ten
times over, three rounds of 500 epochs raised the held-out violations (safe 0 -> 9, decrease
0 -> 3) and the searches' finds (collision 1 -> 14 of 20 starts); with each once, two rounds of
1,000 epochs at a learning rate of 3e-4 widened every held-out margin (the least safe one 0.50 ->
1.00, collision 0.93 -> 1.37, decrease 0.14 -> 0.50) but the searches still found as many safe
scenes (18 of 20) and more collision states (1 -> 5). Each round fixes what its search found and
the next search finds new ones elsewhere in 25 dimensions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .scene_barrier import SceneBarrier
from .scene_data import SceneSets
from .scene_learner import SceneTraining, train_scene_barrier
from .scene_validation import SearchResult, ValidationSettings, searches_of
from .transitions import STATE_SIZE

WEIGHT = 10  # copies of every counterexample in the training sets


@dataclass(frozen=True)
class RefinementSettings:
    """``rounds`` of search and retraining (>= 0), ``epochs`` of training in each (>= 1) at
    ``learning_rate`` (> 0; Adam starts afresh each round, so below the first training's) and
    the searches' ``search`` settings (on the training sets)."""

    rounds: int = 0
    epochs: int = 300
    learning_rate: float = 1e-3
    search: ValidationSettings = field(
        default_factory=lambda: ValidationSettings(starts=40, steps=10, proposals=6)
    )

    def __post_init__(self) -> None:
        if self.rounds < 0 or self.epochs < 1 or not self.learning_rate > 0:
            raise ValueError(
                f"need rounds >= 0, epochs >= 1 and learning_rate > 0, got {self.rounds}, "
                f"{self.epochs}, {self.learning_rate}"
            )

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON-ready values."""
        return {"rounds": self.rounds, "epochs": self.epochs, "weight": WEIGHT,
                "learning_rate": self.learning_rate,
                "search": vars(self.search).copy()}  # fmt: skip


def with_counterexamples(sets: SceneSets, searches: dict[str, SearchResult]) -> SceneSets:
    """``sets`` with every search's path added :data:`WEIGHT` times: the safe search's to the
    safe states, the collision search's to the collision states, the decrease search's
    ``(before, after)`` pairs to the transitions (with no replay)."""
    safe, unsafe, pairs = (np.repeat(searches[name].path, WEIGHT, axis=0)
                           for name in ("safe", "unsafe", "decrease"))  # fmt: skip
    return replace(
        sets,
        safe=np.vstack([sets.safe, safe]),
        unsafe=np.vstack([sets.unsafe, unsafe]),
        before=np.vstack([sets.before, pairs[:, :STATE_SIZE]]),
        after=np.vstack([sets.after, pairs[:, STATE_SIZE:]]),
        replays=(*sets.replays, *[None] * len(pairs)),
    )


def refine_scene_barrier(
    barrier: SceneBarrier,
    sets: SceneSets,
    training: SceneTraining,
    settings: RefinementSettings,
    seed: int,
    safety_brake: float,
    on_round: Callable[[int, dict[str, Any]], None] | None = None,
) -> tuple[SceneBarrier, list[dict[str, Any]]]:
    """The barrier after ``settings.rounds`` rounds (module docstring) from ``barrier``, trained
    on ``sets`` with ``training``'s settings (its epochs and learning rate ``settings``'), its
    record's ``refinement`` the settings and the history; and the history: per round the
    searches' summaries (with the counterexample copies ``added``), the sets' final counts in
    the record's ``data``. ``seed`` seeds the searches (round ``r`` from
    ``seed + r``); ``on_round(r, summaries)`` is called after each round's search."""
    history = []
    per_round = replace(training, epochs=settings.epochs, learning_rate=settings.learning_rate)
    for round_ in range(settings.rounds):
        rng = np.random.default_rng(seed + round_)
        searches = searches_of(barrier, sets, training.gamma, settings.search, rng, safety_brake)
        summaries = {name: {**s.summary, "added": len(s.path) * WEIGHT}
                     for name, s in searches.items()}  # fmt: skip
        history.append(summaries)
        if on_round is not None:
            on_round(round_, summaries)
        sets = with_counterexamples(sets, searches)
        barrier, _ = train_scene_barrier(sets, per_round, seed, start=barrier)
    final = barrier.record["training"]["final_losses"]
    record = {
        **barrier.record, "data": sets.counts(),
        "training": {**training.as_dict(), "final_losses": final},
        "refinement": {**settings.as_dict(), "history": history},
    }  # fmt: skip
    return SceneBarrier(barrier.mean, barrier.scale, barrier.layers, record, barrier.cap), history
