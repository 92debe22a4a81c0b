"""Real polynomials in several variables, as exponent -> coefficient maps, for the sets'
descriptions ``g(x) >= 0`` and the sum-of-squares certificates built on them.

A :class:`Polynomial` of ``n`` variables holds ``terms``, a mapping from exponent tuples (one
non-negative int per variable) to non-zero float coefficients. It evaluates on batches of points,
adds, multiplies, differentiates, and bounds itself soundly on a box by interval arithmetic
(each monomial's exact range on the box, summed), which the box classification of polynomial
sets rests on.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import combinations_with_replacement
from typing import Any

import numpy as np

from .intervals import Interval

Exponents = tuple[int, ...]


@dataclass(frozen=True)
class Polynomial:
    """``sum_k c_k x^(e_k)`` in ``n_vars`` variables (see the module docstring)."""

    n_vars: int
    terms: Mapping[Exponents, float]

    def __post_init__(self) -> None:
        clean: dict[Exponents, float] = {}
        for exponents, coefficient in dict(self.terms).items():
            exponents = tuple(map(int, exponents))
            if len(exponents) != self.n_vars or min(exponents, default=0) < 0:
                raise ValueError(
                    f"exponents must be {self.n_vars} non-negative ints, got {exponents}"
                )
            if not math.isfinite(coefficient):
                raise ValueError(f"coefficient of {exponents} is not finite: {coefficient}")
            if coefficient != 0:
                clean[exponents] = clean.get(exponents, 0.0) + float(coefficient)
        object.__setattr__(self, "terms", {e: c for e, c in clean.items() if c != 0})

    @classmethod
    def variable(cls, index: int, n_vars: int) -> Polynomial:
        """The polynomial ``x_index``."""
        if not 0 <= index < n_vars:
            raise ValueError(f"variable {index} of {n_vars}")
        return cls(n_vars, {tuple(int(i == index) for i in range(n_vars)): 1.0})

    @classmethod
    def constant(cls, value: float, n_vars: int) -> Polynomial:
        """The constant polynomial ``value``."""
        return cls(n_vars, {(0,) * n_vars: float(value)})

    @property
    def degree(self) -> int:
        """The total degree (0 for the zero polynomial)."""
        return max((sum(e) for e in self.terms), default=0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Values at points ``(N, n_vars)`` (or one point ``(n_vars,)``): shape ``(N,)``."""
        x = np.asarray(x, dtype=float)
        x = x.reshape(1, -1) if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[1] != self.n_vars:
            raise ValueError(f"points must have shape (N, {self.n_vars}), got {x.shape}")
        top = max((max(e) for e in self.terms), default=0)
        columns = list(x.T)
        powers = [[np.ones(len(x)), column] for column in columns]  # powers[i][k] = x_i^k
        for i, column in enumerate(columns):
            for _ in range(2, top + 1):
                powers[i].append(powers[i][-1] * column)
        total = np.zeros(len(x))
        for exponents, coefficient in self.terms.items():
            term = np.full(len(x), coefficient)
            for i, k in enumerate(exponents):
                if k:
                    term *= powers[i][k]
            total += term
        return total

    def _coerce(self, other: Polynomial | float) -> Polynomial:
        if isinstance(other, Polynomial):
            if other.n_vars != self.n_vars:
                raise ValueError(f"polynomials of {self.n_vars} and {other.n_vars} variables")
            return other
        return Polynomial.constant(float(other), self.n_vars)

    def __add__(self, other: Polynomial | float) -> Polynomial:
        other = self._coerce(other)
        terms = dict(self.terms)
        for exponents, coefficient in other.terms.items():
            terms[exponents] = terms.get(exponents, 0.0) + coefficient
        return Polynomial(self.n_vars, terms)

    __radd__ = __add__

    def __neg__(self) -> Polynomial:
        return Polynomial(self.n_vars, {e: -c for e, c in self.terms.items()})

    def __sub__(self, other: Polynomial | float) -> Polynomial:
        return self + (-self._coerce(other))

    def __rsub__(self, other: float) -> Polynomial:
        return self._coerce(other) - self

    def __mul__(self, other: Polynomial | float) -> Polynomial:
        other = self._coerce(other)
        terms: dict[Exponents, float] = {}
        for e1, c1 in self.terms.items():
            for e2, c2 in other.terms.items():
                key = tuple(map(operator.add, e1, e2))  # both of n_vars entries
                terms[key] = terms.get(key, 0.0) + c1 * c2
        return Polynomial(self.n_vars, terms)

    __rmul__ = __mul__

    def __pow__(self, power: int) -> Polynomial:
        if not (isinstance(power, int) and power >= 0):
            raise ValueError(f"powers must be non-negative ints, got {power!r}")
        result = Polynomial.constant(1.0, self.n_vars)
        for _ in range(power):
            result = result * self
        return result

    def derivative(self, index: int) -> Polynomial:
        """``d / d x_index``."""
        terms: dict[Exponents, float] = {}
        for exponents, coefficient in self.terms.items():
            if exponents[index]:
                lowered = list(exponents)
                lowered[index] -= 1
                terms[tuple(lowered)] = coefficient * exponents[index]
        return Polynomial(self.n_vars, terms)

    def interval(self, low: np.ndarray, high: np.ndarray) -> tuple[Any, Any]:
        """Sound bounds ``(lower, upper)`` of the polynomial over the box ``[low, high]``
        (``(n,)``: floats) or over each of the boxes ``(N, n)`` (arrays ``(N,)``): each
        monomial's exact range there (a product of per-variable power ranges, in outward-rounded
        interval arithmetic), summed."""
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        single = low.ndim == 1
        low, high = np.atleast_2d(low), np.atleast_2d(high)
        columns = [Interval(low[:, i], high[:, i]) for i in range(self.n_vars)]
        total = Interval(np.zeros(len(low)))
        for exponents, coefficient in self.terms.items():
            monomial = Interval(np.full(len(low), coefficient))
            for column, k in zip(columns, exponents, strict=True):
                if k:
                    monomial = monomial * column**k
            total = total + monomial
        if single:
            return float(total.lo[0]), float(total.hi[0])
        return total.lo, total.hi


def monomials(n_vars: int, degree: int, min_degree: int = 0) -> list[Exponents]:
    """Every exponent tuple of ``n_vars`` variables with total degree in
    ``[min_degree, degree]``, by degree then lexicographically."""
    result: list[Exponents] = []
    for total in range(min_degree, degree + 1):
        for picks in combinations_with_replacement(range(n_vars), total):
            exponents = [0] * n_vars
            for i in picks:
                exponents[i] += 1
            result.append(tuple(exponents))
    return result
