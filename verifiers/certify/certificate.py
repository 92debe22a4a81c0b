"""Barrier certificates as data: run a method on a problem and record everything a reader
needs to trust (or re-check) the result, as one JSON-ready dict.

Methods: ``sos`` synthesises a polynomial barrier by sum of squares (autonomous polynomial
systems); ``bounds`` learns a network barrier and proves it by branch and bound; ``sampling``
learns one and only searches for counterexamples: evidence, not proof, so its barriers are
``validated`` but never ``certified``. Every certified or validated barrier is re-checked
afterwards by ``recheck_samples`` fresh uniform samples per condition; a certified barrier
that fails it is a verifier's bug, and stops the run (:class:`UnsoundCertificateError`).
A reader re-proves a certificate with :func:`verifiers.certify.check.check_certificate`.

The dict: ``format``, ``problem`` (the YAML form), ``method``, ``seed``, ``certified`` (proven
by a sound method: bounds or SOS), ``validated`` (the sampling search found no counterexample),
``alpha``, ``epsilon``, ``barrier`` (its kind and parameters), ``conditions`` (per condition:
status and margins, with boxes or SOS checks; ``inside_domain`` says whether ``{B >= 0}`` was
proven inside the domain; ``held`` the flow with a problem's held input), ``sampled_data`` (for
a problem with a held input: which sampled-data condition the certificate proves, and its
status), ``sos`` (degree, every Gram matrix with its basis, attempts),
``sampling`` (the validator's bounds), ``recheck``, ``iterations`` and ``time_limit_hit`` (the
learner loop's rounds, and whether its safety stop ended it), ``timings`` (learner and verifier
seconds) and ``counterexamples``; ``applicable`` is False when the method cannot treat the
problem (SOS on a non-polynomial or controlled system).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from verifiers.certify.bounds.barrier_models import BoundedBarrier, PolynomialBarrier
from verifiers.certify.problems.files import problem_to_data
from verifiers.certify.problems.problem import BarrierProblem

from .check import FORMAT, read_barrier
from .methods import METHODS, SOUND_METHODS
from .sampling import SamplingReport, sampling_validate
from .threads import single_threaded

if TYPE_CHECKING:
    from .cegis import CEGISResult


def _sampling_data(report: SamplingReport) -> dict[str, Any]:
    return {
        "delta": report.delta,
        "conditions": {
            name: {"samples": c.samples, "worst_margin": c.worst_margin,
                   "violation_bound": c.violation_bound,
                   "counterexamples": c.counterexamples.tolist()}
            for name, c in report.conditions.items()
        },
    }  # fmt: skip


def recheck(
    problem: BarrierProblem,
    barrier: BoundedBarrier,
    alpha: float,
    epsilon: float,
    samples: int = 1_000_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Fresh uniform samples per condition (no adversarial search): the violations found."""
    report = sampling_validate(problem, barrier, barrier.gradient, np.random.default_rng(seed + 1),
                               samples, epsilon, alpha, adversarial_starts=0)  # fmt: skip
    return {
        "samples": samples,
        "violations": {n: len(c.counterexamples) for n, c in report.conditions.items()},
        "worst_margins": {n: c.worst_margin for n, c in report.conditions.items()},
        "holds": report.holds,
    }


class UnsoundCertificateError(RuntimeError):
    """A barrier a sound method certified failed its fresh-sample re-check: that can only be a
    bug in a verifier, and the run must stop rather than write the certificate."""


