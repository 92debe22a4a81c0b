"""Polynomial barrier certificates by sum of squares: synthesis (the barrier a decision
polynomial) and verification (the barrier given, the multipliers sought).

For a problem with a polynomial field ``f``, a polynomial ``B`` of degree ``d`` is a barrier
(``B >= 0`` safe) when, with SOS multipliers ``sigma`` for every set's description ``g >= 0``
(the S-procedure, one program per conjunction of a union), the conditions of
:mod:`verifiers.certify.sos.conditions` hold: ``B - epsilon`` on the initial set, ``-B -
epsilon`` on the unsafe set, ``grad B . f + alpha B`` on the whole domain (so ``B(t) >= B(0)
exp(-alpha t)`` while the trajectory stays in it), and, reported beside them, ``-B`` on the
domain's faces (then ``{B >= 0}`` lies inside the domain and the guarantee holds for all time).

The conditions are linear in ``B`` and the multipliers for a fixed ``alpha``; the synthesis
searches the degree (2, 4, ...) and, per degree, a short list of rates ``alpha``. Every solve
the solver calls optimal is re-proven from its numbers (:meth:`SOSProgram.check`) and the
barrier is then re-checked by sampling; only a barrier passing both counts. Every Gram matrix
is kept, so that a certificate can be re-checked later with numpy alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from verifiers.certify.algebra.polynomial import Exponents, Polynomial
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.sampling import SamplingReport, sampling_validate

from .conditions import Condition, barrier_conditions, face_conditions, field_polynomials
from .gram import SOSCheck, gram_polynomial
from .program import DecisionPolynomial, SOSProgram, s_procedure

DEFAULT_RATES = (0.0, 1.0, 0.1, 10.0)


@dataclass(frozen=True)
class SOSAttempt:
    """One solve: the degree and rate tried, the solver's status, the seconds taken."""

    degree: int
    alpha: float
    status: str
    seconds: float


Grams = dict[str, tuple[list[Exponents], np.ndarray]]


@dataclass
class SOSResult:
    """The outcome of an SOS synthesis or verification.

    Attributes:
        certified: a barrier passed the SOS re-proof and the sampling re-check.
        barrier: the barrier polynomial (None when no solve succeeded).
        degree, alpha: the barrier's degree and the flow condition's rate (1/s).
        epsilon: the strict margin on the initial and unsafe sets.
        checks: the re-proof of every SOS constraint of the successful solve.
        grams: every Gram matrix of that solve and of the inside-domain proof, by constraint
            name (basis, matrix): the data a numpy-only re-check needs.
        inside_domain: ``{B >= 0}`` was proven inside the domain (None: not tried).
        inside_checks: the re-proof of the inside-domain constraints.
        attempts: every solve tried, in order.
        sampling: the sampling re-check of the barrier.
        seconds: the total time.
        time_limit_hit: the safety stop ended the search before every attempt was made.
    """

    certified: bool
    barrier: Polynomial | None
    degree: int
    alpha: float
    epsilon: float
    checks: list[SOSCheck] = field(default_factory=list)
    grams: Grams = field(default_factory=dict)
    inside_domain: bool | None = None
    inside_checks: list[SOSCheck] = field(default_factory=list)
    attempts: list[SOSAttempt] = field(default_factory=list)
    sampling: SamplingReport | None = None
    seconds: float = 0.0
    time_limit_hit: bool = False

    @property
    def gram_sizes(self) -> list[int]:
        """The side of every Gram matrix (the SDPs' size)."""
        return [len(basis) for basis, _ in self.grams.values()]

    @property
    def multipliers(self) -> dict[str, Polynomial]:
        """The S-procedure multipliers ``z' Q z`` by name (SOS polynomials)."""
        n = self.barrier.n_vars if self.barrier is not None else 0
        return {name: gram_polynomial(basis, matrix, n)
                for name, (basis, matrix) in self.grams.items() if ": sigma_" in name}  # fmt: skip


def _add_conditions(program: SOSProgram, conditions: list[Condition]) -> None:
    for name, polynomial, conjunction in conditions:
        s_procedure(program, polynomial, conjunction, name)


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
    _add_conditions(program, barrier_conditions(problem, barrier, alpha, epsilon))
    status = program.solve(solver)
    return status, program, barrier


def _inside_domain(
    problem: BarrierProblem, barrier: Polynomial, solver: str
) -> tuple[bool, list[SOSCheck], Grams]:
    """The SOS proof that ``-B >= 0`` on every face of the domain (fixed barrier)."""
    program = SOSProgram(problem.dim)
    _add_conditions(program, face_conditions(problem, DecisionPolynomial.of(barrier)))
    status = program.solve(solver)
    if status not in ("optimal", "optimal_inaccurate"):
        return False, [], {}
    checks = program.check()
    return all(c.proven for c in checks), checks, program.grams()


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
    check_inside_domain: bool = True,
    progress: Callable[[str], None] | None = None,
) -> SOSResult:
    """Synthesise a polynomial barrier (``barrier`` None) or certify the given one.

    The search tries every (degree, rate) pair in order and stops at the first certified
    barrier, so its outcome depends on the pairs, never on the clock; ``time_limit`` is only a
    safety stop (no new solve starts after it; the result says it was hit).

    Args:
        degrees: the barrier degrees tried in order (synthesis only).
        rates: the flow condition's rates ``alpha`` tried per degree (1/s).
        epsilon: the strict margin of the initial and unsafe conditions (the synthesis is
            homogeneous in the barrier, so this fixes its scale).
        solver: a cvxpy conic solver with SDP support; a solver other than Clarabel is
            trusted no more than Clarabel, since every result is re-proven.
        samples, seed: the sampling re-check's samples per condition and seed.
        time_limit: seconds before the safety stop.
        check_inside_domain: also prove ``{B >= 0}`` inside the domain (reported beside the
            certificate, not required by it).
        progress: called with a one-line description before each solve.
    """
    field_polynomials(problem)  # ValueError for a problem SOS cannot take
    if barrier is not None and barrier.n_vars != problem.dim:
        raise ValueError(f"the barrier has {barrier.n_vars} variables, the problem {problem.dim}")
    start = time.perf_counter()
    attempts: list[SOSAttempt] = []
    tries = [(barrier.degree, a) for a in rates] if barrier is not None else [
        (d, a) for d in degrees for a in rates]  # fmt: skip
    last = SOSResult(False, None, 0, 0.0, epsilon)
    for number, (degree, alpha) in enumerate(tries, start=1):
        if time.perf_counter() - start > time_limit:
            last.time_limit_hit = True
            break
        if progress:
            progress(f"SOS: degree {degree}, rate {alpha:g} (solve {number} of {len(tries)})")
        began = time.perf_counter()
        status, program, decision = _solve_once(problem, degree, alpha, epsilon, barrier, solver)
        attempts.append(SOSAttempt(degree, alpha, status, time.perf_counter() - began))
        if status not in ("optimal", "optimal_inaccurate"):
            continue
        checks = program.check()
        found = decision.value()
        sampling = _sampling_check(problem, found, alpha, samples, seed)
        last = SOSResult(all(c.proven for c in checks) and sampling.holds, found, degree, alpha,
                         epsilon, checks, program.grams(), sampling=sampling)  # fmt: skip
        if last.certified:
            break
    if last.certified and check_inside_domain:
        if progress:
            progress("SOS: {B >= 0} inside the domain")
        last.inside_domain, last.inside_checks, grams = _inside_domain(problem, last.barrier,
                                                                       solver)  # fmt: skip
        last.grams.update(grams)
    last.attempts = attempts
    last.seconds = time.perf_counter() - start
    return last
