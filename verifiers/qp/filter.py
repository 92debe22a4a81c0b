"""The CBF-QP filter: the minimal correction of a nominal input that satisfies every row.

    min_u (u - u_nom)^T H (u - u_nom)   s.t.   A u <= b,   lower <= u <= upper

Rows usually come from barrier functions (see :mod:`verifiers.barriers`) but any linear row may be
added. The backend ``auto`` chooses, per call, the fastest answer that is exact:

1. ``u_nom`` itself when it already satisfies every row and bound (then it is the minimiser and it
   is returned unchanged, bit for bit);
2. the closed form when there is a single row and the projection stays inside the box;
3. DAQP, a dual active-set solver, otherwise.

The filter never returns ``u_nom`` as a fallback: an infeasible problem (hard mode) or a solver
fault gives a result without an action, and the caller's safety controller must act.
"""

from __future__ import annotations

import time

import numpy as np

from .backends import QPBackend, make_backend
from .config import FilterConfig
from .result import FilterResult, FilterStatus

_perf_counter = time.perf_counter


class CBFQPFilter:
    """Solves the CBF-QP for a fixed configuration; see :class:`FilterConfig`.

    Example:
        >>> qp = CBFQPFilter(FilterConfig(n_inputs=2, lower=-1.0, upper=1.0))
        >>> r = qp.solve(np.array([0.9, 0.0]), A=np.array([[1.0, 0.0]]), b=np.array([0.5]))
        >>> r.status.value, r.action.round(6).tolist()
        ('optimal', [0.5, 0.0])
    """

    def __init__(self, config: FilterConfig) -> None:
        self.config = config
        self.m = config.n_inputs
        self._H = config.H
        self._two_H = 2.0 * config.H
        self._lb = config.lower_bounds
        self._ub = config.upper_bounds
        self._soft = config.mode == "soft"
        self._backends: dict[tuple[str, int], QPBackend] = {}

    def _backend(self, name: str, k: int) -> QPBackend:
        key = (name, k if self._soft else 0)
        backend = self._backends.get(key)
        if backend is None:
            if self._soft:
                P = np.zeros((self.m + k, self.m + k))
                P[: self.m, : self.m] = self._two_H
                P[self.m :, self.m :] = 2.0 * self.config.slack_quadratic * np.eye(k)
                lo = np.concatenate([self._lb, np.zeros(k)])
                hi = np.concatenate([self._ub, np.full(k, np.inf)])
            else:
                P, lo, hi = self._two_H, self._lb, self._ub
            backend = make_backend(name, P, lo, hi, cvxpy_solver=self.config.cvxpy_solver)
            self._backends[key] = backend
        return backend

    def _check_shapes(self, u_nom: np.ndarray, A: np.ndarray, b: np.ndarray) -> None:
        m = self.m
        if u_nom.shape != (m,):
            raise ValueError(f"u_nom must have shape ({m},), got {u_nom.shape}")
        if A.ndim != 2 or A.shape[1] != m:
            raise ValueError(f"A must have shape (k, {m}), got {A.shape}")
        if b.shape != (A.shape[0],):
            raise ValueError(f"b must have shape ({A.shape[0]},) to match A, got {b.shape}")

    def _fault(self, start: float, message: str, status: FilterStatus = FilterStatus.FAULT):
        return FilterResult.failure(status, message, _perf_counter() - start)

    def solve(
        self,
        u_nom: np.ndarray,
        A: np.ndarray | None = None,
        b: np.ndarray | None = None,
    ) -> FilterResult:
        """Filter ``u_nom`` (shape ``(m,)``) through the rows ``A u <= b`` (``(k, m)``, ``(k,)``).

        Raises:
            ValueError: on wrong shapes (misuse). NaN/inf values are runtime faults instead: they
                give a FAULT result with no action.
        """
        start = _perf_counter()
        u_nom = np.asarray(u_nom, dtype=float)
        if A is None:
            A = np.zeros((0, self.m))
            b = np.zeros(0)
        else:
            A = np.asarray(A, dtype=float)
            b = np.asarray(b, dtype=float)
        self._check_shapes(u_nom, A, b)
        if not (np.isfinite(u_nom).all() and np.isfinite(A).all()):
            return self._fault(start, "u_nom or A contains NaN or inf")
        if np.isnan(b).any():
            return self._fault(start, "b contains NaN")
        if (b == -np.inf).any():
            i = int(np.argmax(b == -np.inf))
            if self._soft:
                return self._fault(start, f"row {i} has b = -inf and can never hold")
            return self._fault(start, f"row {i} has b = -inf", FilterStatus.INFEASIBLE)

        name = self.config.backend
        if name == "auto":
            margins = b - A @ u_nom
            if (margins >= 0).all() and (u_nom >= self._lb).all() and (u_nom <= self._ub).all():
                return self._finish(start, u_nom, A, b, "unchanged", margins)
            name = "closed_form" if (A.shape[0] == 1 and not self._soft) else "daqp"
        return self._solve_with(start, name, u_nom, A, b)

    def _solve_with(
        self, start: float, name: str, u_nom: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> FilterResult:
        k = A.shape[0]
        q = -(self._two_H @ u_nom)
        if self._soft:
            q = np.concatenate([q, np.full(k, self.config.slack_linear)])
            C = np.hstack([A, -np.eye(k)])
        else:
            C = A
        try:
            outcome = self._backend(name, k).solve(q, C, b)
        except Exception as exc:  # a solver must never crash the control loop
            return self._fault(start, f"{name} raised {type(exc).__name__}: {exc}")
        if outcome.status == "not_applicable":
            return self._solve_with(start, "daqp", u_nom, A, b)
        if outcome.status == "infeasible":
            return self._fault(start, outcome.message, FilterStatus.INFEASIBLE)
        if outcome.status != "optimal":
            return self._fault(start, outcome.message)
        u = outcome.z[: self.m]
        if not np.isfinite(u).all():
            return self._fault(start, f"{name} returned a non-finite action")
        return self._finish(start, np.clip(u, self._lb, self._ub), A, b, name)

    def _finish(
        self,
        start: float,
        u: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        backend: str,
        margins: np.ndarray | None = None,
    ) -> FilterResult:
        if margins is None:
            margins = b - A @ u
        tolerance = self.config.feasibility_tolerance * np.maximum(1.0, np.abs(b))
        violated = margins < -tolerance
        slack = np.where(violated, -margins, 0.0)
        if violated.any():
            if not self._soft:
                i = int(np.argmax(violated))
                return self._fault(
                    start, f"{backend} returned an action violating row {i} by {-margins[i]:.3g}"
                )
            status = FilterStatus.RELAXED
        else:
            status = FilterStatus.OPTIMAL
        active = margins <= self.config.active_tolerance
        return FilterResult(
            u, status, slack, active, margins, None, _perf_counter() - start, backend
        )
