"""The compiled small-QP kernel behind the standard backend interface."""

from __future__ import annotations

import numpy as np

from verifiers.qp.kernel import (
    KERNEL_INFEASIBLE,
    KERNEL_NONFINITE,
    KERNEL_TOO_LARGE,
    filter_hard_function,
)

from .base import BackendOutcome, QPBackend


class SmallQPBackend(QPBackend):
    """Goldfarb–Idnani dual active set in C (see :mod:`verifiers.qp.kernel`); exact.

    ``P = 2 H`` gives the metric; the nominal input is the unconstrained minimiser ``-P^{-1} q``.
    Problems beyond the kernel's size are ``not_applicable`` (the caller falls back to DAQP).
    """

    name = "smallqp"

    def __init__(self, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float = 1e-8) -> None:
        kernel = filter_hard_function()
        if kernel is None:
            raise ImportError(
                "the compiled small-QP kernel was not built (no C compiler at install time); "
                "reinstall with a compiler, or use backend='daqp'"
            )
        super().__init__(P, lo, hi)
        self._kernel = kernel
        self._R = np.ascontiguousarray(np.linalg.inv(np.linalg.cholesky(0.5 * P)).T)
        self._lo = np.ascontiguousarray(lo, dtype=float)
        self._hi = np.ascontiguousarray(hi, dtype=float)
        self._tol = tol

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance with the compiled kernel."""
        u_nom = np.ascontiguousarray(self.unconstrained_minimiser(q))
        u = np.empty(self.n)
        margins = np.empty(C.shape[0])
        code = self._kernel(
            self._R,
            self._lo,
            self._hi,
            u_nom,
            np.ascontiguousarray(C, dtype=float),
            np.ascontiguousarray(d, dtype=float),
            u,
            margins,
            self._tol,
        )
        if code >= 0:
            return BackendOutcome(u, "optimal")
        if code == KERNEL_INFEASIBLE:
            return BackendOutcome(
                None, "infeasible", "smallqp: the rows and bounds are inconsistent"
            )
        if code == KERNEL_TOO_LARGE:
            return BackendOutcome(None, "not_applicable", "smallqp: problem larger than the kernel")
        if code == KERNEL_NONFINITE:
            return BackendOutcome(None, "fault", "smallqp: non-finite input")
        return BackendOutcome(None, "fault", "smallqp: numerical failure (singular active set)")
