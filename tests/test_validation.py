"""The sampling validator: a valid barrier passes with the stated bound, invalid ones (sign
flipped, shifted, too fast a rate) are caught with counterexamples that really violate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Ball, Box
from verifiers.certify.sampling import condition_margins, sampling_validate

# x' = -x in the plane: every trajectory shrinks towards the origin
CONTRACTION = BarrierProblem(
    "contraction",
    Box([-2.0, -2.0], [2.0, 2.0]),
    Ball([0.0, 0.0], 0.5),
    Ball([1.5, 1.5], 0.3),
    VectorField.parse(["-x", "-y"], "xy"),
)


# x' = x: every trajectory grows away from the origin, so B = 1 - |x|^2 decreases
EXPANSION = BarrierProblem(
    "expansion",
    Box([-2.0, -2.0], [2.0, 2.0]),
    Ball([0.0, 0.0], 0.3),
    Ball([1.5, 1.5], 0.3),
    VectorField.parse(["x", "y"], "xy"),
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
    [("sign flipped", 1.0, "initial"), ("shifted", 1.0, "unsafe"), ("expanding", 1.0, "flow")],
)
def test_invalid_barriers_are_caught_with_real_counterexamples(case, alpha, broken):
    system = CONTRACTION
    if case == "sign flipped":
        b, g = disc_barrier()
        barrier, gradient = (lambda x: -b(x)), (lambda x: -g(x))
    elif case == "shifted":
        barrier, gradient = disc_barrier(4.0)  # B >= 0 reaches into the unsafe disc
    else:  # x' = x: the margin 1 - 3|x|^2 < 0 where 1/3 < |x|^2 < 1, inside B >= 0
        system = EXPANSION
        barrier, gradient = disc_barrier()
    report = sampling_validate(system, barrier, gradient, np.random.default_rng(1),
                               samples=2000, alpha=alpha)  # fmt: skip
    condition = report.conditions[broken]
    assert not condition.holds and condition.violation_bound is None
    region, margin = condition_margins(system, barrier, gradient, 0.0, alpha)[broken]
    assert (margin(condition.counterexamples) < 0).all()
    assert region.contains(condition.counterexamples).all()
    if broken == "flow":  # a flow counterexample lies where B >= 0, and really violates
        points = condition.counterexamples
        lie = (gradient(points) * system.field(points)).sum(axis=1)
        assert (barrier(points) >= 0).all() and (lie + alpha * barrier(points) < 0).all()


def test_the_flow_condition_binds_only_where_the_barrier_is_non_negative():
    """x' = -x with B = 0.25 - |x|^2 and alpha = 10: the margin 10 (0.25 - |x|^2) + 2|x|^2 is
    negative where |x|^2 > 0.3125, but B < 0 there, so the condition holds."""
    barrier, gradient = disc_barrier(0.25)
    report = sampling_validate(CONTRACTION, barrier, gradient, np.random.default_rng(3),
                               samples=2000, alpha=10.0)  # fmt: skip
    assert report.conditions["flow"].holds


def test_the_adversarial_search_finds_a_violation_uniform_sampling_misses():
    """x' = x with B = 1 - |x|^2 and alpha = 200: the flow margin 200 - 202 |x|^2 is negative
    where B >= 0 only in the thin ring 0.990 < |x|^2 < 1 (0.2 % of the domain); local search from
    the worst uniform samples slides into it."""
    barrier, gradient = disc_barrier()
    kwargs = dict(samples=100, alpha=200.0)
    uniform = sampling_validate(EXPANSION, barrier, gradient, np.random.default_rng(0),
                                adversarial_starts=0, **kwargs)  # fmt: skip
    searched = sampling_validate(EXPANSION, barrier, gradient, np.random.default_rng(0),
                                 adversarial_starts=5, **kwargs)  # fmt: skip
    assert uniform.conditions["flow"].holds  # the ring was missed...
    found = searched.conditions["flow"]
    assert not found.holds  # ...and found
    radii = (found.counterexamples**2).sum(axis=1)
    assert ((radii > 0.99) & (radii < 1.0)).all()
    assert found.violation_bound is None and uniform.conditions["flow"].violation_bound
