"""The sampling validator of a barrier certificate: uniform and adversarial search for
counterexamples, with the confidence that a clean search reaches.

Conditions, for a barrier ``B`` (``B >= 0`` safe) of an autonomous system ``x' = f(x)`` and a
class-K rate ``alpha >= 0`` (linear), each as a margin that must be ``>= 0``:

- ``initial``: ``B(x) - epsilon`` on the initial set;
- ``unsafe``: ``-B(x) - epsilon`` on the unsafe set;
- ``flow``: ``grad B(x) . f(x) + alpha B(x)`` on the domain where ``B(x) >= 0`` (for a
  control-affine system, with the best input), so that along trajectories ``B`` decays no faster
  than ``exp(-alpha t)`` while it is non-negative: a trajectory that starts with
  ``B >= epsilon > 0`` never reaches ``B = 0`` while it stays in the domain. The margin is
  ``max(that, -B)``: negative exactly where ``B > 0`` and the condition fails. Disturbances
  take their worst value;
- ``held`` (a problem with a held input): the flow condition with the input held there, so
  that a shield holding it over a step of any length keeps ``B >= 0`` (sampled data).

Sampling proves nothing; it bounds. When ``N`` i.i.d. uniform samples of a condition's set show
no violation, the probability that a uniform point of it violates the condition is at most
``ln(1 / delta) / N`` with confidence ``1 - delta``. The adversarial search (L-BFGS-B from the
worst samples, within the set's bounding box) hunts for the counterexamples that uniform
sampling misses; a condition with any counterexample has no bound.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import StateSet

Barrier = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ConditionReport:
    """One condition's search.

    Attributes:
        name: ``initial``, ``unsafe`` or ``flow``.
        samples: the uniform samples drawn.
        worst_margin: the smallest margin seen (uniform and adversarial).
        counterexamples: ``(K, n)`` points with a negative margin, worst first (at most 20).
        violation_bound: ``ln(1/delta)/samples`` when nothing violated the condition, else
            None.
    """

    name: str
    samples: int
    worst_margin: float
    counterexamples: np.ndarray
    violation_bound: float | None

    @property
    def holds(self) -> bool:
        """No counterexample was found."""
        return len(self.counterexamples) == 0


@dataclass(frozen=True)
class SamplingReport:
    """The three conditions' searches, the confidence ``1 - delta`` of their bounds, and
    whether a deadline cut the search short (then it is no evidence either way)."""

    conditions: dict[str, ConditionReport] = field(default_factory=dict)
    delta: float = 1e-6
    stopped: bool = False

    @property
    def holds(self) -> bool:
        """No counterexample to any condition was found."""
        return all(c.holds for c in self.conditions.values())


def violation_bound(samples: int, delta: float) -> float:
    """``ln(1 / delta) / samples``: with confidence ``1 - delta``, the probability that a point
    drawn as the ``samples`` i.i.d. ones were violates the condition, when none of them did.

    (If that probability were ``p`` above the bound, ``samples`` clean draws would happen with
    probability ``(1 - p) ** samples <= exp(-p samples) < delta``.) ``ValueError`` unless
    ``samples >= 1`` and ``0 < delta < 1``."""
    if not (samples >= 1 and 0 < delta < 1):
        raise ValueError(f"need samples >= 1 and 0 < delta < 1, got {samples} and {delta}")
    return math.log(1 / delta) / samples


def condition_margins(
    problem: BarrierProblem,
    barrier: Barrier,
    gradient: Barrier,
    epsilon: float,
    alpha: float,
) -> dict[str, tuple[StateSet, Callable[[np.ndarray], np.ndarray]]]:
    """Each condition's set and margin function ``(N, n) -> (N,)`` (see the module docstring)."""

    def flow(x: np.ndarray, held: bool = False) -> np.ndarray:
        value = barrier(x)
        # the condition binds where B >= 0: max(m, -B) is negative exactly where B > 0 and
        # m < 0, and continuous (for the adversarial search)
        return np.maximum(problem.lie_derivative(gradient(x), x, held) + alpha * value, -value)

    margins = {
        "initial": (problem.initial, lambda x: barrier(x) - epsilon),
        "unsafe": (problem.unsafe, lambda x: -barrier(x) - epsilon),
        "flow": (problem.domain, flow),
    }
    if problem.held_input is not None:
        margins["held"] = (problem.domain, lambda x: flow(x, held=True))
    return margins


def _adversarial(
    margin: Callable[[np.ndarray], np.ndarray],
    region: StateSet,
    starts: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    deadline: float | None,
) -> np.ndarray:
    """Local minima of the margin from ``starts`` within the box (points of the set only), as
    many as the deadline (a ``time.perf_counter()`` value) leaves time for."""
    found = []
    for start in starts:
        if deadline is not None and time.perf_counter() > deadline:
            break
        result = minimize(
            lambda z: float(margin(z[None])[0]),
            start,
            method="L-BFGS-B",
            bounds=list(zip(low, high, strict=True)),
            options={"maxiter": 50},
        )
        if np.isfinite(result.fun):
            found.append(result.x)
    points = np.array(found).reshape(-1, len(low))
    return points[region.contains(points)] if len(points) else points


def sampling_validate(
    problem: BarrierProblem,
    barrier: Barrier,
    gradient: Barrier,
    rng: np.random.Generator,
    samples: int = 20_000,
    epsilon: float = 0.0,
    alpha: float = 1.0,
    delta: float = 1e-6,
    adversarial_starts: int = 10,
    deadline: float | None = None,
) -> SamplingReport:
    """Search every condition for counterexamples (see the module docstring).

    Args:
        barrier: ``(N, n) -> (N,)``; gradient: ``(N, n) -> (N, n)``.
        samples: uniform samples per condition; adversarial_starts: local searches from the
            worst of them (0: none).
        epsilon: the strict margin on the initial and unsafe sets; alpha: the class-K rate
            (1/s, > 0); delta: one minus the confidence of the bounds, in (0, 1).
        deadline: a ``time.perf_counter()`` value; past it the search stops (``stopped``).
    """
    if not (samples >= 1 and alpha >= 0 and 0 < delta < 1 and epsilon >= 0):
        raise ValueError("need samples >= 1, alpha >= 0, 0 < delta < 1 and epsilon >= 0")
    reports = {}
    for name, (region, margin) in condition_margins(
        problem, barrier, gradient, epsilon, alpha
    ).items():
        if deadline is not None and time.perf_counter() > deadline:
            return SamplingReport(reports, delta, stopped=True)
        points = region.sample(samples, rng, problem.domain)
        values = margin(points)
        candidates, scores = points, values
        if adversarial_starts:
            bounds = region.bounded_region(problem.domain)
            starts = points[np.argsort(values)[:adversarial_starts]]
            extra = _adversarial(margin, region, starts, bounds.low, bounds.high, deadline)
            if len(extra):
                candidates = np.vstack([points, extra])
                scores = np.concatenate([values, margin(extra)])
        violated = int((scores < 0).sum())
        bad = np.argsort(scores)[:violated][:20]
        reports[name] = ConditionReport(
            name,
            samples,
            float(scores.min()),
            candidates[bad],
            None if violated else violation_bound(samples, delta),
        )
    late = deadline is not None and time.perf_counter() > deadline
    return SamplingReport(reports, delta, stopped=late)
