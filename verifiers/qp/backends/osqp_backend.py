"""OSQP (ADMM) with warm start and solution polishing, one solver object per row count."""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from .base import BackendOutcome, QPBackend

_SOLVED = osqp.SolverStatus.OSQP_SOLVED
_INFEASIBLE = (
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
)


class OsqpBackend(QPBackend):
    """OSQP on the stacked constraint matrix ``[C; I]``, its values updated in place each call.

    The dense pattern of ``C`` is kept (explicit zeros included) so that ``update(Ax=...)`` is
    valid whatever the row values. Tolerances are tight and polishing is on, so that a solved
    problem is exact to the active set; anything but "solved" is reported, never hidden. When the
    unconstrained minimiser already satisfies every row and bound it is returned without calling
    OSQP (whose polishing has nothing to do then, and says so on stdout).
    """

    name = "osqp"

    def __init__(
        self,
        P: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        eps: float = 1e-8,
        max_iter: int = 20000,
    ) -> None:
        super().__init__(P, lo, hi)
        self._P = sp.csc_matrix(np.triu(P))
        self._settings = dict(
            verbose=False,
            eps_abs=eps,
            eps_rel=eps,
            polishing=True,
            warm_starting=True,
            max_iter=max_iter,
            # the default (time-based) rho adaptation was seen to cycle between two values
            # forever on small soft-constrained problems; a fixed iteration interval does not
            adaptive_rho_interval=25,
        )
        self._solvers: dict[int, osqp.OSQP] = {}

    def _stacked_values(self, C: np.ndarray) -> np.ndarray:
        """CSC values of ``[C; I]``: per column, the k entries of C then the identity's 1."""
        return np.vstack([C, np.ones((1, self.n))]).ravel(order="F")

    def _solver(self, C: np.ndarray, q: np.ndarray, d: np.ndarray) -> tuple[osqp.OSQP, bool]:
        k = C.shape[0]
        solver = self._solvers.get(k)
        if solver is not None:
            return solver, False
        n = self.n
        indptr = np.arange(0, (k + 1) * n + 1, k + 1)
        indices = np.concatenate([np.r_[np.arange(k), k + j] for j in range(n)]).astype(np.int64)
        A = sp.csc_matrix((self._stacked_values(C), indices, indptr), shape=(k + n, n))
        lower = np.concatenate([np.full(k, -np.inf), self.lo])
        upper = np.concatenate([d, self.hi])
        solver = osqp.OSQP()
        solver.setup(self._P, q, A, lower, upper, **self._settings)
        self._solvers[k] = solver
        return solver, True

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance, warm-started from the previous solution with the same row count."""
        z0 = self.unconstrained_minimiser(q)
        if (C @ z0 <= d).all() and (z0 >= self.lo).all() and (z0 <= self.hi).all():
            return BackendOutcome(z0, "optimal")
        solver, fresh = self._solver(C, q, d)
        if not fresh:
            solver.update(q=q, u=np.concatenate([d, self.hi]), Ax=self._stacked_values(C))
        result = solver.solve(raise_error=False)
        status = result.info.status_val
        if status == _SOLVED:
            return BackendOutcome(np.asarray(result.x, dtype=float), "optimal")
        if status in _INFEASIBLE:
            return BackendOutcome(None, "infeasible", f"OSQP: {result.info.status}")
        return BackendOutcome(None, "fault", f"OSQP: {result.info.status}")
