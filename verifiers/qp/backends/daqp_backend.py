"""DAQP: a dual active-set solver for small dense QPs (MIT licence, C core)."""

from __future__ import annotations

import daqp
import numpy as np

from .base import BackendOutcome, QPBackend

_EXIT_MESSAGES = {
    -2: "cycling detected",
    -3: "unbounded problem",
    -4: "iteration limit reached",
    -5: "problem is not convex",
    -6: "initial working set is overdetermined",
}


class DaqpBackend(QPBackend):
    """Exact (active-set) solution with a tight primal tolerance.

    DAQP takes the box as its first ``n`` "simple bounds" and the rows after them; infinite
    bounds are accepted as they are.
    """

    name = "daqp"

    def __init__(
        self, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, primal_tol: float = 1e-11
    ) -> None:
        super().__init__(P, lo, hi)
        self._P = np.ascontiguousarray(P, dtype=float)
        self._primal_tol = primal_tol
        self._by_rows: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _row_arrays(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per row count: the upper-bound buffer (box part filled), lower bounds, senses."""
        arrays = self._by_rows.get(k)
        if arrays is None:
            upper = np.concatenate([self.hi, np.zeros(k)])
            lower = np.concatenate([self.lo, np.full(k, -np.inf)])
            sense = np.zeros(self.n + k, dtype=np.int32)
            arrays = self._by_rows[k] = (upper, lower, sense)
        return arrays

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance with DAQP."""
        upper, lower, sense = self._row_arrays(C.shape[0])
        upper[self.n :] = d
        z, _, exitflag, _ = daqp.solve(
            self._P,
            q,
            np.ascontiguousarray(C),
            upper,
            lower,
            sense,
            primal_tol=self._primal_tol,
        )
        if exitflag == 1:
            return BackendOutcome(np.asarray(z), "optimal")
        if exitflag == -1:
            return BackendOutcome(None, "infeasible", "DAQP: the rows and bounds are inconsistent")
        return BackendOutcome(None, "fault", f"DAQP: {_EXIT_MESSAGES.get(exitflag, exitflag)}")
