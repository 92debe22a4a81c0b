"""The learner-verifier loop (FOSSIL's CEGIS, SBF-DRL's learner and validator): train a
barrier on samples, look for counterexamples, add them to the training data, and repeat until
a verifier certifies the barrier or the iterations run out.

Each iteration trains, then runs the sampling validator (cheap, and it finds most counterexamples);
only a barrier it finds no counterexample to goes to the sound verifier of the chosen method:
``bounds`` (branch and bound, :mod:`verifiers.certify.bounds.branch_and_bound`), ``sos`` (the
polynomial's SOS certificate, :mod:`verifiers.certify.sos.synthesis`) or ``sampling`` (no sound
verifier: the sampling bound is the whole evidence). Counterexamples join the data with jittered
copies around them, so that the learner sees their neighbourhood.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from verifiers.certify.bounds.barrier_models import BoundedBarrier, PolynomialBarrier
from verifiers.certify.bounds.branch_and_bound import ConditionProof, prove_barrier
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.sos.synthesis import SOSResult, sos_certify

from .learner import LossWeights, make_model, train
from .methods import METHODS
from .sampling import SamplingReport, sampling_validate

_REGIONS = {"initial": "initial", "unsafe": "unsafe", "flow": "domain"}


@dataclass
class CEGISResult:
    """The loop's outcome.

    Attributes:
        barrier: the last barrier trained.
        certified: the chosen method certified it (for ``sampling``: no counterexample).
        method, kind: the verifier and the barrier kind.
        iterations: the iterations run.
        learner_seconds, verifier_seconds: time spent training and verifying.
        sampling: the last sampling report.
        alpha, epsilon: the flow condition's rate (1/s) and the initial/unsafe margin verified.
        proofs: the branch and bound's proofs (method ``bounds``), else None.
        sos: the SOS result (method ``sos``), else None.
        counterexamples: ``(condition, point)`` of every counterexample added, in order.
    """

    barrier: BoundedBarrier
    certified: bool
    method: str
    kind: str
    iterations: int
    learner_seconds: float
    verifier_seconds: float
    sampling: SamplingReport
    alpha: float
    epsilon: float
    proofs: dict[str, ConditionProof] | None = None
    sos: SOSResult | None = None
    counterexamples: list[tuple[str, list[float]]] = field(default_factory=list)


def _sample_data(
    problem: BarrierProblem, rng: np.random.Generator, samples: int
) -> dict[str, np.ndarray]:
    return {
        "initial": problem.initial.sample(samples, rng, problem.domain),
        "unsafe": problem.unsafe.sample(samples, rng, problem.domain),
        "domain": problem.domain.sample(2 * samples, rng),
    }


def _neighbourhood(
    problem: BarrierProblem, point: np.ndarray, rng: np.random.Generator, count: int = 32
) -> np.ndarray:
    """``point`` and jittered copies (2 % of the domain's widths), kept in the domain."""
    span = problem.domain.high - problem.domain.low
    copies = point + rng.normal(scale=0.02 * span, size=(count, problem.dim))
    return np.vstack([point, np.clip(copies, problem.domain.low, problem.domain.high)])


def synthesise(
    problem: BarrierProblem,
    kind: str = "network",
    method: str = "bounds",
    seed: int = 0,
    iterations: int = 10,
    samples: int = 2000,
    epochs: int = 400,
    weights: LossWeights | None = None,
    epsilon: float = 1e-3,
    verify_samples: int = 20_000,
    time_limit: float = 60.0,
    **model_options: object,
) -> CEGISResult:
    """Run the loop (module docstring).

    Args:
        kind: ``network`` or ``polynomial`` (with ``model_options``: ``hidden`` and
            ``activation``, or ``degree``).
        method: ``bounds``, ``sos`` (polynomial barriers of autonomous polynomial systems) or
            ``sampling``.
        samples: training points per set (twice as many on the domain) at the start.
        epochs: Adam steps per iteration.
        weights: the losses' margins and the rate ``alpha``.
        epsilon: the strict margin the certificate states on the initial and unsafe sets.
        verify_samples: the sampling validator's samples per condition.
        time_limit: seconds for the whole loop (the verifier gets what is left).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if iterations < 1 or samples < 1 or epochs < 1 or time_limit <= 0:
        raise ValueError("need iterations, samples and epochs >= 1 and a time_limit > 0 s")
    if method == "sos" and kind != "polynomial":
        raise ValueError("the sos method certifies polynomial barriers: use kind='polynomial'")
    weights = weights or LossWeights()
    began = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = make_model(problem, kind, **model_options)
    data = _sample_data(problem, rng, samples)
    learner = verifier = 0.0
    found: list[tuple[str, list[float]]] = []
    result = None
    for iteration in range(1, iterations + 1):
        started = time.perf_counter()
        tensors = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in data.items()}
        train(model, problem, tensors, weights, epochs)
        barrier = model.export()
        learner += time.perf_counter() - started
        started = time.perf_counter()
        sampling = sampling_validate(problem, barrier, barrier.gradient, rng, verify_samples,
                                     epsilon, weights.alpha)  # fmt: skip
        bad = {n: c.counterexamples[:5] for n, c in sampling.conditions.items() if not c.holds}
        proofs, sos = None, None
        certified = False
        if not bad and method == "sampling":
            certified = True
        elif not bad and method == "bounds":
            remaining = max(time_limit - (time.perf_counter() - began), 1.0)
            proofs = prove_barrier(problem, barrier, weights.alpha, epsilon,
                                   time_limit=remaining)  # fmt: skip
            certified = all(p.proven for n, p in proofs.items() if n != "inside_domain") and (
                {"initial", "unsafe", "flow"} <= set(proofs)
            )
            bad = {n: p.counterexample[None] for n, p in proofs.items()
                   if p.counterexample is not None and n != "inside_domain"}  # fmt: skip
        elif not bad and method == "sos":
            assert isinstance(barrier, PolynomialBarrier)
            sos = sos_certify(problem, barrier.polynomial, rates=(weights.alpha,),
                              epsilon=epsilon, samples=verify_samples, seed=seed)  # fmt: skip
            certified = sos.certified
        verifier += time.perf_counter() - started
        result = CEGISResult(barrier, certified, method, kind, iteration, learner, verifier,
                             sampling, weights.alpha, epsilon, proofs, sos, found)  # fmt: skip
        if certified or time.perf_counter() - began > time_limit:
            break
        for name, points in bad.items():
            for point in points:
                found.append((name, point.tolist()))
                region = _REGIONS[name]
                data[region] = np.vstack([data[region], _neighbourhood(problem, point, rng)])
        # fresh samples every round, so the learner does not overfit the first draw
        fresh = _sample_data(problem, rng, samples // 4)
        data = {k: np.vstack([v, fresh[k]]) for k, v in data.items()}
    assert result is not None
    return result
