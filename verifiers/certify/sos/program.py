"""Sum-of-squares programs over cvxpy, in the shape of Drake's MathematicalProgram: declare
decision polynomials (free or SOS), require polynomials to be SOS, solve, read the values.

A :class:`DecisionPolynomial` is a polynomial whose coefficients are affine cvxpy expressions: one
vector of coefficients over a list of monomials. It adds, scales, multiplies by a fixed
:class:`~verifiers.certify.algebra.polynomial.Polynomial` and differentiates, every operation a
sparse linear map of the coefficient vector, so that building a program costs little beside the
solve.

``require_sos(p)`` adds a Gram matrix ``Q`` (PSD, ``Q >= gram_margin * I``) over the monomials
of at most half the degree of ``p`` and matches ``z' Q z`` to ``p`` coefficient by coefficient.
After the solve, :meth:`SOSProgram.check` re-proves every SOS constraint from the numbers the
solver returned (:mod:`verifiers.certify.sos.gram`), because conic solvers report "optimal" on
slightly violated constraints.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from verifiers.certify.algebra.polynomial import Exponents, Polynomial, monomials

from .conditions import multiplier_name
from .gram import SOSCheck, gram_check


def _placement(source: list[Exponents], target: dict[Exponents, int]) -> sp.csr_matrix:
    """The 0/1 matrix that moves coefficients over ``source`` to their rows in ``target``."""
    rows = [target[m] for m in source]
    return sp.csr_matrix(
        (np.ones(len(source)), (rows, range(len(source)))), shape=(len(target), len(source))
    )


@dataclass(frozen=True, eq=False)
class DecisionPolynomial:
    """``sum_k c_k x^(m_k)`` with ``c`` an affine cvxpy expression of shape ``(len(m),)``."""

    n_vars: int
    monomials: tuple[Exponents, ...]
    coefficients: cp.Expression

    @classmethod
    def of(cls, polynomial: Polynomial) -> DecisionPolynomial:
        """A fixed polynomial as a (constant) decision polynomial."""
        terms = polynomial.terms or {(0,) * polynomial.n_vars: 0.0}
        return cls(polynomial.n_vars, tuple(terms), cp.Constant(np.array(list(terms.values()))))

    @property
    def degree(self) -> int:
        """The largest total degree among the monomials."""
        return max(sum(m) for m in self.monomials)

    def _as_decision(self, other: DecisionPolynomial | Polynomial | float) -> DecisionPolynomial:
        if isinstance(other, DecisionPolynomial):
            return other
        if not isinstance(other, Polynomial):
            other = Polynomial.constant(float(other), self.n_vars)
        return DecisionPolynomial.of(other)

    def __add__(self, other: DecisionPolynomial | Polynomial | float) -> DecisionPolynomial:
        other = self._as_decision(other)
        union = {m: i for i, m in enumerate(dict.fromkeys(self.monomials + other.monomials))}
        mine = _placement(list(self.monomials), union) @ self.coefficients
        coefficients = mine + _placement(list(other.monomials), union) @ other.coefficients
        return DecisionPolynomial(self.n_vars, tuple(union), coefficients)

    __radd__ = __add__

    def __neg__(self) -> DecisionPolynomial:
        return DecisionPolynomial(self.n_vars, self.monomials, -self.coefficients)

    def __sub__(self, other: DecisionPolynomial | Polynomial | float) -> DecisionPolynomial:
        return self + (-self._as_decision(other))

    def __mul__(self, factor: Polynomial | float) -> DecisionPolynomial:
        """The product with a fixed polynomial or number (decision times decision is not
        linear, so not offered)."""
        if not isinstance(factor, Polynomial):
            scaled = float(factor) * self.coefficients
            return DecisionPolynomial(self.n_vars, self.monomials, scaled)
        products: dict[Exponents, int] = {}
        rows, cols, values = [], [], []
        for j, m in enumerate(self.monomials):
            for e, c in factor.terms.items():
                key = tuple(a + b for a, b in zip(m, e, strict=True))
                rows.append(products.setdefault(key, len(products)))
                cols.append(j)
                values.append(c)
        if not products:
            return DecisionPolynomial.of(Polynomial.constant(0.0, self.n_vars))
        matrix = sp.csr_matrix((values, (rows, cols)), shape=(len(products), len(self.monomials)))
        return DecisionPolynomial(self.n_vars, tuple(products), matrix @ self.coefficients)

    __rmul__ = __mul__

    def derivative(self, index: int) -> DecisionPolynomial:
        """``d / d x_index``."""
        lowered: dict[Exponents, int] = {}
        rows, cols, values = [], [], []
        for j, m in enumerate(self.monomials):
            if m[index]:
                key = tuple(e - (i == index) for i, e in enumerate(m))
                rows.append(lowered.setdefault(key, len(lowered)))
                cols.append(j)
                values.append(float(m[index]))
        if not lowered:
            return DecisionPolynomial.of(Polynomial.constant(0.0, self.n_vars))
        matrix = sp.csr_matrix((values, (rows, cols)), shape=(len(lowered), len(self.monomials)))
        return DecisionPolynomial(self.n_vars, tuple(lowered), matrix @ self.coefficients)

    def value(self) -> Polynomial:
        """The polynomial at the solved values (after :meth:`SOSProgram.solve`)."""
        numbers = np.atleast_1d(self.coefficients.value)
        return Polynomial(self.n_vars, dict(zip(self.monomials, numbers.tolist(), strict=True)))


def _gram_map(basis: list[Exponents]) -> tuple[list[Exponents], sp.csr_matrix]:
    """The monomials of ``z' Q z`` and the matrix from ``vec(Q)`` (column-major) to their
    coefficients."""
    size = len(basis)
    products: dict[Exponents, int] = {}
    rows, cols = [], []
    for i in range(size):
        for j in range(size):
            key = tuple(a + b for a, b in zip(basis[i], basis[j], strict=True))
            rows.append(products.setdefault(key, len(products)))
            cols.append(j * size + i)
    matrix = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(products), size**2))
    return list(products), matrix


@dataclass(frozen=True)
class SOSConstraint:
    """One required SOS polynomial: its name, the expression, its Gram basis and matrix."""

    name: str
    polynomial: DecisionPolynomial
    basis: tuple[Exponents, ...]
    gram: cp.Variable


class SOSProgram:
    """A feasibility (or minimisation) program over decision polynomials and SOS constraints.

    Args:
        n_vars: the number of variables of every polynomial in it.
        gram_margin: every Gram matrix is required ``>= gram_margin * I`` (a strict margin that
            leaves the post-check room for the solver's error).
    """

    def __init__(self, n_vars: int, gram_margin: float = 1e-7) -> None:
        if n_vars < 1 or gram_margin < 0:
            raise ValueError("need n_vars >= 1 and gram_margin >= 0")
        self.n_vars = n_vars
        self.gram_margin = gram_margin
        self.constraints: list[cp.Constraint] = []
        self.sos: list[SOSConstraint] = []

    def free_polynomial(self, degree: int, min_degree: int = 0) -> DecisionPolynomial:
        """A polynomial with free coefficients on every monomial of degree in
        ``[min_degree, degree]``."""
        basis = monomials(self.n_vars, degree, min_degree)
        return DecisionPolynomial(self.n_vars, tuple(basis), cp.Variable(len(basis)))

    def sos_polynomial(self, degree: int, name: str = "multiplier") -> DecisionPolynomial:
        """A polynomial constrained SOS of (even) ``degree``: ``z' Q z`` with ``Q`` PSD."""
        if degree % 2:
            raise ValueError(f"an SOS polynomial has even degree, got {degree}")
        basis = monomials(self.n_vars, degree // 2)
        gram = cp.Variable((len(basis), len(basis)), symmetric=True)
        products, matrix = _gram_map(basis)
        polynomial = DecisionPolynomial(self.n_vars, tuple(products), matrix @ cp.vec(gram, "F"))
        self._add_gram(name, polynomial, basis, gram)
        return polynomial

    def require_sos(self, polynomial: DecisionPolynomial, name: str) -> None:
        """Require ``polynomial`` to be SOS (a Gram matrix over monomials of at most half its
        degree, matched coefficient by coefficient)."""
        basis = monomials(self.n_vars, (polynomial.degree + 1) // 2)
        gram = cp.Variable((len(basis), len(basis)), symmetric=True)
        products, matrix = _gram_map(basis)
        square = DecisionPolynomial(self.n_vars, tuple(products), matrix @ cp.vec(gram, "F"))
        difference = polynomial - square
        self.constraints.append(difference.coefficients == 0)
        self._add_gram(name, polynomial, basis, gram)

    def _add_gram(
        self, name: str, polynomial: DecisionPolynomial, basis: list[Exponents], gram: cp.Variable
    ) -> None:
        self.constraints.append(gram >> self.gram_margin * np.eye(len(basis)))
        self.sos.append(SOSConstraint(name, polynomial, tuple(basis), gram))

    def solve(self, solver: str = "CLARABEL", objective: cp.Expression | None = None) -> str:
        """Solve (minimising ``objective`` if given); the cvxpy status string."""
        goal = cp.Minimize(objective) if objective is not None else cp.Minimize(0)
        problem = cp.Problem(goal, self.constraints)
        try:
            problem.solve(solver=solver)
        except cp.error.SolverError as error:
            return f"solver_error: {error}"
        return str(problem.status)

    def check(self) -> list[SOSCheck]:
        """Re-prove every SOS constraint from the solved numbers
        (:func:`~verifiers.certify.sos.gram.gram_check`)."""
        return [gram_check(c.name, c.polynomial.value(), c.basis, self._gram_value(c))
                for c in self.sos]  # fmt: skip

    def grams(self) -> dict[str, tuple[list[Exponents], np.ndarray]]:
        """Every SOS constraint's basis and solved (symmetrised) Gram matrix, by name: what a
        certificate stores so that anyone can re-check it with numpy alone."""
        return {c.name: (list(c.basis), self._gram_value(c)) for c in self.sos}

    @staticmethod
    def _gram_value(constraint: SOSConstraint) -> np.ndarray:
        gram = np.asarray(constraint.gram.value, dtype=float)
        return 0.5 * (gram + gram.T)


def multiplier_degree(target_degree: int, constraint: Polynomial) -> int:
    """The even degree of an S-procedure multiplier ``sigma`` so that ``sigma * g`` reaches
    at most ``target_degree`` (0 at least)."""
    degree = max(target_degree - constraint.degree, 0)
    return degree - degree % 2


def s_procedure(
    program: SOSProgram,
    polynomial: DecisionPolynomial,
    constraints: Iterable[Polynomial],
    name: str,
) -> None:
    """Require ``polynomial >= 0`` wherever every ``g`` of ``constraints`` is ``>= 0``:
    ``polynomial - sum_j sigma_j g_j`` SOS, with SOS multipliers ``sigma_j``."""
    target = polynomial.degree + (polynomial.degree % 2)
    remainder = polynomial
    for j, g in enumerate(constraints):
        sigma = program.sos_polynomial(multiplier_degree(target, g), multiplier_name(name, j))
        remainder = remainder - sigma * g
    program.require_sos(remainder, name)
