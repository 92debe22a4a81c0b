"""The barrier-certificate benchmark problems shipped with the library (FOSSIL's and
PRoTECT's): autonomous systems ``x' = f(x)`` with a domain, an initial set and an unsafe set.

A certificate ``B`` proves that no trajectory from the initial set reaches the unsafe set while
it stays in the domain, with this library's sign convention: ``B >= 0`` on the initial set
(safe), ``B < 0`` on the unsafe set, and ``B`` cannot decrease through zero along ``f``. FOSSIL
and others use the opposite sign; negate their barriers when comparing.

``field`` evaluates ``f`` on a batch of points ``(N, n) -> (N, n)``; ``polynomial_field`` gives
``f`` as polynomials where it is polynomial (what sum-of-squares methods need), else None.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .polynomial import Polynomial
from .sets import Ball, Box, PolynomialSet, StateSet


@dataclass(frozen=True)
class BarrierProblem:
    """One benchmark problem (see the module docstring).

    Attributes:
        name: its name in :data:`PROBLEMS`.
        domain: the box the certificate's conditions must hold on.
        initial, unsafe: the sets inside the domain.
        field: ``f``, vectorised: ``(N, n) -> (N, n)``.
        polynomial_field: ``f`` as one polynomial per coordinate, or None.
    """

    name: str
    domain: Box
    initial: StateSet
    unsafe: StateSet
    field: Callable[[np.ndarray], np.ndarray]
    polynomial_field: tuple[Polynomial, ...] | None = None

    @property
    def dim(self) -> int:
        """The state dimension."""
        return self.domain.dim


def _polynomial_problem(
    name: str, domain: Box, initial: StateSet, unsafe: StateSet, field: tuple[Polynomial, ...]
) -> BarrierProblem:
    """A problem whose field is polynomial: evaluated from its polynomials."""

    def evaluate(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1, domain.dim)
        return np.stack([f(x) for f in field], axis=1)

    return BarrierProblem(name, domain, initial, unsafe, evaluate, field)


def _variables(n: int) -> list[Polynomial]:
    return [Polynomial.variable(i, n) for i in range(n)]


def _darboux() -> BarrierProblem:
    x, y = _variables(2)
    return _polynomial_problem(
        "barr_1",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Box([0.0, 1.0], [1.0, 2.0]),
        PolynomialSet(-(x + y**2)),  # x + y^2 <= 0
        (y + 2 * x * y, -x + 2 * x**2 - y**2),
    )


def _barr_2() -> BarrierProblem:
    def field(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        return np.stack([np.exp(-x[:, 0]) + x[:, 1] - 1.0, -(np.sin(x[:, 0]) ** 2)], axis=1)

    return BarrierProblem(
        "barr_2",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Ball([-0.5, 0.5], 0.4),
        Ball([0.7, -0.7], 0.3),
        field,
    )


def _prajna() -> BarrierProblem:
    x, y = _variables(2)
    return _polynomial_problem(
        "barr_3",
        Box([-3.0, -2.0], [2.5, 1.0]),
        Ball([1.5, 0.0], 0.5),
        Ball([-1.0, -1.0], 0.4),
        (y, -x - y + x**3 * (1.0 / 3.0)),
    )


def _obstacle() -> BarrierProblem:
    def field(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1, 3)
        x, y, phi = s[:, 0], s[:, 1], s[:, 2]
        sin, cos = np.sin(phi), np.cos(phi)
        turn = -sin + 3.0 * (x * sin + y * cos) / (0.5 + x**2 + y**2)
        return np.stack([sin, cos, turn], axis=1)

    x, y, _ = _variables(3)
    return BarrierProblem(
        "barr_4",
        Box([-2.0, -2.0, -1.57], [2.0, 2.0, 1.57]),
        Box([-0.1, -2.0, -0.52], [0.1, -1.8, 0.52]),
        # x^2 + y^2 <= 0.04, within its bounding box (so that it samples efficiently)
        PolynomialSet(0.04 - x**2 - y**2) & Box([-0.2, -0.2, -1.57], [0.2, 0.2, 1.57]),
        field,
    )


def _jet_engine() -> BarrierProblem:
    x, y = _variables(2)
    return _polynomial_problem(
        "jet_engine",
        Box([0.1, 0.1], [1.0, 1.0]),
        Box([0.1, 0.1], [0.5, 0.5]),
        Box([0.7, 0.7], [1.0, 1.0]),
        (-y - 1.5 * x**2 - 0.5 * x**3, x),
    )


def _high_order(coefficients: tuple[float, ...]) -> BarrierProblem:
    """The chain ``x_i' = x_(i+1)``, ``x_(n-1)' = -sum_k a_k x_k`` (``coefficients`` from
    ``x_0`` up)."""
    n = len(coefficients)
    xs = _variables(n)
    last = sum((-a * xs[k] for k, a in enumerate(coefficients)), Polynomial.constant(0.0, n))
    return _polynomial_problem(
        f"hi_ord_{n}",
        Box(np.full(n, -2.2), np.full(n, 2.2)),
        Box(np.full(n, 0.9), np.full(n, 1.1)),
        Box(np.full(n, -2.2), np.full(n, -1.8)),
        (*xs[1:], last),
    )


PROBLEMS: dict[str, Callable[[], BarrierProblem]] = {
    "barr_1": _darboux,
    "barr_2": _barr_2,
    "barr_3": _prajna,
    "barr_4": _obstacle,
    "jet_engine": _jet_engine,
    "hi_ord_4": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0)),
    "hi_ord_6": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0, 2273.0, 800.0)),
    "hi_ord_8": lambda: _high_order((576.0, 2400.0, 4180.0, 3980.0, 2273.0, 800.0, 170.0, 20.0)),
}


def problem(name: str) -> BarrierProblem:
    """The shipped problem ``name``; ``ValueError`` listing the names otherwise."""
    if name not in PROBLEMS:
        raise ValueError(f"unknown problem {name!r}; problems: {sorted(PROBLEMS)}")
    return PROBLEMS[name]()
