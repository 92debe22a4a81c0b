"""The barrier-certificate benchmark problems shipped with the library (FOSSIL's and
PRoTECT's): autonomous systems ``x' = f(x)`` with a domain, an initial set and an unsafe set.

A certificate ``B`` proves that no trajectory from the initial set reaches the unsafe set while
it stays in the domain, with this library's sign convention: ``B >= 0`` on the initial set
(safe), ``B < 0`` on the unsafe set, and ``B`` cannot decrease through zero along ``f``. FOSSIL
and others use the opposite sign; negate their barriers when comparing.

``field`` is ``f`` written as text (:class:`~verifiers.expressions.VectorField`): it evaluates
on a batch of points ``(N, n) -> (N, n)``, bounds itself soundly on boxes (what the bound
propagation needs), and ``polynomial_field`` gives it as polynomials where it is polynomial
(what sum-of-squares methods need), else None.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .expressions import VectorField
from .polynomial import Polynomial
from .sets import Ball, Box, PolynomialSet, StateSet


@dataclass(frozen=True)
class BarrierProblem:
    """One benchmark problem (see the module docstring).

    Attributes:
        name: its name in :data:`PROBLEMS`.
        domain: the box the certificate's conditions must hold on.
        initial, unsafe: the sets inside the domain.
        field: ``f`` as text, evaluated on points ``(N, n) -> (N, n)``, on boxes (sound
            bounds) and as polynomials where it is polynomial.
        inputs: for a control-affine system ``x' = f(x) + sum_j g_j(x) u_j``, the columns
            ``g_j`` (each a field of ``n`` expressions); empty for an autonomous system.
        input_box: the inputs' box ``u in [low, high]`` (required with ``inputs``).
    """

    name: str
    domain: Box
    initial: StateSet
    unsafe: StateSet
    field: VectorField
    inputs: tuple[VectorField, ...] = ()
    input_box: Box | None = None

    def __post_init__(self) -> None:
        dims = {self.domain.dim, self.initial.dim, self.unsafe.dim, self.field.dim}
        dims |= {g.dim for g in self.inputs}
        if bool(self.inputs) != (self.input_box is not None) or (
            self.input_box is not None and self.input_box.dim != len(self.inputs)
        ):
            raise ValueError(f"problem {self.name!r}: give one input column per coordinate "
                             "of input_box, or neither")  # fmt: skip
        if len(dims) != 1:
            raise ValueError(f"problem {self.name!r}: the domain, sets and field must share "
                             f"one dimension, got {sorted(dims)}")  # fmt: skip

    @property
    def dim(self) -> int:
        """The state dimension."""
        return self.domain.dim

    def lie_derivative(self, gradient: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``grad B . f`` at points ``(N, n)``, plus for a control-affine system the best
        input's ``sum_j max(u_j grad B . g_j)`` over the input box (in closed form: each
        input at the end of its interval that helps): ``(N,)``."""
        value = np.einsum("ij,ij->i", gradient, self.field(x))
        if self.input_box is not None:
            for g, lo, hi in zip(self.inputs, self.input_box.low, self.input_box.high,
                                 strict=True):  # fmt: skip
                along = np.einsum("ij,ij->i", gradient, g(x))
                value = value + np.maximum(lo * along, hi * along)
        return value

    def rate(self, state: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
        """``x' = f(x) + sum_j g_j(x) u_j`` at one state ``(n,)`` (no action: the drift)."""
        x = np.asarray(state, dtype=float).reshape(1, -1)
        value = self.field(x)[0]
        if action is not None and self.inputs:
            u = np.asarray(action, dtype=float).reshape(-1)
            value = value + sum(g(x)[0] * u_j for g, u_j in zip(self.inputs, u, strict=True))
        return value

    def step(
        self, state: np.ndarray, action: np.ndarray | None, dt: float, substeps: int = 4
    ) -> np.ndarray:
        """The state after ``dt`` seconds with ``action`` held, by ``substeps`` RK4 steps."""
        h = dt / substeps
        x = np.asarray(state, dtype=float)
        for _ in range(substeps):
            k1 = self.rate(x, action)
            k2 = self.rate(x + 0.5 * h * k1, action)
            k3 = self.rate(x + 0.5 * h * k2, action)
            k4 = self.rate(x + h * k3, action)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    @cached_property
    def polynomial_field(self) -> tuple[Polynomial, ...] | None:
        """``f`` as one polynomial per coordinate, or None where it is not polynomial."""
        return self.field.polynomials()


def _variables(n: int) -> list[Polynomial]:
    return [Polynomial.variable(i, n) for i in range(n)]


def _darboux() -> BarrierProblem:
    x, y = _variables(2)
    return BarrierProblem(
        "barr_1",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Box([0.0, 1.0], [1.0, 2.0]),
        PolynomialSet(-(x + y**2)),  # x + y^2 <= 0
        VectorField.parse(["y + 2*x*y", "-x + 2*x**2 - y**2"], "xy"),
    )


def _barr_2() -> BarrierProblem:
    return BarrierProblem(
        "barr_2",
        Box([-2.0, -2.0], [2.0, 2.0]),
        Ball([-0.5, 0.5], 0.4),
        Ball([0.7, -0.7], 0.3),
        VectorField.parse(["exp(-x) + y - 1", "-sin(x)**2"], "xy"),
    )


def _prajna() -> BarrierProblem:
    return BarrierProblem(
        "barr_3",
        Box([-3.0, -2.0], [2.5, 1.0]),
        Ball([1.5, 0.0], 0.5),
        Ball([-1.0, -1.0], 0.4),
        VectorField.parse(["y", "-x - y + x**3 / 3"], "xy"),
    )


def _obstacle() -> BarrierProblem:
    x, y, _ = _variables(3)
    turn = "-sin(phi) + 3 * (x * sin(phi) + y * cos(phi)) / (0.5 + x**2 + y**2)"
    return BarrierProblem(
        "barr_4",
        Box([-2.0, -2.0, -1.57], [2.0, 2.0, 1.57]),
        Box([-0.1, -2.0, -0.52], [0.1, -1.8, 0.52]),
        # x^2 + y^2 <= 0.04, within its bounding box (so that it samples efficiently)
        PolynomialSet(0.04 - x**2 - y**2) & Box([-0.2, -0.2, -1.57], [0.2, 0.2, 1.57]),
        VectorField.parse(["sin(phi)", "cos(phi)", turn], ["x", "y", "phi"]),
    )


def _jet_engine() -> BarrierProblem:
    return BarrierProblem(
        "jet_engine",
        Box([0.1, 0.1], [1.0, 1.0]),
        Box([0.1, 0.1], [0.5, 0.5]),
        Box([0.7, 0.7], [1.0, 1.0]),
        VectorField.parse(["-y - 1.5*x**2 - 0.5*x**3", "x"], "xy"),
    )


def _high_order(coefficients: tuple[float, ...]) -> BarrierProblem:
    """The chain ``x_i' = x_(i+1)``, ``x_(n-1)' = -sum_k a_k x_k`` (``coefficients`` from
    ``x_0`` up)."""
    n = len(coefficients)
    names = [f"x{i}" for i in range(n)]
    last = " ".join(f"- {a:g} * x{k}" for k, a in enumerate(coefficients))
    return BarrierProblem(
        f"hi_ord_{n}",
        Box(np.full(n, -2.2), np.full(n, 2.2)),
        Box(np.full(n, 0.9), np.full(n, 1.1)),
        Box(np.full(n, -2.2), np.full(n, -1.8)),
        VectorField.parse([*names[1:], last], names),
    )


def _unicycle_obstacle() -> BarrierProblem:
    """barr_4's vehicle with its turn rate as the input, ``|u| <= 2`` rad/s: the control
    barrier a shield can use (the rest as barr_4)."""
    obstacle = _obstacle()
    return BarrierProblem(
        "unicycle_obstacle",
        obstacle.domain,
        obstacle.initial,
        obstacle.unsafe,
        VectorField.parse(["sin(phi)", "cos(phi)", "0"], ["x", "y", "phi"]),
        (VectorField.parse(["0", "0", "1"], ["x", "y", "phi"]),),
        Box([-2.0], [2.0]),
    )


PROBLEMS: dict[str, Callable[[], BarrierProblem]] = {
    "barr_1": _darboux,
    "barr_2": _barr_2,
    "barr_3": _prajna,
    "barr_4": _obstacle,
    "unicycle_obstacle": _unicycle_obstacle,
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
