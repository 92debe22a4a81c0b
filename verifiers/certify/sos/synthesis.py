"""Polynomial barrier certificates by sum of squares: synthesis (the barrier a decision
polynomial) and verification (the barrier given, the multipliers sought).

For a problem with a polynomial field ``f``, a polynomial ``B`` of degree ``d`` is a barrier
(``B >= 0`` safe) when, with SOS multipliers ``sigma`` for every set's description ``g >= 0``
(the S-procedure, one program per conjunction of a union):

- ``B - epsilon - sum sigma_j g_j`` is SOS for the initial set's ``g``;
- ``-B - epsilon - sum sigma_j g_j`` is SOS for the unsafe set's ``g``;
- ``grad B . f + alpha B - sum sigma_j g_j`` is SOS for the domain's ``g``: the flow condition
  on the whole domain, so ``B(t) >= B(0) exp(-alpha t)`` while the trajectory stays in it.

The conditions are linear in ``B`` and the multipliers for a fixed ``alpha``; the synthesis
searches the degree (2, 4, ...) and, per degree, a short list of rates ``alpha``. Every solve
the solver calls optimal is re-proven from its numbers (:meth:`SOSProgram.check`) and the
barrier is then re-checked by sampling; only a barrier passing both counts.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.sampling import SamplingReport, sampling_validate

from .program import DecisionPolynomial, SOSCheck, SOSProgram, s_procedure

DEFAULT_RATES = (0.0, 1.0, 0.1, 10.0)


@dataclass(frozen=True)
class SOSAttempt:
    """One solve: the degree and rate tried, the solver's status, the seconds taken."""

    degree: int
    alpha: float
    status: str
    seconds: float


@dataclass
class SOSResult:
    """The outcome of an SOS synthesis or verification.

    Attributes:
        certified: a barrier passed the SOS re-proof and the sampling re-check.
        barrier: the barrier polynomial (None when no solve succeeded).
        degree, alpha: the barrier's degree and the flow condition's rate (1/s).
        epsilon: the strict margin on the initial and unsafe sets.
        checks: the re-proof of every SOS constraint of the successful solve.
        gram_sizes: the side of every Gram matrix of that solve (the SDP's size).
        multipliers: the S-procedure multipliers of that solve, by name (SOS polynomials).
        attempts: every solve tried, in order.
        sampling: the sampling re-check of the barrier.
        seconds: the total time.
    """

    certified: bool
    barrier: Polynomial | None
    degree: int
    alpha: float
    epsilon: float
    checks: list[SOSCheck] = field(default_factory=list)
    gram_sizes: list[int] = field(default_factory=list)
    multipliers: dict[str, Polynomial] = field(default_factory=dict)
    attempts: list[SOSAttempt] = field(default_factory=list)
    sampling: SamplingReport | None = None
    seconds: float = 0.0


def _require_polynomial(problem: BarrierProblem) -> tuple[Polynomial, ...]:
    if problem.inputs:
        raise ValueError(f"problem {problem.name!r} has inputs: the SOS method takes autonomous "
                         "systems; use the bounds method")  # fmt: skip
    if problem.polynomial_field is None:
        raise ValueError(
            f"problem {problem.name!r} has a non-polynomial field: SOS cannot certify it; "
            "use the bounds method"
        )
    return problem.polynomial_field


def _conditions(
    program: SOSProgram,
    problem: BarrierProblem,
    barrier: DecisionPolynomial,
    alpha: float,
    epsilon: float,
) -> None:
    """Add the three conditions of the module docstring to ``program``."""
    field_polynomials = _require_polynomial(problem)
    for k, conjunction in enumerate(problem.initial.description()):
        s_procedure(program, barrier - epsilon, conjunction, f"initial[{k}]")
    for k, conjunction in enumerate(problem.unsafe.description()):
        s_procedure(program, -barrier - epsilon, conjunction, f"unsafe[{k}]")
    flow = barrier * alpha
    for i, f in enumerate(field_polynomials):
        flow = flow + barrier.derivative(i) * f
    for k, conjunction in enumerate(problem.domain.description()):
        s_procedure(program, flow, conjunction, f"flow[{k}]")


def _sampling_check(
    problem: BarrierProblem, barrier: Polynomial, alpha: float, samples: int, seed: int
) -> SamplingReport:
    gradient = [barrier.derivative(i) for i in range(problem.dim)]
    return sampling_validate(
        problem,
        barrier,
        lambda x: np.stack([g(x) for g in gradient], axis=1),
        np.random.default_rng(seed),
        samples=samples,
        alpha=alpha,
    )


def _solve_once(
    problem: BarrierProblem,
    degree: int,
    alpha: float,
    epsilon: float,
    fixed: Polynomial | None,
    solver: str,
) -> tuple[str, SOSProgram, DecisionPolynomial]:
    program = SOSProgram(problem.dim)
    barrier = program.free_polynomial(degree) if fixed is None else DecisionPolynomial.of(fixed)
    _conditions(program, problem, barrier, alpha, epsilon)
    status = program.solve(solver)
    return status, program, barrier


def sos_certify(
    problem: BarrierProblem,
    barrier: Polynomial | None = None,
    degrees: Sequence[int] = (2, 4, 6),
    rates: Sequence[float] = DEFAULT_RATES,
    epsilon: float = 1e-2,
    solver: str = "CLARABEL",
    samples: int = 20_000,
    seed: int = 0,
    time_limit: float = 600.0,
) -> SOSResult:
    """Synthesise a polynomial barrier (``barrier`` None) or certify the given one.

    Args:
        degrees: the barrier degrees tried in order (synthesis only).
        rates: the flow condition's rates ``alpha`` tried per degree (1/s).
        epsilon: the strict margin of the initial and unsafe conditions (the synthesis is
            homogeneous in the barrier, so this fixes its scale).
        solver: a cvxpy conic solver with SDP support; a solver other than Clarabel is
            trusted no more than Clarabel, since every result is re-proven.
        samples, seed: the sampling re-check's samples per condition and seed.
        time_limit: no new solve starts after this many seconds.
    """
    if barrier is not None and barrier.n_vars != problem.dim:
        raise ValueError(f"the barrier has {barrier.n_vars} variables, the problem {problem.dim}")
    start = time.perf_counter()
    attempts: list[SOSAttempt] = []
    tries = [(barrier.degree, a) for a in rates] if barrier is not None else [
        (d, a) for d in degrees for a in rates]  # fmt: skip
    last = SOSResult(False, None, 0, 0.0, epsilon)
    for degree, alpha in tries:
        if time.perf_counter() - start > time_limit:
            break
        began = time.perf_counter()
        status, program, decision = _solve_once(problem, degree, alpha, epsilon, barrier, solver)
        attempts.append(SOSAttempt(degree, alpha, status, time.perf_counter() - began))
        if status not in ("optimal", "optimal_inaccurate"):
            continue
        checks = program.check()
        found = decision.value()
        sampling = _sampling_check(problem, found, alpha, samples, seed)
        last = SOSResult(
            all(c.proven for c in checks) and sampling.holds,
            found,
            degree,
            alpha,
            epsilon,
            checks,
            [len(c.basis) for c in program.sos],
            {c.name: c.polynomial.value() for c in program.sos if ": sigma_" in c.name},
            attempts,
            sampling,
        )
        if last.certified:
            break
    last.attempts = attempts
    last.seconds = time.perf_counter() - start
    return last
