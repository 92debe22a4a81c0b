"""The interface every small-QP backend implements.

Every backend solves the standard form

    min  1/2 z^T P z + q^T z    subject to    C z <= d,    lo <= z <= hi

where ``P`` and the box are fixed when the backend is built and ``q``, ``C``, ``d`` change every
call (the number of rows ``k`` may change between calls).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

import numpy as np

OutcomeStatus = Literal["optimal", "infeasible", "fault", "not_applicable"]


@dataclass(slots=True)
class BackendOutcome:
    """A backend's answer: the minimiser ``z`` (``None`` unless optimal), a status and a message.

    ``not_applicable`` means the backend cannot answer this instance exactly (the closed form with
    an active box bound) and the caller must ask another backend.
    """

    z: np.ndarray | None
    status: OutcomeStatus
    message: str = ""


class QPBackend(ABC):
    """A solver for the standard-form QP above, with ``P`` and the box fixed at construction."""

    name: str = "abstract"

    def __init__(self, P: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        self.P = P
        self.lo = lo
        self.hi = hi
        self.n = P.shape[0]
        self._P_inv: np.ndarray | None = None

    def unconstrained_minimiser(self, q: np.ndarray) -> np.ndarray:
        """``-P^{-1} q``, the minimiser without rows or bounds."""
        if self._P_inv is None:
            self._P_inv = np.linalg.inv(self.P)
        return -(self._P_inv @ q)

    @abstractmethod
    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve one instance; ``C`` has shape ``(k, n)``, ``d`` shape ``(k,)``."""
