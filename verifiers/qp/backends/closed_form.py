"""Closed-form solution for a single row: the weighted projection onto one half-space."""

from __future__ import annotations

import numpy as np

from .base import BackendOutcome, QPBackend


class ClosedFormBackend(QPBackend):
    """Exact for one row whose projected point lies inside the box.

    With ``z0 = -P^{-1} q`` (the unconstrained minimiser) and the row ``c·z <= d``, the minimiser
    is ``z0`` when ``c·z0 <= d`` and otherwise ``z0 - (c·z0 - d) / (c P^{-1} c) P^{-1} c``. If that
    point leaves the box, the box is active and the answer is ``not_applicable``; the auto
    dispatcher then asks the active-set backend.
    """

    name = "closed_form"

    def solve(self, q: np.ndarray, C: np.ndarray, d: np.ndarray) -> BackendOutcome:
        """Solve when ``C`` has one row (or none); otherwise ``not_applicable``."""
        if C.shape[0] > 1:
            return BackendOutcome(None, "not_applicable", "closed form handles one row only")
        z = self.unconstrained_minimiser(q)
        if C.shape[0] == 1:
            c = C[0]
            excess = c @ z - d[0]
            if excess > 0:
                direction = self._P_inv @ c
                curvature = c @ direction
                if curvature <= 0:
                    return BackendOutcome(None, "infeasible", "row 0 has a zero gradient and b < 0")
                z = z - (excess / curvature) * direction
        if (z < self.lo).any() or (z > self.hi).any():
            return BackendOutcome(None, "not_applicable", "an input bound is active")
        return BackendOutcome(z, "optimal")
