"""quadprog: Goldfarb–Idnani dual active-set solver (optional; GPL, so not a core dependency)."""

from __future__ import annotations

import numpy as np

from .base import BackendOutcome, QPBackend


class QuadprogBackend(QPBackend):
    """Exact active-set solution via ``quadprog.solve_qp``.

    quadprog solves ``min 1/2 x^T G x - a^T x`` subject to ``C^T x >= b``. It was seen to hang
    on degenerate instances (equal bounds with duplicate and opposite rows) and has no time
    limit: use it to compare, not in a control loop.
    """

    name = "quadprog"

    def __init__(self, P: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        try:
            import quadprog
        except ImportError as exc:
            raise ImportError(
                "the quadprog backend needs the optional package quadprog: "
                "pip install 'barrier-shield[bench]'"
            ) from exc
        super().__init__(P, lo, hi)
        self._solve_qp = quadprog.solve_qp
        eye = np.eye(self.n)
        finite_lo = np.isfinite(lo)
        finite_hi = np.isfinite(hi)
        self._box_C = np.vstack([eye[finite_lo], -eye[finite_hi]])
        self._box_b = np.concatenate([lo[finite_lo], -hi[finite_hi]])

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance with quadprog."""
        keep = np.isfinite(d)
        constraints = np.vstack([-C[keep], self._box_C]).T
        rhs = np.concatenate([-d[keep], self._box_b])
        if rhs.size == 0:  # quadprog cannot take an empty constraint matrix
            return BackendOutcome(self.unconstrained_minimiser(q), "optimal")
        try:
            z = self._solve_qp(self.P, -q, np.ascontiguousarray(constraints), rhs, 0)[0]
        except ValueError as exc:
            if "inconsistent" in str(exc):
                return BackendOutcome(None, "infeasible", f"quadprog: {exc}")
            return BackendOutcome(None, "fault", f"quadprog: {exc}")
        return BackendOutcome(z, "optimal")
