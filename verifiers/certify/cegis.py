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
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import torch

from verifiers.certify.bounds.barrier_models import BoundedBarrier, PolynomialBarrier
from verifiers.certify.bounds.branch_and_bound import ConditionProof, prove_barrier
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.sos.synthesis import SOSResult, sos_certify

from .learner import LossWeights, make_model, train
from .methods import METHODS
from .sampling import SamplingReport, sampling_validate
from .threads import single_threaded

_REGIONS = {"initial": "initial", "unsafe": "unsafe", "flow": "domain", "held": "domain"}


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
        time_limit_hit: the safety stop ended the loop before a verdict (the barrier is the
            last one trained; what was reached is in ``iterations`` and ``proofs``).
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
    time_limit_hit: bool = False


def _sample_data(
    problem: BarrierProblem, rng: np.random.Generator, samples: int, faces: bool
) -> dict[str, np.ndarray]:
    data = {
        "initial": problem.initial.sample(samples, rng, problem.domain),
        "unsafe": problem.unsafe.sample(samples, rng, problem.domain),
        "domain": problem.domain.sample(2 * samples, rng),
    }
    if faces:  # points on the domain's faces: one coordinate at one of its ends
        points = problem.domain.sample(samples, rng)
        rows, axis = np.arange(samples), rng.integers(problem.dim, size=samples)
        high = rng.random(samples) < 0.5
        points[rows, axis] = np.where(high, problem.domain.high[axis], problem.domain.low[axis])
        kinds = np.array([problem.face_kind(int(a), bool(h))
                          for a, h in zip(axis, high, strict=True)])  # fmt: skip
        data["faces"] = points[kinds == "outside"]
        data["inside_faces"] = points[kinds == "inside"]
    return data


def _face_region(problem: BarrierProblem, point: np.ndarray) -> str:
    """The data a face's counterexample joins: ``inside_faces`` for a point on an ``inside``
    face, else ``faces``."""
    domain = problem.domain
    for axis in range(problem.dim):
        for high, end in ((False, domain.low[axis]), (True, domain.high[axis])):
            if point[axis] == end and problem.face_kind(axis, high) == "inside":
                return "inside_faces"
    return "faces"


def _neighbourhood(
    problem: BarrierProblem, point: np.ndarray, rng: np.random.Generator, count: int = 32
) -> np.ndarray:
    """``point`` and jittered copies (2 % of the domain's widths), kept in the domain."""
    span = problem.domain.high - problem.domain.low
    copies = point + rng.normal(scale=0.02 * span, size=(count, problem.dim))
    return np.vstack([point, np.clip(copies, problem.domain.low, problem.domain.high)])


def _prefixed(say: Callable[[str], None], prefix: str, text: str) -> None:
    say(prefix + text)


