"""Small-QP backends behind one interface (:class:`QPBackend`)."""

from __future__ import annotations

import numpy as np

from .base import BackendOutcome, QPBackend
from .closed_form import ClosedFormBackend
from .cvxpy_backend import CvxpyBackend
from .daqp_backend import DaqpBackend
from .osqp_backend import OsqpBackend
from .quadprog_backend import QuadprogBackend
from .smallqp_backend import SmallQPBackend

__all__ = [
    "BackendOutcome",
    "ClosedFormBackend",
    "CvxpyBackend",
    "DaqpBackend",
    "OsqpBackend",
    "QPBackend",
    "QuadprogBackend",
    "SmallQPBackend",
    "make_backend",
]


def make_backend(
    name: str,
    P: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    cvxpy_solver: str = "CLARABEL",
    feasibility_tolerance: float = 1e-8,
) -> QPBackend:
    """Build the backend called ``name`` for the fixed cost matrix ``P`` and box ``[lo, hi]``."""
    if name == "cvxpy":
        return CvxpyBackend(P, lo, hi, solver=cvxpy_solver)
    if name == "smallqp":
        return SmallQPBackend(P, lo, hi, tol=feasibility_tolerance)
    classes = {
        "closed_form": ClosedFormBackend,
        "daqp": DaqpBackend,
        "osqp": OsqpBackend,
        "quadprog": QuadprogBackend,
    }
    if name not in classes:
        known = sorted([*classes, "cvxpy", "smallqp"])
        raise ValueError(f"unknown backend {name!r}; choose one of {known}")
    return classes[name](P, lo, hi)
