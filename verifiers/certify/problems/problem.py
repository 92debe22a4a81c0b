"""A barrier-certificate problem: a system ``x' = f(x)`` (plus ``g(x) u`` with the input in a
box) with a domain, an initial set and an unsafe set.

A certificate ``B`` proves that no trajectory from the initial set reaches the unsafe set while
it stays in the domain, with this library's sign convention: ``B >= 0`` on the initial set
(safe), ``B < 0`` on the unsafe set, and ``B`` cannot decrease through zero along ``f``. FOSSIL
and others use the opposite sign; negate their barriers when comparing.

``field`` is ``f`` written as text (:class:`~verifiers.certify.algebra.expressions.VectorField`):
it evaluates on a batch of points ``(N, n) -> (N, n)``, bounds itself soundly on boxes (what the
bound propagation needs), and ``polynomial_field`` gives it as polynomials where it is
polynomial (what sum-of-squares methods need), else None.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial

from .sets import Box, StateSet


@dataclass(frozen=True)
class BarrierProblem:
    """One barrier-certificate problem (see the module docstring).

    Attributes:
        name: its name (the shipped ones: :data:`~verifiers.certify.problems.catalogue.PROBLEMS`).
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
