"""The shield for Discrete and MultiDiscrete actions: every candidate action is judged.

The action set is enumerated once (MultiDiscrete in ``numpy.ndindex`` order of its ``nvec``,
offset by its ``start``).
Each step every monitor gives the margins of every candidate: by the function of the state that
its ``candidates_function(candidates)`` gave for this shield's candidates at construction, when
it has one; else by ``candidate_margins``; else by ``margins``, one candidate at a time. A
candidate is safe when all its margins are ``>= 0``. The correction keeps a safe proposal;
otherwise it takes the safe candidate the policy prefers most: the highest ``preferences`` score
(its Q-values) when given, else the candidate nearest the proposal (for MultiDiscrete: fewest
components changed, then the smallest L1 change), ties broken by the largest smallest margin. No
safe candidate: infeasible.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .core import _SATISFIED, Assessment, InterventionStyle, ShieldBase
from .meta_controller import SwitchingPolicy
from .monitors import Monitor

MAX_CANDIDATES = 4096
_FLOAT = np.dtype(float)


def _read_only(action: np.ndarray) -> np.ndarray:
    """An int64 copy of ``action`` over an immutable buffer: no caller can make it writeable
    again (``flags.writeable = True`` raises), so no decision can change a shared action."""
    array = np.asarray(action, dtype=np.int64)
    return np.frombuffer(array.tobytes(), dtype=np.int64).reshape(array.shape)


def _margins_function(monitor: Monitor, candidates: np.ndarray) -> Callable[[np.ndarray], Any]:
    """``state -> margins of every candidate`` for ``monitor`` (module docstring)."""
    bound = getattr(monitor, "candidates_function", None)
    if bound is not None:
        return bound(candidates)
    batched = getattr(monitor, "candidate_margins", None)
    if batched is not None:
        return lambda state: batched(state, candidates)
    return lambda state: [monitor.margins(state, c) for c in candidates]


class DiscreteShield(ShieldBase):
    """Shields a ``Discrete(n, start)`` or a one-dimensional ``MultiDiscrete(nvec)`` space.

    Args:
        monitors: each answers ``margins(state, action)`` (and optionally the batched
            ``candidate_margins(state, candidates) -> (N, k)``, or
            ``candidates_function(candidates) -> (state -> (N, k))`` for candidates that never
            change) for this space's actions.
        safety_controller: ``state -> action`` in the space, the SC.
        action_space: the space shielded (at most 4096 joint actions).
        The other arguments are those of :class:`~shield.runtime.core.ShieldBase`.
    """

    def __init__(
        self,
        monitors: Sequence[Monitor],
        safety_controller: Callable[[np.ndarray], Any],
        action_space: gym.spaces.Discrete | gym.spaces.MultiDiscrete,
        style: InterventionStyle = "hybrid",
        switching: SwitchingPolicy | None = None,
        emergency_action: Any = None,
        strict: bool = False,
        time_budget_s: float | None = None,
    ) -> None:
        if isinstance(action_space, gym.spaces.Discrete):
            start, n = int(action_space.start), int(action_space.n)
            self.candidates = np.arange(start, start + n, dtype=np.int64)
        elif isinstance(action_space, gym.spaces.MultiDiscrete):
            if action_space.nvec.ndim != 1:
                raise ValueError(
                    f"DiscreteShield takes one-dimensional MultiDiscrete spaces, got nvec of "
                    f"shape {action_space.nvec.shape}; flatten the space first"
                )
            n = math.prod(int(v) for v in action_space.nvec)  # Python ints: no overflow
            if n <= MAX_CANDIDATES:
                offsets = np.array(list(np.ndindex(*action_space.nvec)), dtype=np.int64)
                self.candidates = offsets + np.asarray(action_space.start, dtype=np.int64)
        else:
            raise TypeError(
                f"DiscreteShield shields Discrete and MultiDiscrete spaces, got "
                f"{type(action_space).__name__}; use Shield for Box, MultiAgentShield for Tuple"
            )
        if n > MAX_CANDIDATES:
            raise ValueError(
                f"the action space has {n} joint actions; DiscreteShield judges each of them "
                f"every step and takes at most {MAX_CANDIDATES}"
            )
        super().__init__(
            monitors, safety_controller, style, switching, emergency_action, strict, time_budget_s
        )
        self.action_space = action_space
        self.n_candidates = n
        self._discrete_range = (
            (start, start + n) if isinstance(action_space, gym.spaces.Discrete) else None
        )
        # Discrete: each action's array, made once and read-only (the decisions share them)
        self._arrays = tuple(_read_only(c) for c in self.candidates) if self._discrete_range else ()
        self._functions = [
            (_margins_function(monitor, self.candidates), (n, len(monitor.names)))
            for monitor in self.monitors
        ]
        self._check_emergency_action()

    def index_of(self, action: np.ndarray) -> int:
        """The candidate number of a valid action."""
        if self._discrete_range is not None:
            return int(action) - self._discrete_range[0]
        offsets = np.asarray(action) - np.asarray(self.action_space.start)
        return int(np.ravel_multi_index(tuple(offsets), self.action_space.nvec))

    def validate_action(self, action: object) -> np.ndarray:
        """An int64 array (shape ``()`` for Discrete, ``(d,)`` for MultiDiscrete) in the space;
        for Discrete, the action's own read-only array."""
        if self._discrete_range is not None:
            if isinstance(action, np.ndarray) and action.ndim == 0 and action.dtype.kind in "iu":
                action = int(action)  # SB3's predict gives 0-d arrays
            if isinstance(action, (int, np.integer)):
                low, high = self._discrete_range  # the common case, without numpy's conversions
                if low <= action < high:
                    return self._arrays[action - low]
        array = np.asarray(action)
        if array.dtype.kind not in "iub" and not (
            array.dtype.kind == "f"
            and np.isfinite(array).all()
            and (array == np.round(array)).all()
        ):
            raise ValueError(f"it is not an integer action: {action!r}")
        shape = (
            () if isinstance(self.action_space, gym.spaces.Discrete) else self.candidates[0].shape
        )
        if array.size != int(np.prod(shape, dtype=int)):
            raise ValueError(f"it has shape {array.shape}, the space's actions {shape}")
        array = array.astype(np.int64).reshape(shape)
        if not self.action_space.contains(array.astype(self.action_space.dtype)):
            raise ValueError(f"{array.tolist()} is not in the action space {self.action_space}")
        return array if self._discrete_range is None else self._arrays[self.index_of(array)]

    def _candidate(self, index: int) -> np.ndarray:
        """Candidate ``index`` as an action: its read-only array (Discrete), else a copy."""
        return self._arrays[index] if self._arrays else self.candidates[index].copy()

    def candidate_margins(self, state: np.ndarray) -> np.ndarray:
        """``(N, k)``: every candidate's margins at ``state``, monitors in order."""
        blocks = []
        for function, shape in self._functions:
            block = function(state)
            if type(block) is not np.ndarray or block.dtype is not _FLOAT or block.shape != shape:
                block = np.asarray(block, dtype=float).reshape(shape)
            blocks.append(block)
        return blocks[0] if len(blocks) == 1 else np.hstack(blocks)

    def _choose(
        self, rows: list[list[float]], safe: list[bool], proposal: int, preferences: Any
    ) -> int:
        """The safe candidate the policy prefers most (see the module docstring); ``rows`` is
        the margin matrix as lists (plain Python: a handful of candidates is faster so)."""
        indices = [i for i, ok in enumerate(safe) if ok]
        lowest = [min(row) for row in rows]  # safe rows hold no NaN (NaN >= 0 is False)
        if preferences is not None:
            scores = np.asarray(preferences, dtype=float).reshape(-1)
            if scores.shape != (self.n_candidates,):
                raise ValueError(
                    f"preferences have shape {scores.shape}, expected ({self.n_candidates},)"
                )
            score = [(1, v) if v == v else (0, 0.0) for v in scores.tolist()]  # NaN: least
            return max(indices, key=lambda i: (score[i], lowest[i]))
        if self._discrete_range is not None:
            # Discrete actions have no order: every other action changes one component
            return max(indices, key=lambda i: (i == proposal, lowest[i]))
        flat = self.candidates.reshape(self.n_candidates, -1)
        changed = (flat != flat[proposal]).sum(axis=1).tolist()
        change = np.abs(flat - flat[proposal]).sum(axis=1).tolist()
        return max(indices, key=lambda i: (-changed[i], -change[i], lowest[i]))

    def assess(
        self, state: np.ndarray, action: np.ndarray, preferences: np.ndarray | None = None
    ) -> Assessment:
        """Every candidate's margins; the proposal kept if safe, else the preferred safe one."""
        matrix = self.candidate_margins(state)
        proposal = self.index_of(action)
        assessment = Assessment(
            matrix[proposal], None, None, "not_run", "", lambda a: matrix[self.index_of(a)]
        )
        if self.style in ("filter", "hybrid"):
            rows = matrix.tolist()
            if all(map(_SATISFIED, rows[proposal])):  # NaN is not satisfied
                chosen = proposal  # the others need not be judged
            else:
                safe = [all(map(_SATISFIED, row)) for row in rows]
                if not any(safe):
                    assessment.solver_status = "infeasible"
                    return assessment
                chosen = self._choose(rows, safe, proposal, preferences)
            assessment.solver_status = "optimal"
            assessment.candidate = action if chosen == proposal else self._candidate(chosen)
            assessment.candidate_margins = (
                assessment.proposed_margins if chosen == proposal else matrix[chosen]
            )
        return assessment

    def check_space(self, space: gym.Space) -> None:
        """The same space as the one given at construction."""
        if space != self.action_space:
            raise ValueError(f"the env's action space is {space}, the shield's {self.action_space}")

    def env_action(self, executed: np.ndarray, space: gym.Space) -> Any:
        """A Python int for Discrete, an array of the space's dtype for MultiDiscrete."""
        if isinstance(space, gym.spaces.Discrete):
            return int(executed)
        return executed.astype(space.dtype)
