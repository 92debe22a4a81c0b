"""The polynomials an SOS barrier certificate requires non-negative, and their re-check from a
certificate's stored Gram matrices with numpy alone.

For a barrier ``B`` (``B >= 0`` safe) of a problem with a polynomial field ``f``, each condition
is a polynomial required ``>= 0`` on a conjunction of descriptions ``g_j >= 0`` (the
S-procedure: ``p - sum_j sigma_j g_j`` SOS with SOS multipliers ``sigma_j``):

- ``initial[k]``: ``B - epsilon`` on the initial set's ``k``-th conjunction;
- ``unsafe[k]``: ``-B - epsilon`` on the unsafe set's;
- ``flow[k]``: ``grad B . f + alpha B`` on the domain's;
- ``inside_domain[i=end]`` (optional, reported beside the certificate): ``-B`` on every face of
  the domain, so that ``{B >= 0}`` lies inside it (a trajectory from the initial set keeps
  ``B > 0`` by the flow condition, so it never reaches a face where ``B <= 0``).

The same functions build the conditions for the solver (with decision polynomials) and for the
re-check (with the solved polynomial), so the two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from verifiers.certify.algebra.polynomial import Exponents, Polynomial
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Box

from .gram import SOSCheck, gram_check, gram_polynomial

Condition = tuple[str, Any, list[Polynomial]]  # name, polynomial (fixed or decision), the g_j


def multiplier_name(condition: str, index: int) -> str:
    """The name of the ``index``-th S-procedure multiplier of ``condition``."""
    return f"{condition}: sigma_{index}"


def field_polynomials(problem: BarrierProblem) -> tuple[Polynomial, ...]:
    """The problem's field as polynomials; ``ValueError`` for a controlled or non-polynomial
    problem (the SOS method takes autonomous polynomial systems)."""
    if problem.inputs or problem.disturbances:
        raise ValueError(f"problem {problem.name!r} has inputs or disturbances: the SOS method "
                         "takes autonomous systems; use the bounds method")  # fmt: skip
    if problem.polynomial_field is None:
        raise ValueError(f"problem {problem.name!r} has a non-polynomial field: SOS cannot "
                         "certify it; use the bounds method")  # fmt: skip
    return problem.polynomial_field


def barrier_conditions(
    problem: BarrierProblem, barrier: Any, alpha: float, epsilon: float
) -> list[Condition]:
    """The initial, unsafe and flow conditions (module docstring) of ``barrier``, a
    :class:`Polynomial` or a decision polynomial."""
    conditions: list[Condition] = []
    for k, conjunction in enumerate(problem.initial.description()):
        conditions.append((f"initial[{k}]", barrier - epsilon, conjunction))
    for k, conjunction in enumerate(problem.unsafe.description()):
        conditions.append((f"unsafe[{k}]", -barrier - epsilon, conjunction))
    flow = barrier * alpha
    for i, f in enumerate(field_polynomials(problem)):
        flow = flow + barrier.derivative(i) * f
    for k, conjunction in enumerate(problem.domain.description()):
        conditions.append((f"flow[{k}]", flow, conjunction))
    return conditions


def face_conditions(problem: BarrierProblem, barrier: Any) -> list[Condition]:
    """``-B >= 0`` on each of the domain's ``2n`` faces (flat boxes), named by the fixed
    coordinate: ``inside_domain[x=2.0]``."""
    domain = problem.domain
    names = problem.field.expressions[0].variables
    conditions: list[Condition] = []
    for i in range(domain.dim):
        for end in (float(domain.low[i]), float(domain.high[i])):
            low, high = domain.low.copy(), domain.high.copy()
            low[i] = high[i] = end
            conditions.append((f"inside_domain[{names[i]}={end!r}]", -barrier,
                               Box(low, high).description()[0]))  # fmt: skip
    return conditions


def _failed(name: str) -> SOSCheck:
    return SOSCheck(name, float("nan"), float("inf"), False)


def _gram(
    grams: Mapping[str, tuple[Sequence[Exponents], Any]], name: str, n_vars: int
) -> tuple[list[Exponents], np.ndarray] | None:
    """The stored basis and matrix of ``name``, or None when missing or malformed (a basis of
    ``n_vars``-long non-negative exponents, a finite square matrix of its size)."""
    if name not in grams:
        return None
    basis, matrix = grams[name]
    try:
        basis = [tuple(int(e) for e in m) for m in basis]
        matrix = np.asarray(matrix, dtype=float)
    except (TypeError, ValueError):
        return None
    exponents_ok = bool(basis) and all(len(m) == n_vars and min(m) >= 0 for m in basis)
    if not exponents_ok or matrix.shape != (len(basis),) * 2 or not np.isfinite(matrix).all():
        return None
    return basis, matrix


def recheck_conditions(
    conditions: Sequence[Condition],
    grams: Mapping[str, tuple[Sequence[Exponents], Any]],
    n_vars: int,
) -> list[SOSCheck]:
    """Re-prove each condition from stored Gram matrices (``name -> (basis, matrix)``, one per
    multiplier and one per remainder): every multiplier ``z' Q z`` SOS, and the remainder
    ``p - sum_j sigma_j g_j`` SOS. A missing or malformed matrix fails its check."""
    checks = []
    for name, polynomial, conjunction in conditions:
        remainder = polynomial
        for j, g in enumerate(conjunction):
            key = multiplier_name(name, j)
            stored = _gram(grams, key, n_vars)
            if stored is None:
                checks.append(_failed(key))
                continue
            sigma = gram_polynomial(*stored, n_vars)
            checks.append(gram_check(key, sigma, *stored))
            remainder = remainder - sigma * g
        stored = _gram(grams, name, n_vars)
        checks.append(_failed(name) if stored is None else gram_check(name, remainder, *stored))
    return checks
