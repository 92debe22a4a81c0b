"""The CBF-QP filter: the minimal correction of a nominal input that satisfies every row.

    min_u (u - u_nom)^T H (u - u_nom)   s.t.   A u <= b,   lower <= u <= upper

Rows usually come from barrier functions (see :mod:`verifiers.cbf.barriers`) but any linear row may
be added. The backend ``auto`` chooses, per call, the fastest answer that is exact:

1. ``u_nom`` itself when it already satisfies every row and bound (then it is the minimiser and it
   is returned unchanged, bit for bit);
2. the compiled small-QP kernel (:mod:`verifiers.qp.kernel`, a Goldfarb–Idnani dual active set
   in C) where it was built and the problem fits it: called directly in hard mode (its answer is
   checked against every row; an infeasible verdict is confirmed by DAQP), and on the
   slack-augmented problem in soft mode;
3. otherwise the closed form when there is a single row and the projection stays inside the box,
   and DAQP, a dual active-set solver, for the rest.

The filter never returns ``u_nom`` as a fallback: an infeasible problem (hard mode) or a solver
fault gives a result without an action, and the caller's safety controller must act.
"""

from __future__ import annotations

import time
from math import isfinite

import numpy as np

from .backends import QPBackend, make_backend
from .config import FilterConfig
from .kernel import KERNEL_UNCHANGED, filter_hard_function
from .result import FilterResult, FilterStatus

