"""Polynomials: evaluation against the closed form, arithmetic and derivatives against
evaluation and finite differences, and interval bounds that contain every sampled value."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.certify.algebra.polynomial import Polynomial

x, y = Polynomial.variable(0, 2), Polynomial.variable(1, 2)

coefficients = st.floats(-3, 3, allow_nan=False).filter(lambda c: c != 0)
terms = st.dictionaries(st.tuples(st.integers(0, 4), st.integers(0, 4)), coefficients, max_size=6)
polynomials = terms.map(lambda t: Polynomial(2, t))
points = st.tuples(st.floats(-2, 2), st.floats(-2, 2)).map(np.array)


def test_the_darboux_field_evaluates_as_written():
    field = y + 2 * x * y  # barr_1's x' = y + 2xy
    pts = np.array([[0.5, -1.0], [1.5, 2.0]])
    np.testing.assert_allclose(field(pts), pts[:, 1] + 2 * pts[:, 0] * pts[:, 1])
    assert field.degree == 2


@given(polynomials, polynomials, points)
def test_sums_and_products_evaluate_as_the_sums_and_products_of_values(p, q, point):
    np.testing.assert_allclose((p + q)(point), p(point) + q(point), atol=1e-9)
    np.testing.assert_allclose((p * q)(point), p(point) * q(point), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose((p - 2.0)(point), p(point) - 2.0, atol=1e-9)


@given(polynomials, points, st.integers(0, 1))
def test_the_derivative_matches_central_differences(p, point, index):
    step = np.zeros(2)
    step[index] = 1e-5
    numeric = (p(point + step) - p(point - step)) / 2e-5
    np.testing.assert_allclose(p.derivative(index)(point), numeric, rtol=1e-5, atol=1e-4)


@given(
    polynomials,
    st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    st.tuples(st.floats(0, 2), st.floats(0, 2)),
)
def test_interval_bounds_contain_every_value_on_the_box(p, corner, size):
    low = np.array(corner)
    high = low + np.array(size)
    lower, upper = p.interval(low, high)
    samples = np.random.default_rng(0).uniform(low, high, size=(400, 2))
    grid = np.stack(np.meshgrid(np.linspace(low[0], high[0], 9),
                                np.linspace(low[1], high[1], 9)), -1).reshape(-1, 2)  # fmt: skip
    values = p(np.vstack([samples, grid]))
    assert (values >= lower).all() and (values <= upper).all()


def test_misuse_says_what_is_wrong():
    with pytest.raises(ValueError, match="non-negative"):
        Polynomial(2, {(1, -1): 1.0})
    with pytest.raises(ValueError, match="variables"):
        x + Polynomial.variable(0, 3)
    with pytest.raises(ValueError, match="shape"):
        x(np.zeros((3, 3)))
