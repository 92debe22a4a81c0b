"""Branch and bound: it proves valid barriers (SOS ones, independently of SOS), refutes invalid
ones with points that really violate, gives up honestly on a budget, and its barrier bounds
contain every sampled value and gradient (hypothesis over boxes)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra.expressions import VectorField
from verifiers.certify.algebra.polynomial import Polynomial
from verifiers.certify.bounds.barrier_models import NetworkBarrier, PolynomialBarrier
from verifiers.certify.bounds.branch_and_bound import flow_lower_bound, prove_barrier
from verifiers.certify.bounds.network import MLP
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.problems.problem import BarrierProblem
from verifiers.certify.problems.sets import Ball, Box
from verifiers.certify.sos.synthesis import sos_certify


@pytest.fixture(scope="module")
def sos_barriers():
    """SOS-certified barriers of three polynomial problems: ``name -> (barrier, alpha)``."""
    found = {}
    for name in ("jet_engine", "barr_3", "hi_ord_4"):
        result = sos_certify(problem(name), samples=2000)
        assert result.certified
        found[name] = (PolynomialBarrier(result.barrier), result.alpha, result.epsilon)
    return found


@pytest.mark.parametrize("name", ["jet_engine", "barr_3", "hi_ord_4"])
def test_bounds_prove_the_sos_barriers_independently(sos_barriers, name):
    barrier, alpha, epsilon = sos_barriers[name]
    proofs = prove_barrier(problem(name), barrier, alpha, epsilon / 2)
    assert all(proofs[c].proven for c in ("initial", "unsafe", "flow")), proofs


@pytest.mark.parametrize("name", ["jet_engine", "barr_3"])
def test_a_flipped_or_shifted_barrier_is_refuted_with_a_real_counterexample(sos_barriers, name):
    barrier, alpha, epsilon = sos_barriers[name]
    system = problem(name)
    for broken, condition in ((-barrier.polynomial, "initial"),
                              (barrier.polynomial + 100.0, "unsafe")):  # fmt: skip
        proofs = prove_barrier(system, PolynomialBarrier(broken), alpha, epsilon)
        proof = proofs[condition]
        assert proof.status == "refuted"
        point = proof.counterexample[None]
        value = broken(point)[0]
        if condition == "initial":
            assert system.initial.contains(point)[0] and value < epsilon
        else:
            assert system.unsafe.contains(point)[0] and value > -epsilon


def _disc_problem(field: list[str], unsafe: Ball) -> BarrierProblem:
    """The plane's box [-2, 2]^2, the initial disc of radius 0.3 at the origin, ``x' = field``."""
    return BarrierProblem("disc", Box([-2.0, -2.0], [2.0, 2.0]), Ball([0.0, 0.0], 0.3), unsafe,
                          VectorField.parse(field, "xy"))  # fmt: skip


@pytest.mark.parametrize(("field", "holds"), [(["-x", "-y"], True), (["x", "y"], False)])
def test_the_flow_condition_is_proven_or_refuted_where_the_barrier_is_non_negative(field, holds):
    """B = 1 - |x|^2 with alpha = 1: under x' = -x the margin 1 + |x|^2 holds; under x' = x
    it is 1 - 3|x|^2, negative in the ring 1/3 < |x|^2 <= 1 where B >= 0."""
    system = _disc_problem(field, Ball([1.5, 1.5], 0.3))
    x, y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)
    barrier = PolynomialBarrier(1.0 - x**2 - y**2)
    proofs = prove_barrier(system, barrier, 1.0, 1e-3)
    assert proofs["initial"].proven and proofs["unsafe"].proven
    assert proofs["flow"].proven == holds
    if not holds:
        point = proofs["flow"].counterexample
        radius = float((point**2).sum())
        assert 1 / 3 < radius <= 1.0  # B >= 0 there, and the margin is negative


def test_a_budget_too_small_gives_undecided_not_proven(sos_barriers):
    barrier, alpha, epsilon = sos_barriers["hi_ord_4"]
    proofs = prove_barrier(problem("hi_ord_4"), barrier, alpha, epsilon / 2, max_boxes=50)
    assert proofs["flow"].status == "undecided" and not proofs["flow"].proven


@pytest.mark.parametrize(("radius2", "inside"), [(1.0, True), (5.0, False)])
def test_inside_domain_is_proven_exactly_when_the_barrier_is_negative_on_the_boundary(
    radius2, inside
):
    """x' = -x on [-2, 2]^2 with B = r^2 - |x|^2: every condition holds for both radii; the
    disc {B >= 0} lies inside the domain for r^2 = 1 and reaches past its faces for r^2 = 5
    (the unsafe disc is moved out of the way)."""
    system = _disc_problem(["-x", "-y"], Ball([1.8, 1.8], 0.1))
    x, y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)
    proofs = prove_barrier(system, PolynomialBarrier(radius2 - x**2 - y**2), 1.0, 1e-3)
    assert all(proofs[c].proven for c in ("initial", "unsafe", "flow"))
    assert proofs["inside_domain"].proven == inside
    if not inside:  # a point of a face where B >= 0
        point = proofs["inside_domain"].counterexample
        assert np.isclose(np.abs(point).max(), 2.0) and radius2 - (point**2).sum() >= 0


def _random_network(seed: int, activation: str) -> NetworkBarrier:
    rng = np.random.default_rng(seed)
    sizes = [2, 12, 12, 1]
    layers = tuple((rng.normal(size=(o, i)) / np.sqrt(i), rng.normal(size=o) * 0.5)
                   for i, o in itertools.pairwise(sizes))  # fmt: skip
    return NetworkBarrier(MLP(layers, activation))


def _assert_bounds_contain_samples(barrier, seed: int, width: float) -> None:
    """Value, gradient and Hessian bounds on 4 random boxes of the given width in [-2, 2]^2
    contain the values, gradients and (central-difference) Hessians at 400 samples of each."""
    rng = np.random.default_rng(seed + 1)
    low = rng.uniform(-2, 2 - width, size=(4, 2))
    high = low + width
    v_low, v_high, g_low, g_high = barrier.value_and_gradient_bounds(low, high)
    h_low, h_high = barrier.hessian_bounds(low, high)
    step = 1e-5
    for k in range(4):
        points = rng.uniform(low[k] + step, high[k] - step, size=(400, 2))
        values, gradients = barrier(points), barrier.gradient(points)
        assert (values >= v_low[k]).all() and (values <= v_high[k]).all()
        assert (gradients >= g_low[k]).all() and (gradients <= g_high[k]).all()
        differences = [barrier.gradient(points + step * e) - barrier.gradient(points - step * e)
                       for e in np.eye(2)]  # fmt: skip
        hessians = np.stack(differences, axis=2) / (2 * step)
        slack = 1e-5 * (1 + np.abs(hessians).max())
        assert (hessians >= h_low[k] - slack).all() and (hessians <= h_high[k] + slack).all()


@given(st.integers(0, 10_000), st.sampled_from(["tanh", "softplus"]), st.floats(0.01, 1.5))
def test_network_value_and_gradient_bounds_contain_every_sample(seed, activation, width):
    _assert_bounds_contain_samples(_random_network(seed, activation), seed, width)


@given(st.integers(0, 10_000), st.floats(0.01, 1.0))
def test_the_flow_lower_bound_holds_on_barr_2_and_the_controlled_unicycle(seed, width):
    rng = np.random.default_rng(seed)
    for name, dim in (("barr_2", 2), ("unicycle_obstacle", 3)):
        system = problem(name)
        sizes = [dim, 10, 1]
        layers = tuple((rng.normal(size=(o, i)), rng.normal(size=o))
                       for i, o in itertools.pairwise(sizes))  # fmt: skip
        barrier = NetworkBarrier(MLP(layers, "tanh"))
        span = system.domain.high - system.domain.low
        low = rng.uniform(system.domain.low, system.domain.high - width * span, size=(3, dim))
        high = low + width * span
        bound = flow_lower_bound(system, barrier, 0.5)(low, high)
        for k in range(3):
            points = rng.uniform(low[k], high[k], size=(300, dim))
            values = barrier(points)
            margin = system.lie_derivative(barrier.gradient(points), points) + 0.5 * values
            relevant = values >= 0
            assert (margin[relevant] >= bound[k]).all()


@given(st.integers(0, 10_000), st.floats(0.01, 1.0))
def test_a_vehicle_that_can_stand_still_proves_the_flow_on_every_box(seed, width):
    """The controlled unicycle has no drift and may stop (``u = 0`` is in its input box): on
    ``{B >= 0}``, ``sup_u L + alpha B >= 0`` for every barrier, and the bound proves it exactly
    (no round-off below zero)."""
    rng = np.random.default_rng(seed)
    system = problem("unicycle_obstacle")
    layers = tuple((rng.normal(size=(o, i)), rng.normal(size=o))
                   for i, o in itertools.pairwise([3, 10, 1]))  # fmt: skip
    span = system.domain.high - system.domain.low
    low = rng.uniform(system.domain.low, system.domain.high - width * span, size=(5, 3))
    bound = flow_lower_bound(system, NetworkBarrier(MLP(layers, "tanh")), 0.5)(
        low, low + width * span
    )
    assert (bound >= 0.0).all()


@given(st.integers(0, 10_000), st.floats(0.01, 1.0))
def test_polynomial_barrier_bounds_contain_every_sample(seed, width):
    c = np.random.default_rng(seed).normal(size=5)
    x, y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)
    barrier = PolynomialBarrier(c[0] + c[1] * x * y + c[2] * x**3 + c[3] * y**2 + c[4] * x**2 * y)
    _assert_bounds_contain_samples(barrier, seed, width)