_perf_counter = time.perf_counter
_MINUS_INF = float("-inf")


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
        self._two_H = 2.0 * config.H
        self._minus_two_H = -self._two_H
        self._lb = config.lower_bounds
        self._ub = config.upper_bounds
        self._soft = config.mode == "soft"
        self._has_bounds = bool(np.isfinite(self._lb).any() or np.isfinite(self._ub).any())
        self._tol = config.feasibility_tolerance
        self._active_tol = config.active_tolerance
        self._no_rows = (np.zeros((0, self.m)), np.zeros(0))
        self._zero_slack: dict[int, np.ndarray] = {}
        kernel = filter_hard_function()
        self._kernel_built = kernel is not None
        self._kernel = kernel if (kernel and config.backend == "auto" and not self._soft) else None
        self._R = np.ascontiguousarray(np.linalg.inv(np.linalg.cholesky(config.H)).T)
        self._backends: dict[tuple[str, int], QPBackend] = {}
        self._last_key: tuple[str, int] | None = None
        self._last_backend: QPBackend | None = None

    def _backend(self, name: str, k: int) -> QPBackend:
        key = (name, k if self._soft else 0)
        if key == self._last_key:
            return self._last_backend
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
            backend = make_backend(
                name, P, lo, hi, self.config.cvxpy_solver, self.config.feasibility_tolerance
            )
            self._backends[key] = backend
        self._last_key, self._last_backend = key, backend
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

        Rows with ``b = +inf`` never bind. Raises:
            ValueError: on wrong shapes (misuse). NaN/inf values are runtime faults instead: they
                give a FAULT result with no action.
        """
        start = _perf_counter()
        u_nom = np.asarray(u_nom, dtype=float)
        if A is None:
            A, b = self._no_rows
        else:
            A = np.asarray(A, dtype=float)
            b = np.asarray(b, dtype=float)
        if (
            u_nom.shape != (self.m,)
            or A.ndim != 2
            or A.shape[1] != self.m
            or b.shape != A.shape[:1]
        ):
            self._check_shapes(u_nom, A, b)
        if self._kernel is not None:
            result = self._solve_with_kernel(start, u_nom, A, b)
            if result is not None:
                return result
        row_values = A @ u_nom
        # a NaN or inf in u_nom or A always makes some row value NaN or inf (inf * 0 is NaN)
        if not isfinite(float(row_values.sum()) if b.size else float(u_nom.sum())):
            return self._fault(start, "u_nom or A contains NaN or inf")
        margins = b - row_values
        lowest = float(margins.min()) if b.size else 0.0
        if lowest != lowest or lowest == _MINUS_INF:  # NaN, or a row with b = -inf
            return self._fault_in_b(start, b)
        name = self.config.backend
        if name == "auto":
            if lowest >= 0 and (not self._has_bounds or self._inside_box(u_nom)):
                return self._finish(start, u_nom.copy(), A, b, "unchanged", margins)
            if self._kernel_built and self._soft:  # hard mode already had the kernel's answer
                name = "smallqp"
            else:
                name = "closed_form" if (A.shape[0] == 1 and not self._soft) else "daqp"
        return self._solve_with(start, name, u_nom, A, b)

    def _solve_with_kernel(
        self, start: float, u_nom: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> FilterResult | None:
        """The compiled fast path; None hands the call to the Python path (faults, infeasible)."""
        k = b.shape[0]
        u = np.empty(self.m)
        margins = np.empty(k)
        try:
            code = self._kernel(
                self._R,
                self._lb,
                self._ub,
                u_nom if u_nom.flags.c_contiguous else u_nom.copy(),
                A if A.flags.c_contiguous else np.ascontiguousarray(A),
                b if b.flags.c_contiguous else b.copy(),
                u,
                margins,
                self._tol,
            )
        except (ValueError, TypeError, BufferError):  # never crash the loop: Python path
            return None
        if code >= 0:
            return FilterResult(
                u,  # a copy of u_nom, bit for bit, when unchanged
                FilterStatus.OPTIMAL,
                self._zeros(k),
                margins,
                None,
                _perf_counter() - start,
                "unchanged" if code == KERNEL_UNCHANGED else "smallqp",
                "",
                self._active_tol,
            )
        # anything else goes to the Python path: bad numbers get their exact fault message, and
        # an infeasible verdict is confirmed by DAQP (on knife-edge sets, badly conditioned, the
        # kernel's rounding can call a barely feasible problem infeasible; rare, and then the
        # safety controller would have acted, but the verdict should not hang on rounding)
        return None

    def _inside_box(self, u: np.ndarray) -> bool:
        return bool((u >= self._lb).all() and (u <= self._ub).all())

    def _fault_in_b(self, start: float, b: np.ndarray) -> FilterResult:
        if np.isnan(b).any():
            return self._fault(start, "b contains NaN")
        i = int(np.argmax(b == -np.inf))
        if self._soft:
            return self._fault(start, f"row {i} has b = -inf and can never hold")
        return self._fault(start, f"row {i} has b = -inf", FilterStatus.INFEASIBLE)

    def _solve_with(
        self, start: float, name: str, u_nom: np.ndarray, A: np.ndarray, b: np.ndarray
    ) -> FilterResult:
        k = A.shape[0]
        q = self._minus_two_H @ u_nom
        if self._soft:
            q = np.concatenate([q, np.full(k, self.config.slack_linear)])
            C = np.hstack([A, -np.eye(k)])
        else:
            C = A
        try:
            outcome = self._backend(name, k).solve(q, C, b)
        except Exception as exc:  # a solver must never crash the control loop
            return self._fault(start, f"{name} raised {type(exc).__name__}: {exc}")
        if outcome.status == "not_applicable" or (name == "smallqp" and outcome.status == "fault"):
            return self._solve_with(start, "daqp", u_nom, A, b)
        if outcome.status == "infeasible":
            return self._fault(start, outcome.message, FilterStatus.INFEASIBLE)
        if outcome.status != "optimal":
            return self._fault(start, outcome.message)
        u = outcome.z[: self.m]
        if k == 0 and not isfinite(float(u.sum())):
            return self._fault(start, f"{name} returned a non-finite action")
        if self._has_bounds:  # solvers meet a bound to rounding; actuators want it exactly
            u = np.minimum(np.maximum(u, self._lb), self._ub)
        return self._finish(start, u, A, b, name)

    def _finish(
        self,
        start: float,
        u: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        backend: str,
        margins: np.ndarray | None = None,
    ) -> FilterResult:
        k = b.shape[0]
        if margins is None:
            margins = b - A @ u
        if k == 0 or float(margins.min()) >= -self._tol:
            status, slack = FilterStatus.OPTIMAL, self._zeros(k)
        elif np.isnan(margins).any():  # with k >= 1 a non-finite action shows up here
            return self._fault(start, f"{backend} returned a non-finite action")
        else:
            violated = margins < -self.config.row_tolerances(b)
            if not violated.any():
                status, slack = FilterStatus.OPTIMAL, self._zeros(k)
            elif self._soft:
                status, slack = FilterStatus.RELAXED, np.where(violated, -margins, 0.0)
            else:
                i = int(np.argmax(violated))
                return self._fault(
                    start, f"{backend} returned an action violating row {i} by {-margins[i]:.3g}"
                )
        return FilterResult(
            u, status, slack, margins, None, _perf_counter() - start, backend, "", self._active_tol
        )

    def _zeros(self, k: int) -> np.ndarray:
        zeros = self._zero_slack.get(k)
        if zeros is None:
            zeros = self._zero_slack[k] = np.zeros(k)
            zeros.setflags(write=False)
        return zeros
