"""Barrier certificates as data: run a method on a problem and record everything a reader
needs to trust (or re-check) the result, as one JSON-ready dict.

Methods: ``sos`` synthesises a polynomial barrier by sum of squares (autonomous polynomial
systems); ``bounds`` learns a network barrier and proves it by branch and bound; ``sampling``
learns one and only searches for counterexamples: evidence, not proof, so its barriers are
``validated`` but never ``certified``. Every certified or validated barrier is re-checked
afterwards by ``recheck_samples`` fresh uniform samples per condition.

The dict: ``format``, ``problem`` (the YAML form), ``method``, ``seed``, ``certified`` (proven
by a sound method: bounds or SOS), ``validated`` (the sampling search found no counterexample),
``alpha``, ``epsilon``, ``barrier`` (its kind and
parameters), ``conditions`` (per condition: status and margins, with boxes or SOS checks),
``sos`` (degree, Gram sizes, attempts), ``sampling`` (the validator's bounds), ``recheck``,
``timings`` (learner and verifier seconds) and ``counterexamples``; ``applicable`` is False
when the method cannot treat the problem (SOS on a non-polynomial or controlled system).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.bounds.barrier_models import (
    BoundedBarrier,
    NetworkBarrier,
    PolynomialBarrier,
)
from verifiers.certify.bounds.network import MLP
from verifiers.certify.problems.files import problem_to_data
from verifiers.certify.problems.problem import BarrierProblem

from .methods import METHODS, SOUND_METHODS
from .sampling import SamplingReport, sampling_validate

FORMAT = "barrier-shield certificate 1"


def barrier_from_data(data: dict[str, Any]) -> BoundedBarrier:
    """The barrier a certificate's ``barrier`` entry describes."""
    if data.get("kind") == "network":
        layers = tuple((np.array(layer["weight"]), np.array(layer["bias"]))
                       for layer in data["layers"])  # fmt: skip
        return NetworkBarrier(MLP(layers, data["activation"]))
    if data.get("kind") == "polynomial":
        terms = {tuple(e): float(c) for e, c in data["terms"]}
        return PolynomialBarrier(Polynomial(int(data["n_vars"]), terms))
    raise ValueError(f"unknown barrier kind {data.get('kind')!r}: network or polynomial")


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


def certify(
    problem: BarrierProblem,
    method: str,
    seed: int = 0,
    time_limit: float = 60.0,
    recheck_samples: int = 1_000_000,
    **options: Any,
) -> dict[str, Any]:
    """Run ``method`` on ``problem`` and return the certificate (module docstring).

    ``options`` go to the learner loop (:func:`verifiers.certify.cegis.synthesise`) for ``bounds``
    and ``sampling``, and to :func:`verifiers.certify.sos.synthesis.sos_certify` for ``sos``.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    data: dict[str, Any] = {"format": FORMAT, "problem": problem_to_data(problem),
                            "method": method, "seed": seed}  # fmt: skip
    began = time.perf_counter()
    if method == "sos":
        data.update(_sos(problem, seed, time_limit, **options))
    else:
        data.update(_learned(problem, method, seed, time_limit, **options))
    data["timings"].setdefault("total_seconds", time.perf_counter() - began)
    sampling = data.get("sampling") or {}
    refuted = any(c.get("status") == "refuted" for name, c in data["conditions"].items()
                  if name != "inside_domain")  # fmt: skip
    data["validated"] = (bool(sampling) and not refuted and all(
        c["violation_bound"] is not None for c in sampling["conditions"].values()))  # fmt: skip
    data["certified"] = bool(data["certified"]) and method in SOUND_METHODS
    if (data["certified"] or data["validated"]) and recheck_samples:
        barrier = barrier_from_data(data["barrier"])
        data["recheck"] = recheck(problem, barrier, data["alpha"], data["epsilon"],
                                  recheck_samples, seed)  # fmt: skip
    return data


def _sos(problem: BarrierProblem, seed: int, time_limit: float, **options: Any) -> dict:
    from verifiers.certify.sos.synthesis import sos_certify

    if problem.inputs or problem.polynomial_field is None:
        return {"certified": False, "applicable": False, "alpha": 0.0, "epsilon": 0.0,
                "barrier": None,
                "reason": "SOS needs an autonomous system with a polynomial field",
                "timings": {"learner_seconds": 0.0, "verifier_seconds": 0.0},
                "conditions": {}, "counterexamples": []}  # fmt: skip
    result = sos_certify(problem, seed=seed, time_limit=time_limit, **options)
    checks = {c.name: {"min_eigenvalue": c.min_eigenvalue, "residual": c.residual,
                       "proven": c.proven} for c in result.checks}  # fmt: skip
    return {
        "certified": result.certified,
        "alpha": result.alpha,
        "epsilon": result.epsilon,
        "barrier": PolynomialBarrier(result.barrier).describe() if result.barrier else None,
        "conditions": checks,
        "sos": {
            "degree": result.degree,
            "gram_sizes": result.gram_sizes,
            "multipliers": {
                name: PolynomialBarrier(p).describe()["terms"]
                for name, p in result.multipliers.items()
            },
            "attempts": [vars(a) for a in result.attempts],
        },
        "sampling": _sampling_data(result.sampling) if result.sampling else None,
        "timings": {"learner_seconds": 0.0, "verifier_seconds": result.seconds},
        "counterexamples": [],
    }


def _learned(
    problem: BarrierProblem, method: str, seed: int, time_limit: float, **options: Any
) -> dict:
    from .cegis import synthesise  # torch: imported only when a barrier is learned

    result = synthesise(problem, method=method, seed=seed, time_limit=time_limit, **options)
    conditions = {}
    for name, proof in (result.proofs or {}).items():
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
    return {
        "certified": result.certified,
        "alpha": result.alpha,
        "epsilon": result.epsilon,
        "barrier": result.barrier.describe(),
        "iterations": result.iterations,
        "conditions": conditions,
        "sampling": _sampling_data(result.sampling),
        "timings": {
            "learner_seconds": result.learner_seconds,
            "verifier_seconds": result.verifier_seconds,
        },
        "counterexamples": [{"condition": c, "point": p} for c, p in result.counterexamples],
    }