def certify(
    problem: BarrierProblem,
    method: str,
    seed: int = 0,
    time_limit: float = 60.0,
    recheck_samples: int = 1_000_000,
    progress: Callable[[str], None] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Run ``method`` on ``problem`` and return the certificate (module docstring).

    ``options`` go to the learner loop (:func:`verifiers.certify.cegis.synthesise`) for ``bounds``
    and ``sampling``, and to :func:`verifiers.certify.sos.synthesis.sos_certify` for ``sos``;
    ``time_limit`` is their safety stop (seconds), ``progress`` gets one-line descriptions of
    each stage. Raises :class:`UnsoundCertificateError` when a certified barrier fails the
    re-check.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    with single_threaded():
        began = time.perf_counter()
        if method == "sos":
            data = _sos(problem, seed, time_limit, progress, **options)
        else:
            from .cegis import synthesise  # torch: imported only when a barrier is learned

            result = synthesise(problem, method=method, seed=seed, time_limit=time_limit,
                                progress=progress, **options)  # fmt: skip
            data = _learned(result, method)
        return _finish(problem, method, seed, data, began, recheck_samples, progress)


def certify_all(
    problem: BarrierProblem,
    seed: int = 0,
    time_limit: float = 60.0,
    recheck_samples: int = 1_000_000,
    progress: Callable[[str], None] | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """The ``sampling``, ``bounds`` and ``sos`` certificates of ``problem``, with the network
    barrier learned once: the learner loop runs with the bounds verifier, and its last barrier
    goes to both the sampling validator and the branch and bound (its ``timings`` say the
    learning is shared); SOS runs its own polynomial search. ``time_limit`` is each loop's
    safety stop."""
    from .cegis import synthesise

    with single_threaded():
        began = time.perf_counter()
        result = synthesise(problem, method="bounds", seed=seed, time_limit=time_limit,
                            progress=progress, **options)  # fmt: skip
        bounds = _finish(problem, "bounds", seed, _learned(result, "bounds"), began,
                         recheck_samples, progress)  # fmt: skip
        sampling = _finish(problem, "sampling", seed, _learned(result, "sampling"), began,
                           recheck_samples, progress, bounds.get("recheck"))  # fmt: skip
        for data in (sampling, bounds):
            data["timings"]["learning_shared"] = True
        sos = certify(problem, "sos", seed, time_limit, recheck_samples, progress)
    return [sampling, bounds, sos]


def _finish(
    problem: BarrierProblem,
    method: str,
    seed: int,
    data: dict[str, Any],
    began: float,
    recheck_samples: int,
    progress: Callable[[str], None] | None,
    known_recheck: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The certificate's common entries, its verdicts and the fresh-sample re-check (or
    ``known_recheck``, the same barrier's re-check already made)."""
    data = {"format": FORMAT, "problem": problem_to_data(problem), "method": method,
            "seed": seed, **data}  # fmt: skip
    data["timings"].setdefault("total_seconds", time.perf_counter() - began)
    conditions = (data.get("sampling") or {}).get("conditions") or {}
    refuted = any(c.get("status") == "refuted" for name, c in data["conditions"].items()
                  if name != "inside_domain")  # fmt: skip
    searched = {"initial", "unsafe", "flow"} <= set(conditions) and not data.get("time_limit_hit")
    data["validated"] = searched and not refuted and all(
        c["violation_bound"] is not None for c in conditions.values())  # fmt: skip
    data["certified"] = bool(data["certified"]) and method in SOUND_METHODS
    if problem.held_input is not None:
        held = data["conditions"].get("held", {}).get("status", "not reached")
        data["sampled_data"] = {
            "condition": f"the input held at {list(problem.held_input)} keeps B >= 0 over a "
                         "held step of any length, against every disturbance",
            "held_input": list(problem.held_input), "status": held,
        }  # fmt: skip
    if (data["certified"] or data["validated"]) and known_recheck is not None:
        data["recheck"] = known_recheck
    elif (data["certified"] or data["validated"]) and recheck_samples:
        if progress:
            progress(f"{method}: re-checking with {recheck_samples:,} fresh samples per condition")
        barrier = read_barrier(data["barrier"], problem.dim)
        started = time.perf_counter()
        data["recheck"] = recheck(problem, barrier, data["alpha"], data["epsilon"],
                                  recheck_samples, seed)  # fmt: skip
        data["timings"]["recheck_seconds"] = time.perf_counter() - started
    if data.get("recheck") and not data["recheck"]["holds"]:
        data["validated"] = False
        if data["certified"]:
            raise UnsoundCertificateError(
                f"BUG: the {method} verifier certified a barrier for {problem.name!r} "
                f"(seed {seed}) that {recheck_samples:,} fresh samples refute: violations "
                f"{data['recheck']['violations']}; no certificate was written. Please "
                "report it with the problem and the seed."
            )
    return data


def _sos(
    problem: BarrierProblem,
    seed: int,
    time_limit: float,
    progress: Callable[[str], None] | None,
    **options: Any,
) -> dict:
    from verifiers.certify.sos.synthesis import sos_certify

    def not_applicable(reason: str) -> dict:
        return {"certified": False, "applicable": False, "alpha": 0.0, "epsilon": 0.0,
                "barrier": None, "reason": reason,
                "timings": {"learner_seconds": 0.0, "verifier_seconds": 0.0},
                "conditions": {}, "counterexamples": []}  # fmt: skip

    if problem.inputs or problem.disturbances or problem.polynomial_field is None:
        return not_applicable("SOS needs an autonomous system with a polynomial field")
    try:
        result = sos_certify(problem, seed=seed, time_limit=time_limit, progress=progress,
                             **options)  # fmt: skip
    except ValueError as error:  # e.g. sets whose description is too large for the S-procedure
        return not_applicable(f"SOS cannot take this problem: {error}")
    conditions: dict[str, Any] = {
        c.name: {"status": "proven" if c.proven else "not proven", "proven": c.proven,
                 "min_eigenvalue": c.min_eigenvalue, "residual": c.residual}
        for c in result.checks + result.inside_checks
    }  # fmt: skip
    if result.inside_domain is not None:
        proven = bool(result.inside_domain)
        conditions["inside_domain"] = {"status": "proven" if proven else "not proven",
                                       "proven": proven}  # fmt: skip
    return {
        "certified": result.certified,
        "alpha": result.alpha,
        "epsilon": result.epsilon,
        "barrier": PolynomialBarrier(result.barrier).describe() if result.barrier else None,
        "conditions": conditions,
        "sos": {
            "degree": result.degree,
            "gram_sizes": result.gram_sizes,
            "grams": {
                name: {"basis": [list(m) for m in basis], "matrix": matrix.tolist()}
                for name, (basis, matrix) in result.grams.items()
            },
            "attempts": [vars(a) for a in result.attempts],
            "time_limit_hit": result.time_limit_hit,
        },
        "sampling": _sampling_data(result.sampling) if result.sampling else None,
        "timings": {"learner_seconds": 0.0, "verifier_seconds": result.seconds},
        "counterexamples": [],
    }


def _learned(result: CEGISResult, method: str) -> dict[str, Any]:
    """The certificate entries of the learner loop's result, for ``method``: ``bounds`` keeps
    the branch and bound's proofs; ``sampling`` only the sampling search (evidence)."""
    conditions = {}
    proofs = result.proofs if method == "bounds" else None
    for name, proof in (proofs or {}).items():
        conditions[name] = {
            "status": proof.status, "boxes_proven": proof.boxes_proven,
            "boxes_examined": proof.boxes_examined, "max_depth": proof.max_depth,
            # inf when every proven box was vacuous (B < 0): null, for strict JSON readers
            "smallest_lower_bound": proof.smallest_lower_bound
            if np.isfinite(proof.smallest_lower_bound) else None,
            "seconds": proof.seconds,
            "counterexample": None if proof.counterexample is None
            else proof.counterexample.tolist(),
        }  # fmt: skip
    certified = result.certified if method == result.method else bool(proofs) and all(
        p.proven for n, p in proofs.items() if n != "inside_domain")  # fmt: skip
    return {
        "certified": certified,
        "alpha": result.alpha,
        "epsilon": result.epsilon,
        "barrier": result.barrier.describe(),
        "iterations": result.iterations,
        "time_limit_hit": result.time_limit_hit,
        "conditions": conditions,
        "sampling": _sampling_data(result.sampling),
        "timings": {
            "learner_seconds": result.learner_seconds,
            "verifier_seconds": result.verifier_seconds,
        },
        "counterexamples": [{"condition": c, "point": p} for c, p in result.counterexamples],
    }