@single_threaded()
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
    verify_boxes: int = 400_000,
    time_limit: float = 60.0,
    progress: Callable[[str], None] | None = None,
    require_invariant: bool = False,
    **model_options: object,
) -> CEGISResult:
    """Run the loop (module docstring).

    Every decision counts (rounds, epochs, samples, boxes), so a seed gives the same verdict
    and barrier on any machine under any load; ``time_limit`` is a safety stop only: when it is
    hit, the loop ends with what it had reached and says so (``time_limit_hit``).

    Args:
        kind: ``network`` or ``polynomial`` (with ``model_options``: ``hidden`` and
            ``activation``, or ``degree``).
        method: ``bounds``, ``sos`` (polynomial barriers of autonomous polynomial systems) or
            ``sampling``.
        iterations: the most rounds of training and verification.
        samples: training points per set (twice as many on the domain) at the start.
        epochs: Adam steps per round.
        weights: the losses' margins and the rate ``alpha``.
        epsilon: the strict margin the certificate states on the initial and unsafe sets.
        verify_samples: the sampling validator's samples per condition.
        verify_boxes: the branch and bound's box budget per condition and round (``bounds``).
        time_limit: seconds before the safety stop.
        progress: called with a one-line description of each stage.
        require_invariant: certify only a barrier whose ``{B >= 0}`` is proven inside the
            domain (``bounds``): the learner is also trained to ``B <= -margin`` on the
            domain's faces, and the faces' counterexamples are fed back like the others'.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if iterations < 1 or samples < 1 or epochs < 1 or verify_boxes < 1 or not time_limit > 0:
        raise ValueError("need iterations, samples, epochs and verify_boxes >= 1 and a "
                         "time_limit > 0 s")  # fmt: skip
    if method == "sos" and kind != "polynomial":
        raise ValueError("the sos method certifies polynomial barriers: use kind='polynomial'")
    weights = weights or LossWeights()
    deadline = time.perf_counter() + time_limit
    say = progress or (lambda _: None)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = make_model(problem, kind, **model_options)
    data = _sample_data(problem, rng, samples, require_invariant)
    needed = {"initial", "unsafe", "flow"} | ({"inside_domain"} if require_invariant else set())
    needed |= {"held"} if problem.held_input is not None else set()
    learner = verifier = 0.0
    found: list[tuple[str, list[float]]] = []
    result = None
    for iteration in range(1, iterations + 1):
        started = time.perf_counter()
        say(f"round {iteration} of {iterations}: training ({epochs} epochs)")
        tensors = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in data.items()}
        stopped = train(model, problem, tensors, weights, epochs, deadline=deadline).stopped
        barrier = model.export()
        learner += time.perf_counter() - started
        started = time.perf_counter()
        proofs, sos = None, None
        certified = False
        sampling = SamplingReport()
        bad: dict[str, np.ndarray] = {}
        if not stopped:
            say(f"round {iteration} of {iterations}: searching for counterexamples")
            sampling = sampling_validate(problem, barrier, barrier.gradient, rng, verify_samples,
                                         epsilon, weights.alpha, deadline=deadline)  # fmt: skip
            stopped = sampling.stopped
            bad = {n: c.counterexamples[:5] for n, c in sampling.conditions.items() if not c.holds}
        if not stopped and not bad and method == "sampling":
            certified = True
        elif not stopped and not bad and method == "bounds":
            tell = partial(_prefixed, say, f"round {iteration}: ")
            proofs = prove_barrier(problem, barrier, weights.alpha, epsilon,
                                   max_boxes=verify_boxes, deadline=deadline,
                                   progress=tell)  # fmt: skip
            stopped = any(p.time_limit_hit for p in proofs.values())
            certified = not stopped and needed <= set(proofs) and all(
                proofs[n].proven for n in needed)  # fmt: skip
            bad = {n: p.counterexample[None] for n, p in proofs.items()
                   if p.counterexample is not None and n in needed}  # fmt: skip
        elif not stopped and not bad and method == "sos":
            assert isinstance(barrier, PolynomialBarrier)
            sos = sos_certify(problem, barrier.polynomial, rates=(weights.alpha,),
                              epsilon=epsilon, samples=verify_samples, seed=seed,
                              time_limit=max(deadline - time.perf_counter(), 0.0),
                              progress=say)  # fmt: skip
            stopped = sos.time_limit_hit
            certified = sos.certified
        verifier += time.perf_counter() - started
        stopped = stopped or time.perf_counter() > deadline
        result = CEGISResult(barrier, certified, method, kind, iteration, learner, verifier,
                             sampling, weights.alpha, epsilon, proofs, sos, found,
                             time_limit_hit=stopped and not certified)  # fmt: skip
        if certified or stopped:
            break
        for name, points in bad.items():
            for point in points:
                found.append((name, point.tolist()))
                region = _face_region(problem, point) if name == "inside_domain" else _REGIONS[name]
                data[region] = np.vstack([data[region], _neighbourhood(problem, point, rng)])
        # fresh samples every round, so the learner does not overfit the first draw
        fresh = _sample_data(problem, rng, samples // 4, require_invariant)
        data = {k: np.vstack([v, fresh[k]]) for k, v in data.items()}
    assert result is not None
    return result
