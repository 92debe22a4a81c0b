"""Interval arithmetic and text fields: every enclosure contains every sampled value of its
operation (hypothesis over random intervals and random boxes of every shipped problem), the
text fields agree with their polynomials, and anything outside the grammar is refused."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra import intervals
from verifiers.certify.algebra.derivatives import derivative, jacobian, jacobian_bounds
from verifiers.certify.algebra.expressions import Expression, VectorField
from verifiers.certify.algebra.intervals import Interval
from verifiers.certify.problems.catalogue import PROBLEMS, problem

ends = st.tuples(st.floats(-20, 20), st.floats(0, 15)).map(lambda t: (t[0], t[0] + t[1]))


def _samples(lo: float, hi: float, n: int = 400) -> np.ndarray:
    return np.concatenate([np.linspace(lo, hi, n), [lo, hi]])


def _encloses(result: Interval, values: np.ndarray) -> bool:
    return bool((result.lo <= values.min()) and (values.max() <= result.hi))


@given(ends, ends)
def test_arithmetic_encloses_every_value(a, b):
    x, y = Interval(*a), Interval(*b)
    xs, ys = np.meshgrid(_samples(*a, 60), _samples(*b, 60))
    assert _encloses(x + y, xs + ys)
    assert _encloses(x - y, xs - ys)
    assert _encloses(x * y, xs * ys)
    assert _encloses(2.5 - x * 3.0, 2.5 - xs * 3.0)
    if not (b[0] <= 0 <= b[1]):
        with np.errstate(over="ignore"):  # a tiny denominator: inf, which the bound holds
            assert _encloses(x / y, xs / ys)
    else:
        assert np.isinf((x / y).lo) and np.isinf((x / y).hi)


@given(ends, st.integers(0, 5))
def test_functions_and_powers_enclose_every_value(a, power):
    x, xs = Interval(*a), _samples(*a, 4000)
    assert _encloses(x**power, xs**power)
    assert _encloses(intervals.sin(x), np.sin(xs))
    assert _encloses(intervals.cos(x), np.cos(xs))
    assert _encloses(intervals.tanh(x), np.tanh(xs))
    if a[1] < 50:
        assert _encloses(intervals.exp(x), np.exp(xs))


def test_sine_reaches_its_extremes_only_when_they_are_inside():
    narrow = intervals.sin(Interval(0.1, 0.2))
    assert narrow.hi < 0.2 and narrow.lo > 0.09
    peak = intervals.sin(Interval(1.0, 2.0))
    assert peak.hi == 1.0


@given(st.sampled_from(sorted(PROBLEMS)), st.integers(0, 2**32 - 1), st.floats(0.01, 0.99))
def test_field_bounds_enclose_the_field_on_random_boxes(name, seed, scale):
    p = problem(name)
    rng = np.random.default_rng(seed)
    span = p.domain.high - p.domain.low
    low = rng.uniform(p.domain.low, p.domain.high - scale * span, size=(5, p.dim))
    high = low + scale * span * rng.uniform(0.1, 1.0, size=(5, p.dim))
    lower, upper = p.field.bounds(low, high)
    for k in range(5):
        points = rng.uniform(low[k], high[k], size=(500, p.dim))
        values = p.field(points)
        assert (values >= lower[k]).all() and (values <= upper[k]).all()


@pytest.mark.parametrize("name", ["barr_1", "barr_3", "jet_engine", "hi_ord_4"])
def test_polynomial_fields_agree_with_their_text(name):
    p = problem(name)
    points = p.domain.sample(200, np.random.default_rng(0))
    polynomials = p.polynomial_field
    assert polynomials is not None
    expected = np.stack([f(points) for f in polynomials], axis=1)
    np.testing.assert_allclose(p.field(points), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("__import__('os')", "calls must be one of"),
        ("x.real", "is not allowed"),
        ("x ** y", "non-negative integer"),
        ("x ** -1", "non-negative integer"),
        ("z + 1", "unknown name"),
        ("x // 2", "not allowed"),
        ("x +", "cannot parse"),
    ],
)
def test_anything_outside_the_grammar_is_refused(source, message):
    with pytest.raises(ValueError, match=message):
        Expression(source, ["x", "y"])


def test_a_field_needs_one_expression_per_variable_and_knows_what_is_polynomial():
    with pytest.raises(ValueError, match="one expression per distinct variable"):
        VectorField.parse(["x"], ["x", "y"])
    assert VectorField.parse(["x / (1 + y**2)", "x"], "xy").polynomials() is None
    assert VectorField.parse(["sin(x)", "x"], "xy").polynomials() is None
    polynomials = VectorField.parse(["x / 4 + pi", "-y"], "xy").polynomials()
    assert polynomials is not None
    assert polynomials[0](np.array([[2.0, 0.0]]))[0] == pytest.approx(0.5 + np.pi)


def _jacobian_at(p, points: np.ndarray) -> np.ndarray:
    """The symbolic Jacobian of the problem's field at points: ``(N, n, n)``."""
    columns = list(points.T)
    values = [np.broadcast_to(e.evaluate(columns, np), len(points)) for e in jacobian(p.field)]
    return np.stack(values, axis=1).reshape(-1, p.dim, p.dim)


@given(st.sampled_from(sorted(PROBLEMS)), st.integers(0, 2**32 - 1), st.floats(0.01, 0.5))
def test_the_jacobian_matches_differences_and_its_bounds_hold_on_boxes(name, seed, scale):
    p = problem(name)
    rng = np.random.default_rng(seed)
    points = p.domain.sample(20, rng)
    step = 1e-6 * (p.domain.high - p.domain.low)
    expected = np.stack([(p.field(points + step[k] * np.eye(p.dim)[k])
                          - p.field(points - step[k] * np.eye(p.dim)[k])) / (2 * step[k])
                         for k in range(p.dim)], axis=2)  # fmt: skip
    exact = _jacobian_at(p, points)
    np.testing.assert_allclose(exact, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
    span = p.domain.high - p.domain.low
    low = rng.uniform(p.domain.low, p.domain.high - scale * span, size=(3, p.dim))
    high = low + scale * span
    lower, upper = jacobian_bounds(p.field, low, high)
    for k in range(3):
        inside = rng.uniform(low[k], high[k], size=(200, p.dim))
        values = _jacobian_at(p, inside)
        assert (values >= lower[k]).all() and (values <= upper[k]).all()


def test_derivatives_follow_every_rule():
    cases = {"x**3 / (1 + y**2)": "3.0 * x ** 2 / (1 + y ** 2)", "exp(-x) * sin(y)": None,
             "tanh(2*x) - cos(x*y)": None}  # fmt: skip
    points = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    for source in cases:
        expression = Expression(source, ["x", "y"])
        for v, unit in (("x", np.array([1e-6, 0])), ("y", np.array([0, 1e-6]))):
            d = derivative(expression, v)
            numeric = (expression.evaluate(list((points + unit).T), np)
                       - expression.evaluate(list((points - unit).T), np)) / 2e-6  # fmt: skip
            np.testing.assert_allclose(d.evaluate(list(points.T), np) + 0 * numeric, numeric,
                                       rtol=1e-5, atol=1e-7)  # fmt: skip
    with pytest.raises(ValueError, match="unknown variable"):
        derivative(Expression("x", ["x"]), "z")
