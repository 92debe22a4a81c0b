"""The sampling validator: a valid barrier passes with the stated bound, invalid ones (sign
flipped, shifted, too fast a rate) are caught with counterexamples that really violate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from verifiers.expressions import VectorField
from verifiers.problems import BarrierProblem
from verifiers.sets import Ball, Box
from verifiers.validation import condition_margins, sampling_validate

# x' = -x in the plane: every trajectory shrinks towards the origin
CONTRACTION = BarrierProblem(
    "contraction",
    Box([-2.0, -2.0], [2.0, 2.0]),
    Ball([0.0, 0.0], 0.5),
    Ball([1.5, 1.5], 0.3),
    VectorField.parse(["-x", "-y"], "xy"),
)


def disc_barrier(radius2: float = 1.0):
    """``B = radius2 - |x|^2`` and its gradient."""
    return (lambda x: radius2 - (x**2).sum(axis=1)), (lambda x: -2 * x)


def test_a_valid_barrier_passes_with_the_stated_bound():
    barrier, gradient = disc_barrier()
    report = sampling_validate(CONTRACTION, barrier, gradient, np.random.default_rng(0),
                               samples=5000, epsilon=0.1)  # fmt: skip
    assert report.holds
    for condition in report.conditions.values():
        assert condition.violation_bound == pytest.approx(math.log(1e6) / 5000)
        assert condition.worst_margin >= 0


@pytest.mark.parametrize(
    "case, alpha, broken",
    [("sign flipped", 1.0, "initial"), ("shifted", 1.0, "unsafe"), ("too fast", 10.0, "flow")],
)
def test_invalid_barriers_are_caught_with_real_counterexamples(case, alpha, broken):
    if case == "sign flipped":
        b, g = disc_barrier()
        barrier, gradient = (lambda x: -b(x)), (lambda x: -g(x))
    elif case == "shifted":
        barrier, gradient = disc_barrier(4.0)  # B >= 0 reaches into the unsafe disc
    else:
        barrier, gradient = disc_barrier()  # 2|x|^2 + 10 (1 - |x|^2) < 0 for |x|^2 > 1.25
    report = sampling_validate(CONTRACTION, barrier, gradient, np.random.default_rng(1),
                               samples=2000, alpha=alpha)  # fmt: skip
    condition = report.conditions[broken]
    assert not condition.holds and condition.violation_bound is None
    region, margin = condition_margins(CONTRACTION, barrier, gradient, 0.0, alpha)[broken]
    assert (margin(condition.counterexamples) < 0).all()
    assert region.contains(condition.counterexamples).all()


def test_the_adversarial_search_finds_a_violation_uniform_sampling_misses():
    """B = 1 - |x|^2 with alpha = 2.3: the flow margin 2.3 - 0.3 |x|^2 is negative only where
    |x|^2 > 7.67, the domain's four corners (0.2 % of it); local search from the worst uniform
    samples slides there."""
    barrier, gradient = disc_barrier()
    kwargs = dict(samples=100, alpha=2.3)
    uniform = sampling_validate(CONTRACTION, barrier, gradient, np.random.default_rng(2),
                                adversarial_starts=0, **kwargs)  # fmt: skip
    searched = sampling_validate(CONTRACTION, barrier, gradient, np.random.default_rng(2),
                                 adversarial_starts=5, **kwargs)  # fmt: skip
    assert uniform.conditions["flow"].holds  # the corners were missed...
    found = searched.conditions["flow"]
    assert not found.holds  # ...and found
    assert (np.abs(found.counterexamples) > 1.9).all()
    assert found.violation_bound is None and uniform.conditions["flow"].violation_bound
