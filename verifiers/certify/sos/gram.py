"""The re-proof of one sum-of-squares identity from its numbers, with numpy alone.

A polynomial ``p`` is SOS when ``p = z' Q z`` for a positive semidefinite Gram matrix ``Q``
over a basis of monomials ``z``. A solver's ``Q`` matches ``p`` only up to its tolerance, so
the proof does not trust the match: with ``r`` the coefficients of ``p - z' Q z``, the matrix
``Q + E`` with ``E`` spreading ``r`` over the Gram entries that produce each monomial has
``z' (Q + E) z = p`` exactly, and ``|E|_2 <= |r|_2``; so ``lambda_min(Q) > |r|_2`` (plus the
float error of the eigenvalue and of ``r`` itself) proves ``p`` SOS. Anyone can re-run it from a
certificate's stored basis and matrix: no solver, no cvxpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from verifiers.certify.algebra.polynomial import Exponents, Polynomial

EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class SOSCheck:
    """The re-proof of one SOS constraint (module docstring).

    Attributes:
        name: the constraint's name.
        min_eigenvalue: ``lambda_min(Q)``.
        residual: ``|r|_2``, the coefficient mismatch of ``p - z' Q z``.
        proven: ``min_eigenvalue > residual + the float errors``.
    """

    name: str
    min_eigenvalue: float
    residual: float
    proven: bool


def gram_polynomial(basis: Sequence[Exponents], gram: np.ndarray, n_vars: int) -> Polynomial:
    """``z' Q z`` as a polynomial, for the basis ``z`` of monomials."""
    terms: dict[Exponents, float] = {}
    for i in range(len(basis)):
        for j in range(len(basis)):
            key = tuple(a + b for a, b in zip(basis[i], basis[j], strict=True))
            terms[key] = terms.get(key, 0.0) + float(gram[i, j])
    return Polynomial(n_vars, terms)


def gram_check(
    name: str, target: Polynomial, basis: Sequence[Exponents], gram: np.ndarray
) -> SOSCheck:
    """Re-prove ``target`` SOS from the Gram matrix ``gram`` over ``basis`` (module
    docstring); a matrix of the wrong shape or with non-finite entries is not a proof."""
    gram = np.asarray(gram, dtype=float)
    if gram.shape != (len(basis), len(basis)) or not np.isfinite(gram).all() or not len(basis):
        return SOSCheck(name, float("nan"), float("inf"), False)
    gram = 0.5 * (gram + gram.T)
    square = gram_polynomial(basis, gram, target.n_vars)
    residual = float(np.linalg.norm(list((target - square).terms.values()) or [0.0]))
    eigenvalue = float(np.linalg.eigvalsh(gram)[0])
    size = len(gram)
    # the eigenvalue's float error (Weyl: |E|_2 <= n max|E_ij|, each entry of the product
    # erring by about n eps max|Q|), and the rounding of r's sums, both generous by a factor 10
    float_error = 10 * size**2 * EPS * float(np.abs(gram).max())
    magnitude = sum(abs(c) for c in target.terms.values()) + size**2 * float(np.abs(gram).max())
    rounding = 10 * size * EPS * magnitude
    proven = bool(eigenvalue > residual + float_error + rounding)
    return SOSCheck(name, eigenvalue, residual, proven)
