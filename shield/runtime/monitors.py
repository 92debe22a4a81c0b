"""Monitors: named safety margins of a candidate action (>= 0 safe), and linear rows for the QP.

A monitor answers, for a state and a candidate action, one margin per named constraint, in that
constraint's units. Monitors of continuous actions also give the rows ``a·u <= b`` whose margins
``b - a·u`` they are, so that the CBF-QP can correct the action minimally.

A margin is judged with a tolerance (:func:`judged_margins`): for rows, the QP solver's own,
:meth:`verifiers.FilterConfig.row_tolerances` (``feasibility_tolerance * max(1, |b_i|)``, in the
row's units), since the filter's answers satisfy their rows only to it; for discrete monitors,
whose margins no solver computes, none.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from verifiers import DiscreteTimeBarrier, SafetyFilter


def judged_margins(margins: np.ndarray, tolerances: np.ndarray | float) -> np.ndarray:
    """The margins as the shield judges them: a margin within its tolerance below zero
    (``-tolerance <= margin < 0``, in the constraint's units: round-off, such as an optimal QP
    answer's ``-5.6e-17``) is satisfied and judged 0; every other margin (NaN too) is itself."""
    return np.where((margins < 0.0) & (margins >= -tolerances), 0.0, margins)


class Monitor(Protocol):
    """What the shield asks about every step."""

    names: tuple[str, ...]

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Per constraint, the margin of ``action`` at ``state`` (>= 0 safe)."""

    def rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``(A (k, m), b (k,))`` with the margins ``b - A u``, or None for discrete monitors."""


class BarrierMonitor:
    """The (high-order) CBF conditions of a :class:`SafetyFilter`'s barriers as a monitor.

    The margin of an action u is the slack of each barrier's condition,
    ``L_f psi + alpha(psi) + L_g psi u`` (the row ``b - a·u``), in the barrier's units per second.
    """

    def __init__(self, safety_filter: SafetyFilter) -> None:
        self.safety_filter = safety_filter
        self.names = safety_filter.names

    def rows(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The barrier rows at ``state``."""
        return self.safety_filter.constraint_rows(state)

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``b - A u`` for the action u."""
        A, b = self.rows(state)
        return b - A @ np.asarray(action, dtype=float)

    def barrier_values(self, state: np.ndarray) -> np.ndarray:
        """``h(x)`` per barrier (>= 0 inside the safe set)."""
        return self.safety_filter.rows(state)[2]


class DiscreteBarrierMonitor:
    """Discrete-time barrier conditions over predicted next states, for discrete actions.

    ``predict(state, candidates) -> next_states (N, n)`` is the model of one step under each of
    N candidate actions; the margin of a candidate is ``h(x⁺) - (1 - gamma) h(x)`` per barrier
    (:class:`~verifiers.DiscreteTimeBarrier`, in the barrier's units).
    """

    def __init__(
        self,
        barriers: Sequence[DiscreteTimeBarrier],
        predict: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        if not barriers:
            raise ValueError("give at least one DiscreteTimeBarrier")
        self.barriers = tuple(barriers)
        self.predict = predict
        self.names = tuple(b.name for b in self.barriers)

    def candidate_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, k)``: each candidate's margin per barrier."""
        next_states = np.asarray(self.predict(state, candidates), dtype=float)
        next_states = next_states.reshape(len(candidates), -1)
        return np.stack([b.candidate_margins(state, next_states) for b in self.barriers], axis=1)

    def margins(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The margins of one action."""
        return self.candidate_margins(state, np.asarray(action)[None])[0]

    def rows(self, state: np.ndarray) -> None:
        """Discrete monitors give no rows."""
        return None
