"""Declarative configuration of the CBF-QP filter, validated once when it is built."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

FilterMode = Literal["hard", "soft"]
BACKEND_NAMES = ("auto", "smallqp", "closed_form", "daqp", "quadprog", "osqp", "cvxpy")


def _as_vector(name: str, value: object, size: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(size, default, dtype=float)
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},) or be a scalar, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN; use -inf/+inf for an absent bound")
    return arr


@dataclass(frozen=True)
class FilterConfig:
    """Configuration of a CBF-QP filter for ``m`` inputs.

    The filter solves ``min (u - u_nom)^T H (u - u_nom)`` subject to the rows ``A u <= b`` and the
    box ``lower <= u <= upper``. In ``soft`` mode every row gets a slack ``s_i >= 0``
    (``A u - s <= b``) and the cost gains ``slack_linear * s_i + slack_quadratic * s_i**2``; the
    linear (exact) penalty makes the slack zero whenever the hard problem is feasible and its row
    multiplier is below ``slack_linear``. Box bounds always stay hard (they are actuator limits).

    Attributes:
        n_inputs: m, the input dimension.
        weight: H, symmetric positive definite ``(m, m)``; a scalar or ``(m,)`` gives a diagonal.
        lower, upper: input bounds, in the input's units; ``-inf``/``inf`` for none.
        mode: ``"hard"`` (infeasible is reported, no action) or ``"soft"`` (slack; never
            infeasible).
        slack_linear, slack_quadratic: soft-mode penalties per unit of slack and per unit squared.
        backend: ``"auto"`` picks the fastest exact backend for each call (see
            :mod:`verifiers.qp.filter`); or one of ``smallqp``, ``closed_form``, ``daqp``,
            ``quadprog``, ``osqp``, ``cvxpy``.
        cvxpy_solver: conic/QP solver used by the cvxpy backend (``CLARABEL`` or ``OSQP``).
        feasibility_tolerance: the primal feasibility tolerance, relative (dimensionless): a
            returned action must satisfy every row to :meth:`row_tolerances` (``tol *
            max(1, |b_i|)``, in the row's units); otherwise the call is a FAULT.
        active_tolerance: a row with margin below this is reported as active.
    """

    n_inputs: int
    weight: np.ndarray | float | None = None
    lower: np.ndarray | float | None = None
    upper: np.ndarray | float | None = None
    mode: FilterMode = "hard"
    slack_linear: float = 1e4
    slack_quadratic: float = 1.0
    backend: str = "auto"
    cvxpy_solver: str = "CLARABEL"
    feasibility_tolerance: float = 1e-8
    active_tolerance: float = 1e-7
    _validated: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = self.n_inputs
        if not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"n_inputs must be a positive integer, got {m!r}")
        weight = self.weight
        if weight is None:
            H = np.eye(m)
        else:
            H = np.array(weight, dtype=float)
            if H.ndim == 0:
                H = float(H) * np.eye(m)
            elif H.shape == (m,):
                H = np.diag(H)
        if H.shape != (m, m):
            raise ValueError(f"weight must be a scalar, shape ({m},) or ({m}, {m}); got {H.shape}")
        if not np.isfinite(H).all() or not np.allclose(H, H.T, rtol=1e-10, atol=1e-12):
            raise ValueError("weight H must be finite and symmetric")
        eig = np.linalg.eigvalsh(H)
        if eig[0] <= 1e-12 * max(1.0, eig[-1]):
            raise ValueError(
                f"weight H must be positive definite; its smallest eigenvalue is {eig[0]:.3g}. "
                "Add a small multiple of the identity."
            )
        lower = _as_vector("lower", self.lower, m, -np.inf)
        upper = _as_vector("upper", self.upper, m, np.inf)
        if (lower > upper).any():
            i = int(np.argmax(lower > upper))
            raise ValueError(f"lower[{i}] = {lower[i]} exceeds upper[{i}] = {upper[i]}")
        if self.mode not in ("hard", "soft"):
            raise ValueError(f"mode must be 'hard' or 'soft', got {self.mode!r}")
        if self.backend not in BACKEND_NAMES:
            raise ValueError(f"unknown backend {self.backend!r}; choose one of {BACKEND_NAMES}")
        if not (self.slack_linear >= 0 and self.slack_quadratic > 0):
            raise ValueError("slack_linear must be >= 0 and slack_quadratic > 0")
        if not (0 < self.feasibility_tolerance < 1e-3 and 0 < self.active_tolerance < 1e-2):
            raise ValueError(
                "feasibility_tolerance must be in (0, 1e-3), active_tolerance (0, 1e-2)"
            )
        self._validated.update(H=H, lower=lower, upper=upper)

    def row_tolerances(self, b: np.ndarray) -> np.ndarray:
        """Per row ``a_i·u <= b_i``, how far below zero its margin ``b_i - a_i·u`` may be and the
        row still count as satisfied: ``feasibility_tolerance * max(1, |b_i|)``, in the row's own
        units (absolute for rows of scale up to 1, relative to ``|b_i|`` above). Every margin
        of an OPTIMAL result is at least ``-row_tolerances(b)``: a margin in between is the
        solver's round-off, not a violation."""
        return self.feasibility_tolerance * np.maximum(1.0, np.abs(b))

    @property
    def H(self) -> np.ndarray:
        """The validated weight matrix, shape ``(m, m)``."""
        return self._validated["H"]

    @property
    def lower_bounds(self) -> np.ndarray:
        """The validated lower input bounds, shape ``(m,)`` (``-inf`` where absent)."""
        return self._validated["lower"]

    @property
    def upper_bounds(self) -> np.ndarray:
        """The validated upper input bounds, shape ``(m,)`` (``inf`` where absent)."""
        return self._validated["upper"]
