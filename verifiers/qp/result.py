"""What one filter call returns: the action (or none), a status, and the diagnostics."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class FilterStatus(str, Enum):
    """Outcome of one CBF-QP filter call.

    - ``OPTIMAL``: every row holds (hard mode, or soft mode with zero slack); the action is the
      exact minimiser of the QP.
    - ``RELAXED``: soft mode only; the action is optimal for the penalised problem and at least one
      barrier row needed a positive slack (see ``FilterResult.slack``).
    - ``INFEASIBLE``: hard mode only; no input within the bounds satisfies every row. There is no
      action: the caller's safety controller must act.
    - ``FAULT``: bad numbers (NaN or inf) in the input, or a solver error or time-out. There is no
      action: the caller's safety controller must act.
    """

    OPTIMAL = "optimal"
    RELAXED = "relaxed"
    INFEASIBLE = "infeasible"
    FAULT = "fault"


@dataclass(slots=True)
class FilterResult:
    """The result of one filter call (treat it as read-only).

    Attributes:
        action: the filtered input, shape ``(m,)``; ``None`` unless the status is OPTIMAL or
            RELAXED. Never NaN, never the nominal input by default when the QP failed.
        status: see :class:`FilterStatus`.
        slack: per row, the amount by which the row ``a·u <= b`` was relaxed (>= 0, in the row's
            units); zeros in hard mode. ``None`` when there is no action.
        margins: per row, ``b - a·u`` for the returned action (>= 0 means the row holds).
        barrier_values: per barrier row, ``h(x)`` where the rows came from barriers, else ``None``.
        solve_time_s: wall time of the whole call, in seconds.
        backend: name of the backend that produced the answer.
        message: human-readable detail for INFEASIBLE and FAULT, empty otherwise.
        active_tolerance: a row whose margin is at most this is reported as active.
    """

    action: np.ndarray | None
    status: FilterStatus
    slack: np.ndarray | None
    margins: np.ndarray | None
    barrier_values: np.ndarray | None
    solve_time_s: float
    backend: str
    message: str = ""
    active_tolerance: float = 1e-7

    @classmethod
    def failure(
        cls, status: FilterStatus, message: str, solve_time_s: float, backend: str = ""
    ) -> FilterResult:
        """A result without an action (INFEASIBLE or FAULT), with the reason in ``message``."""
        return cls(None, status, None, None, None, solve_time_s, backend, message)

    @property
    def active(self) -> np.ndarray | None:
        """Per row, whether it holds with equality (margin at most ``active_tolerance``)."""
        return None if self.margins is None else self.margins <= self.active_tolerance

    @property
    def ok(self) -> bool:
        """True when the result carries an action (status OPTIMAL or RELAXED)."""
        return self.action is not None

    def with_barrier_values(self, values: np.ndarray, solve_time_s: float) -> FilterResult:
        """A copy carrying the barrier values ``h(x)`` and an updated total time (seconds)."""
        return FilterResult(
            self.action,
            self.status,
            self.slack,
            self.margins,
            values,
            solve_time_s,
            self.backend,
            self.message,
            self.active_tolerance,
        )
