"""cvxpy as the general modelling path: one parametrised (DPP) problem per row count."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from .base import BackendOutcome, QPBackend

_TIGHT = {
    "CLARABEL": dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, tol_ktratio=1e-8),
    "OSQP": dict(eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=20000),
}


class CvxpyBackend(QPBackend):
    """The standard-form QP as a cvxpy problem built once per row count, only parameters change.

    The quadratic term uses a fixed factor ``L`` with ``P = L L^T`` (a constant), so the problem is
    DPP and cvxpy compiles it once; ``q``, ``C`` and ``d`` are parameters.
    """

    name = "cvxpy"

    def __init__(
        self, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, solver: str = "CLARABEL"
    ) -> None:
        super().__init__(P, lo, hi)
        if solver not in _TIGHT:
            raise ValueError(f"cvxpy_solver must be one of {sorted(_TIGHT)}, got {solver!r}")
        self._solver_name = solver
        self._factor_T = np.linalg.cholesky(P).T
        self._problems: dict[int, tuple[cp.Problem, cp.Variable, cp.Parameter, ...]] = {}

    def _problem(self, k: int) -> tuple:
        entry = self._problems.get(k)
        if entry is None:
            z = cp.Variable(self.n)
            q = cp.Parameter(self.n)
            C = cp.Parameter((k, self.n))
            d = cp.Parameter(k)
            constraints = [C @ z <= d]
            finite_lo, finite_hi = np.isfinite(self.lo), np.isfinite(self.hi)
            if finite_lo.any():
                constraints.append(z[finite_lo] >= self.lo[finite_lo])
            if finite_hi.any():
                constraints.append(z[finite_hi] <= self.hi[finite_hi])
            objective = cp.Minimize(0.5 * cp.sum_squares(self._factor_T @ z) + q @ z)
            problem = cp.Problem(objective, constraints)
            entry = self._problems[k] = (problem, z, q, C, d)
        return entry

    def _polished(self, q: np.ndarray, C: np.ndarray, d: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The interior-point answer refined to the exact minimiser.

        An interior-point solver stops a little inside the active constraints (about 1e-6 in z
        along flat directions, even at tight tolerances). Starting from the rows and bounds
        within 1e-6 of active, a primal active-set refinement solves the working set's KKT
        system, adds the most violated constraint or drops the most negative multiplier, and
        stops at a KKT point: feasible to 1e-9 with non-negative multipliers, the exact
        minimiser. If it does not get there (degenerate sets), the interior-point answer stays.
        """
        eye = np.eye(self.n)
        up, lo = np.isfinite(self.hi), np.isfinite(self.lo)
        G = np.vstack([C, eye[up], -eye[lo]])
        h = np.concatenate([d, self.hi[up], -self.lo[lo]])
        scale = np.maximum(1.0, np.abs(h))
        working = set(np.flatnonzero(h - G @ z < 1e-6 * scale).tolist())
        for _ in range(2 * h.size + 2):
            rows = sorted(working)
            if len(rows) > self.n:
                return z
            A = G[rows]
            kkt = np.block([[self.P, A.T], [A, np.zeros((len(rows), len(rows)))]])
            try:
                solution = np.linalg.solve(kkt, np.concatenate([-q, h[rows]]))
            except np.linalg.LinAlgError:
                return z
            x, multipliers = solution[: self.n], solution[self.n :]
            slack = (h - G @ x) / scale
            worst = int(np.argmin(slack)) if slack.size else -1
            if slack.size and slack[worst] < -1e-9:
                working.add(worst)
            elif rows and multipliers.min() < -1e-12:
                working.discard(rows[int(np.argmin(multipliers))])
            else:
                return x
        return z

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance; rows with ``d = +inf`` are given a large finite bound instead."""
        problem, z, q_par, C_par, d_par = self._problem(C.shape[0])
        q_par.value = q
        C_par.value = C
        d_par.value = np.minimum(d, 1e20)
        try:
            problem.solve(solver=self._solver_name, warm_start=True, **_TIGHT[self._solver_name])
        except cp.error.SolverError as exc:
            return BackendOutcome(None, "fault", f"cvxpy/{self._solver_name}: {exc}")
        if problem.status == cp.OPTIMAL:
            return BackendOutcome(
                self._polished(q, C, d, np.asarray(z.value, dtype=float)), "optimal"
            )
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return BackendOutcome(None, "infeasible", f"cvxpy/{self._solver_name}: infeasible")
        return BackendOutcome(None, "fault", f"cvxpy/{self._solver_name}: {problem.status}")
