"""Generated-Python evaluation of casadi SX functions agrees with casadi itself."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verifiers.cbf.fast_eval import compile_sx

X = ca.SX.sym("x", 3)
U = ca.SX.sym("u", 2)
EXPRESSIONS = ca.Function(
    "mixed",
    [X, U],
    [
        ca.vertcat(
            ca.sin(X[0]) * X[1] + 2.5,
            X[2] ** 2 - ca.cos(X[1]) / (1 + X[0] ** 2),
            ca.fmax(X[0], 1) + U[0] * U[1],
            ca.exp(-(X[2] ** 2)) * ca.tanh(U[0]) + ca.atan2(X[1], X[0] + 3.0),
            ca.fabs(X[0] - U[1]) + ca.sign(X[2]) + ca.if_else(X[0] > 0, X[1], -X[1]),
        ),
        ca.SX(2, 1),
        ca.horzcat(X, 2 * X, ca.jacobian(ca.sin(X[0] * X[1]), X).T),
    ],
)
COMPILED = compile_sx(EXPRESSIONS)
values = st.floats(-10, 10, allow_nan=False)


@given(x=st.lists(values, min_size=3, max_size=3), u=st.lists(values, min_size=2, max_size=2))
def test_compiled_function_matches_casadi(x, u):
    expected = [np.asarray(out) for out in EXPRESSIONS(np.array(x), np.array(u))]
    for got, want in zip(COMPILED(np.array(x), np.array(u)), expected, strict=True):
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_batch_evaluation_matches_point_evaluation():
    rng = np.random.default_rng(0)
    xs, us = rng.normal(size=(3, 20)), rng.normal(size=(2, 20))
    batched = COMPILED.batch(xs, us)
    for i in range(20):
        for got, want in zip(batched, COMPILED(xs[:, i], us[:, i]), strict=True):
            np.testing.assert_allclose(got[..., i], want, rtol=1e-12)


def test_domain_errors_come_back_as_nan_not_exceptions():
    x = ca.SX.sym("x")
    fn = compile_sx(ca.Function("f", [x], [ca.sqrt(x) + ca.log(x), 1 / x]))
    root, inverse = fn(np.array([-1.0]))
    assert np.isnan(root).all()
    root, inverse = fn(np.array([0.0]))
    assert np.isinf(inverse).all()


def test_single_output_functions_fall_back_to_casadi_on_domain_errors():
    x = ca.SX.sym("x")
    fn = compile_sx(ca.Function("f", [x], [ca.sqrt(x)]))
    assert np.isnan(fn(np.array([-1.0]))[0]).all()


@pytest.mark.parametrize(
    ("expression", "argument", "expected"),
    [
        (lambda x: ca.sign(x), np.nan, np.nan),
        (lambda x: ca.fmin(x, 1.0), np.nan, 1.0),
        (lambda x: ca.fmax(x, 1.0), np.nan, 1.0),
        (lambda x: ca.floor(x), 2.5, 2.0),
    ],
)
def test_scalar_semantics_follow_casadi(expression, argument, expected):
    x = ca.SX.sym("x")
    function = ca.Function("f", [x], [expression(x)])
    compiled = compile_sx(function)(np.array([argument]))[0]
    reference = np.asarray(function(argument))
    np.testing.assert_array_equal(compiled, reference)
    np.testing.assert_array_equal(compiled.ravel(), [expected])
    assert isinstance(compiled.item(), float)
